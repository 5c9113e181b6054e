"""Hostile input, generated (issue 16): mutated structure files against ``validate`` and ``statics``,
mutated sweep files against :func:`tenscli.sweep.read_sweep`, mutated NTRT and MATLAB files against
``tenscli import`` (issue 19).

Hypothesis mutates the shipped structure files, as trees (a value replaced by one from a pool of
absurd values, a key removed, a list emptied or nested) and as text (a cut, a character inserted or
a line duplicated), and runs the command in-process through the same Typer app the console script
runs. Every answer must be one of the documented exits with at most one line on stderr, a line
that starts ``tenscli: error:``; an unhandled exception (a traceback) fails the test, and so does a case
that takes longer than :data:`CASE_BOUND`, leaves a file beside its input (statics writes its artifact
with ``-o``: only on exit 0 or 4) or a temporary file. The case
counts are set by ``TENSCLI_FUZZ_EXAMPLES`` (default 2,500 per test, 5,000 in all). A Python warning
(numpy's overflow or invalid value, which the console script would print) fails the case too.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

from tests.conftest import STRUCTURES  # noqa: E402
from tests.fuzz.inprocess import run as _run, run_recording_warnings  # noqa: E402

#: A Python warning (numpy's overflow, invalid value) is a failure: it would leak above the one error line.
pytestmark = [pytest.mark.fuzz, pytest.mark.filterwarnings("error")]
EXAMPLES = int(os.environ.get("TENSCLI_FUZZ_EXAMPLES", "2500"))
SOURCES = {name: (STRUCTURES / f"{name}.yaml").read_text() for name in ("thesis2d", "prism3d", "cross2d")}
TREES = {name: yaml.safe_load(text) for name, text in SOURCES.items()}
#: Values no structure field expects: numbers out of every range, wrong types, empty and nested containers.
ABSURD = [0, -1, 1e308, -1e308, 5e-324, 10**40, float("inf"), float("nan"), "", "x", "²y", "1y", "0x", True, None,
          [], [[]], [[[[1]]]], {}, {"a": 1}, [1], [1, 2, 3, 4], [[1, 2], [1, 2]], [[0, 0]], [[1, 1]], [[1, 99]],
          "9**9**9", "y12 = 1/0", "y1 = y1", 2**63, -(2**63) - 1, 1.5, "steel", "a" * 300]


def _paths(tree, prefix=()):
    """Every (path, value) of a YAML tree: mapping keys and list indices."""
    yield prefix, tree
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(tree, list):
        for i, value in enumerate(tree):
            yield from _paths(value, prefix + (i,))


def _replace(tree, path, value):
    if not path:
        return value
    if isinstance(tree, dict):
        return {k: (_replace(v, path[1:], value) if k == path[0] else v) for k, v in tree.items()}
    return [(_replace(v, path[1:], value) if i == path[0] else v) for i, v in enumerate(tree)]


def _remove(tree, path):
    parent = path[:-1]
    def drop(node, rest):
        if rest:
            key = rest[0]
            if isinstance(node, dict):
                return {k: (drop(v, rest[1:]) if k == key else v) for k, v in node.items()}
            return [(drop(v, rest[1:]) if i == key else v) for i, v in enumerate(node)]
        if isinstance(node, dict):
            return {k: v for k, v in node.items() if k != path[-1]}
        return [v for i, v in enumerate(node) if i != path[-1]]
    return drop(tree, parent)


@st.composite
def tree_mutations(draw) -> str:
    name = draw(st.sampled_from(sorted(TREES)))
    return _mutated(draw, TREES[name], ABSURD)


def _mutated(draw, tree, pool: list) -> str:
    """One to three mutations of a YAML tree (a value replaced by one of ``pool``, a key removed, a value nested
    in a list), as YAML text."""
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _ in _paths(tree) if p]
        path = draw(st.sampled_from(paths))
        action = draw(st.sampled_from(["replace", "replace", "remove", "nest"]))
        if action == "replace":
            tree = _replace(tree, path, draw(st.sampled_from(pool)))
        elif action == "remove":
            tree = _remove(tree, path)
        else:
            value = dict(_paths(tree))[path]
            tree = _replace(tree, path, [value] * draw(st.integers(0, 3)))
    return yaml.safe_dump(tree, allow_unicode=True, sort_keys=False)


@st.composite
def text_mutations(draw) -> str:
    text = SOURCES[draw(st.sampled_from(sorted(SOURCES)))]
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(text)))
        action = draw(st.sampled_from(["cut", "insert", "duplicate_line"]))
        if action == "cut":
            text = text[:at]
        elif action == "insert":
            text = text[:at] + draw(st.sampled_from(list(":-[]{}&*!|>'\"#%@`,?\t\n ²é\x00") + ["- ", ": ", "\n  "])) + text[at:]
        else:
            lines = text.splitlines(keepends=True) or [""]
            k = at % len(lines)
            text = "".join(lines[: k + 1] + lines[k:])
    return text


#: The bound of one case [s]: the audit's hangs ran for minutes; the slowest case here takes about a second.
CASE_BOUND = 30.0


def _check(command: str, text: str, tmp_path: Path, allowed: set[int]) -> None:
    import time

    path, out = tmp_path / "fuzzed.yaml", tmp_path / "statics.h5"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    args = [command, str(path)] + (["-q", "-o", str(out)] if command == "statics" else [])
    start = time.monotonic()
    code, err = _run(args)
    took = time.monotonic() - start
    lines = err.strip().splitlines()
    assert code in allowed, (code, err, text[:400])
    assert len(lines) <= 1 and all(line.startswith("tenscli: error: ") for line in lines), (err, text[:400])
    if code == 2:
        assert lines, "exit 2 without a message"
    assert took < CASE_BOUND, (took, text[:400])
    # an artifact only where the command succeeded or found a limit violated (exit 4), and no temporary file
    assert out.exists() == (command == "statics" and code in (0, 4)), (code, err, text[:400])
    left = sorted(p.name for p in tmp_path.iterdir() if p.name not in ("fuzzed.yaml", "statics.h5"))
    assert not left, left
    out.unlink(missing_ok=True)


FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large])


@FUZZ
@given(text=st.one_of(tree_mutations(), text_mutations()))
def test_validate_answers_every_mutated_file(text, tmp_path):
    _check("validate", text, tmp_path, {0, 2})


@FUZZ
@given(text=st.one_of(tree_mutations(), text_mutations()))
def test_statics_answers_every_mutated_file(text, tmp_path):
    _check("statics", text, tmp_path, {0, 2, 3, 4})


#: The shipped sweep file as a tree, its base files made absolute (a fuzzed copy lives elsewhere).
SWEEP_TREE = {**yaml.safe_load((STRUCTURES / "sweeps" / "thesis_ttraj.yaml").read_text()),
              "structure": str(STRUCTURES / "thesis2d.yaml"), "synth": str(STRUCTURES / "synth" / "thesis2d.yaml")}
#: Sweep files are read and every case validated, nothing run: a tenth of the structure files' count.
SWEEP_EXAMPLES = max(100, EXAMPLES // 10)


#: Values a sweep file does not expect, beside those no structure field expects.
SWEEP_ABSURD = ABSURD + ["materials.steel.nothing", "plan.steps", {"values": []}, {"normal": {"mean": 1, "std": 1}},
                         {"range": {"start": 0, "stop": 1, "num": 10**9}}]


@st.composite
def sweep_mutations(draw) -> str:
    return _mutated(draw, SWEEP_TREE, SWEEP_ABSURD)


@settings(FUZZ, max_examples=SWEEP_EXAMPLES)
@given(text=sweep_mutations())
def test_a_mutated_sweep_file_is_read_or_named_in_one_line(text, tmp_path):
    # read_sweep is what tenscli sweep does before it writes anything: a valid sweep, or one StructureError
    # (exit 2) naming the sweep file, or a base file, by line; any other exception is a defect
    from tenscli.errors import StructureError
    from tenscli.sweep import read_sweep

    path = tmp_path / "fuzzed.yaml"
    path.write_text(text)
    try:
        sweep = read_sweep(path)
    except StructureError as exc:
        message = str(exc)
        assert message and "\n" not in message and (message.startswith(str(path)) or ".yaml" in message), message
    else:
        assert 1 <= len(sweep.cases) and sweep.stages


def _ntrt_text() -> str:
    """prism3d as NTRT's YAML, as ``tenscli export --format ntrt`` writes it (with its extension comment)."""
    from tenscli.interop import export_structure
    from tenscli.model.load import load_structure

    return export_structure(load_structure(STRUCTURES / "prism3d.yaml").spec, "ntrt")[0].decode()


NTRT_TEXT = _ntrt_text()
NTRT_TREE = yaml.safe_load(NTRT_TEXT)  # without the comment: the builders' parameters are mapped
#: Imports are read and validated, nothing run: a tenth of the structure files' count.
IMPORT_EXAMPLES = max(100, EXAMPLES // 10)


@st.composite
def ntrt_mutations(draw) -> str:
    if draw(st.booleans()):
        return _mutated(draw, NTRT_TREE, ABSURD + ["tgRodInfo", "tgSphereInfo", "tgFooInfo", "n1", "b1 rod_1"])
    text = NTRT_TEXT
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(text)))  # about half the text is the extension's JSON comment line
        text = text[:at] + draw(st.sampled_from(list(':-[]{}#,\n "\x00') + ["- ", ": ", "\n  ", "0", "e9", '"a\nb"',
                                                                              "[" * 600, "9" * 5000])) + text[at:]
    return text


def _import(path, out) -> tuple[int, str]:
    """``tenscli import`` in-process, and what reached stderr; a Python warning would print lines of its own."""
    return run_recording_warnings(["import", str(path), "-o", str(out), "-q"])


@settings(FUZZ, max_examples=IMPORT_EXAMPLES)
@given(text=ntrt_mutations())
def test_a_mutated_ntrt_file_is_imported_or_named_in_one_line(text, tmp_path):
    path, out = tmp_path / "fuzzed.yaml", tmp_path / "imported.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    out.unlink(missing_ok=True)
    code, err = _import(path, out)
    lines = err.strip().splitlines()
    assert code in (0, 2), (code, err, text[:400])
    assert len(lines) == (code == 2) and all(line.startswith("tenscli: error: ") for line in lines), (err, text[:400])
    if code == 0:  # what was written is a structure file tenscli accepts
        assert _run(["validate", str(out)])[0] == 0
    else:
        assert not out.exists()


def _matlab_variables() -> dict:
    """prism3d as ``tenscli export --format matlab`` writes it, read back as a dict of variables."""
    import io

    import scipy.io

    from tenscli.interop import export_structure
    from tenscli.model.load import load_structure

    data = scipy.io.loadmat(io.BytesIO(export_structure(load_structure(STRUCTURES / "prism3d.yaml").spec, "matlab")[0]))
    return {k: v for k, v in data.items() if not k.startswith("__")}


MATLAB_VARIABLES = _matlab_variables()


@st.composite
def matlab_mutations(draw) -> dict:
    import numpy as np

    values = dict(MATLAB_VARIABLES)
    pool = [np.zeros((0, 0)), np.full((3, 6), np.nan), np.full((3, 6), 1e308), np.eye(6), np.ones((6, 3)),
            np.array([[1, 99], [2, 3]]), np.array([[1, 1], [2, 3]]), np.array("text"), np.zeros((2, 2, 2)),
            np.array([[-1, 1, 1, 0, 0, 0]]), np.array(['{"counts": 1}']), np.array(["[1, 2]"]), np.ones(2), np.zeros(9),
            np.array([5e-324]), np.array([[0.0, 0.0, 0.0]] * 6).T]
    for _ in range(draw(st.integers(1, 3))):
        name = draw(st.sampled_from(sorted(MATLAB_VARIABLES)))
        action = draw(st.sampled_from(["replace", "replace", "remove", "transpose"]))
        if action == "replace":
            values[name] = draw(st.sampled_from(pool))
        elif action == "remove":
            values.pop(name, None)
        elif name in values and np.asarray(values[name]).ndim == 2:
            values[name] = np.asarray(values[name]).T
    return values


@settings(FUZZ, max_examples=IMPORT_EXAMPLES)
@given(values=matlab_mutations())
def test_a_mutated_mat_file_is_imported_or_named_in_one_line(values, tmp_path):
    import scipy.io

    path, out = tmp_path / "fuzzed.mat", tmp_path / "imported.yaml"
    scipy.io.savemat(path, values)
    out.unlink(missing_ok=True)
    code, err = _import(path, out)
    lines = err.strip().splitlines()
    assert code in (0, 2), (code, err, sorted(values))
    assert len(lines) == (code == 2) and all(line.startswith("tenscli: error: ") for line in lines), err
    if code == 0:
        assert _run(["validate", str(out)])[0] == 0
    else:
        assert not out.exists()
