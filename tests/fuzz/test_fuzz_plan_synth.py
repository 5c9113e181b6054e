"""Hostile input, generated (issue 16): mutated plan files against ``tenscli plan``, mutated synth files
against ``tenscli synth``, and generated shape expressions against the parser and the planner.

The plan files are thesis2d's own plan section cut to four steps, written as a separate plan file;
the synth files are the shipped ``structures/synth/thesis2d.yaml``, run against the linear models of a
one-step plan built once per module. Both are mutated as trees (tests/fuzz/test_fuzz_inputs.py's
mutations, with pools of values near and beyond each field's accepted range). Shape expressions are
generated from a small grammar: numbers (huge, tiny, inf), coordinate names valid and invalid, the
operators and functions of :mod:`tenscli.plan.expressions`, deep nesting and long sums.

Every case must end within :data:`SECONDS` with a documented exit; on failure exactly one stderr line,
``tenscli: error: ...``, and no output file (a plan that turns infeasible at a later step writes its
feasible prefix marked ``complete = 0``, by design); no traceback, no Python warning (recorded and
counted as stderr lines), no temp file, no non-finite number in what is written. The case counts
scale with ``TENSCLI_FUZZ_EXAMPLES`` (default 2,500: 312 plan files, 62 synth files, 833 expressions
compiled and 50 planned); ``make fuzz-long`` runs ten times as many.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings, strategies as st  # noqa: E402

from tests.conftest import STRUCTURES, run_cli  # noqa: E402
from tests.fuzz.inprocess import run_recording_warnings  # noqa: E402
from tests.fuzz.test_fuzz_inputs import ABSURD, EXAMPLES, FUZZ, _mutated, _paths, _replace  # noqa: E402

#: The wall-time bound of one case [s].
SECONDS = 20.0
PLAN_EXAMPLES = max(20, EXAMPLES // 8)
SYNTH_EXAMPLES = max(15, EXAMPLES // 40)
EXPRESSION_EXAMPLES = max(100, EXAMPLES // 3)
EXPRESSION_CLI_EXAMPLES = max(10, EXAMPLES // 50)
#: A Python warning is a failure (the in-process runs record them as stderr lines); ``make fuzz-long`` runs the
#: suites marked fuzz with ten times the cases.
pytestmark = [pytest.mark.fuzz, pytest.mark.filterwarnings("error")]

THESIS = STRUCTURES / "thesis2d.yaml"
PLAN_TREE = {**yaml.safe_load(THESIS.read_text())["plan"], "steps": 4}
SYNTH_TREE = yaml.safe_load((STRUCTURES / "synth" / "thesis2d.yaml").read_text())
#: Numbers at and beyond the bounds of plan fields, and plan values of the wrong kind.
PLAN_ABSURD = ABSURD + [1e6, -1e6, 1e6 + 1, 17.0, -17.0, 18.0, 1e5, 1e-7, 1e-12, 1e12, 2e12, 1e10, 0.5, 1.0, 2,
                        [1.2, 1.2, 1.3, 1.4], [1.2, 1.2 + 1e-9, 1.3, 1.4], [0, 1e6, 1e6, 1e6], [1, 2, 3, 4],
                        ["y3 = sqrt(-1)"], ["x3 = sqrt(-1)"], ["y5 * 0 = 1"], ["x11 + x12 = 0"], ["y3 = sqrt(x3 - 10)"],
                        ["y12 - y11 = 0.25"], ["y3 = exp(1000) * x3"], ["y3 = 1/k + x3"], ["x1 = x1"], "ipopt", "slsqp",
                        {"absolute": 1e10}, {"fraction_of_max_tendon_force": 5e-324}, {"node": 3, "fixed": ["y"], "value": [1e6]},
                        [{"node": 3, "image": 4, "point": [0, 0], "normal": [5e-324, 0]}]]
#: Numbers at and beyond the bounds of synth fields, and synth values of the wrong kind.
SYNTH_ABSURD = ABSURD + [1e12, 1e-12, 1.1e12, 9e-13, 1e9, 1e-6, 1.1e9, 0.0, 1.0, 2, 1000, "two_dof", "tendon_lengths",
                         "balanced", "none", "modal", [1.0, 10.0, 2], [10.0, 1.0, 5], [1e-6, 1e9, 10_000], [1.0, 1e4, 10_001],
                         {"method": "modal", "modes": 4}, {"method": "modal", "max_frequency_hz": 100.0},
                         {"robustness": {"damping": [0.001, 1000]}}, {"interpolation_points": 2}, [0, 99], [2]]


#: What a number of a plan or synth file becomes in a numeric mutation: its own value scaled or shifted, or
#: one of these (the edges of the accepted ranges, and beyond).
NUMBERS_AT_EDGES = [0, -0.0, 1, -1, 2, 1e308, -1e308, 5e-324, -5e-324, 1e6, -1e6, 1e-6, 1e-9, 1e-12, 9e-13, 1e12,
                    1.1e12, 1e9, 1.1e9, 1e10, 17.0, 18.0, 100]


def _numeric(draw, tree) -> str:
    """One to three numbers of a YAML tree replaced (by :data:`NUMBERS_AT_EDGES` or a multiple of themselves)."""
    for _ in range(draw(st.integers(1, 3))):
        kinds = float if draw(st.integers(0, 3)) else (int, float)  # mostly measures, not node numbers
        numbers = [(p, v) for p, v in _paths(tree) if isinstance(v, kinds) and not isinstance(v, bool)]
        path, value = draw(st.sampled_from(numbers))
        if draw(st.booleans()):
            new = draw(st.sampled_from(NUMBERS_AT_EDGES))
        else:
            new = value * draw(st.sampled_from([-1, 0.5, 1.5, 10, 1e3, 1e6, 1e-3, 1e-6])) + draw(st.sampled_from([0, 1e-9]))
        tree = _replace(tree, path, new)
    return yaml.safe_dump(tree, allow_unicode=True, sort_keys=False)


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.startswith(".") and ".tmp-" in p.name)


def _finite(path: Path) -> list[str]:
    """The datasets and attributes of an HDF5 file that hold NaN or inf."""
    import h5py

    bad = []
    with h5py.File(path, "r") as fh:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "fc" and not np.all(np.isfinite(obj[()])):
                bad.append(name)
        fh.visititems(visit)
        bad += [key for key, value in fh.attrs.items()
                if isinstance(value, (float, np.floating)) and not np.isfinite(value)]
    return bad


def _answer(args: list[str], out: Path, allowed: set[int], shown: str, *, partial: set[int] = frozenset()) -> int:
    """Run ``args`` and check the answer (module docstring); ``partial``: exits that may leave a partial artifact."""
    out.unlink(missing_ok=True)
    start = time.monotonic()
    code, err = run_recording_warnings(args)
    elapsed = time.monotonic() - start
    lines = err.strip().splitlines()
    assert elapsed < SECONDS, (f"{elapsed:.1f} s", shown)
    assert code in allowed, (code, err, shown)
    if code == 0:
        assert not lines, (err, shown)
    else:
        assert len(lines) == 1 and lines[0].startswith("tenscli: error: "), (err, shown)
    if code == 0 or (code in partial and out.exists()):
        assert out.exists() and not _finite(out), (code, _finite(out) if out.exists() else "no output", shown)
        if code != 0:
            import h5py

            with h5py.File(out, "r") as fh:
                assert int(fh.attrs["complete"]) == 0, shown
    else:
        assert not out.exists(), (code, err, shown)
    assert not _leftovers(out.parent), (_leftovers(out.parent), shown)
    return code


# -- (a) plan files -------------------------------------------------------------------------------------------

@st.composite
def plan_mutations(draw) -> str:
    return _numeric(draw, PLAN_TREE) if draw(st.booleans()) else _mutated(draw, PLAN_TREE, PLAN_ABSURD)


def _plan(text: str, tmp_path: Path) -> int:
    path, out = tmp_path / "fuzzed_plan.yaml", tmp_path / "out.h5"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    return _answer(["plan", str(THESIS), str(path), "-o", str(out), "-q"], out, {0, 2, 3, 4}, text[:600], partial={3})


@settings(FUZZ, max_examples=PLAN_EXAMPLES)
@given(text=plan_mutations())
def test_a_mutated_plan_file_is_planned_or_answered_in_one_line(text, tmp_path):
    _plan(text, tmp_path)



# -- (b) synth files ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def linear_models(tmp_path_factory) -> Path:
    """Linear models of thesis2d at the two operating points of a one-step plan, built once per module."""
    root = tmp_path_factory.mktemp("fuzz_synth")
    plan_file = root / "plan.yaml"
    plan_file.write_text(yaml.safe_dump({**PLAN_TREE, "steps": 1}, sort_keys=False))
    for args in (["plan", THESIS, plan_file, "-o", root / "plan.h5", "-q"],
                 ["linearize", root / "plan.h5", "-o", root / "lin.h5", "-q"]):
        result = run_cli(*args)
        assert result.returncode == 0, result.stderr
    return root / "lin.h5"


@st.composite
def synth_mutations(draw) -> str:
    return _numeric(draw, SYNTH_TREE) if draw(st.booleans()) else _mutated(draw, SYNTH_TREE, SYNTH_ABSURD)


def _synth(text: str, tmp_path: Path, linear: Path) -> int:
    path, out = tmp_path / "fuzzed_synth.yaml", tmp_path / "ctrl.h5"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    return _answer(["synth", str(linear), str(path), "-o", str(out), "-q"], out, {0, 2, 3}, text[:600])


@settings(FUZZ, max_examples=SYNTH_EXAMPLES)
@given(text=synth_mutations())
def test_a_mutated_synth_file_is_designed_or_answered_in_one_line(text, tmp_path, linear_models):
    _synth(text, tmp_path, linear_models)



# -- (c) shape expressions ------------------------------------------------------------------------------------

NUMBERS = ["0", "1", "2", "0.25", "1e308", "1e-308", "5e-324", "1e999", "9" * 400, "10", "100", "0.0", "3.5e2"]
NAMES = [f"{axis}{node}" for axis in "xy" for node in range(1, 13)] + ["k", "s", "pi", "x0", "x13", "z3", "y99",
                                                                       "foo", "x", "__import__", "X3", "x03"]
FUNCTIONS = ["sqrt", "log", "exp", "sin", "cos", "tan", "tanh", "atan", "asin", "acos", "abs", "eval", "open"]


def _expressions():
    leaf = st.sampled_from(NUMBERS) | st.sampled_from(NAMES)

    def extend(inner):
        return (st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**"]), inner).map(lambda t: f"{t[0]} {t[1]} {t[2]}")
                | inner.map(lambda e: f"-{e}") | inner.map(lambda e: f"({e})")
                | st.tuples(st.sampled_from(FUNCTIONS), inner).map(lambda t: f"{t[0]}({t[1]})"))

    body = st.recursive(leaf, extend, max_leaves=12)
    nested = st.tuples(st.integers(1, 300), leaf).map(lambda t: "(" * t[0] + t[1] + ")" * t[0])
    calls = st.tuples(st.sampled_from(FUNCTIONS[:10]), st.integers(1, 120), leaf).map(
        lambda t: f"{t[0]}(" * t[1] + t[2] + ")" * t[1])
    long_sum = st.tuples(st.sampled_from(NAMES[:24]), st.integers(1, 1200)).map(lambda t: " + ".join([t[0]] * t[1]))
    side = body | nested | calls | long_sum
    return (st.tuples(side, st.sampled_from([" = ", " - ", " == ", " = ", "="]), side).map(lambda t: "".join(t))
            | side)


EXPRESSIONS = _expressions()


def _compile(text: str) -> None:
    """compile_expression on the thesis structure: compiled, or one ExpressionError line; evaluated at the
    initial shape: a real finite value and gradient, or one ExpressionValueError line."""
    import warnings

    from tenscli.plan.expressions import ExpressionError, ExpressionValueError, compile_expression

    p0 = np.array(yaml.safe_load(THESIS.read_text())["nodes"], float).reshape(-1)
    start = time.monotonic()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            compiled = compile_expression(text, 12, 2)
        except ExpressionError as exc:
            assert str(exc) and "\n" not in str(exc), (str(exc), text[:200])
            compiled = None
        if compiled is not None:
            for k, s in ((0, 0.0), (2, 0.5)):
                try:
                    value, gradient = compiled.evaluate(p0, k, s)
                except ExpressionValueError as exc:
                    assert "\n" not in str(exc), (str(exc), text[:200])
                else:
                    assert np.isfinite(value) and np.all(np.isfinite(gradient)), text[:200]
    assert time.monotonic() - start < SECONDS, text[:200]


@settings(FUZZ, max_examples=EXPRESSION_EXAMPLES)
@given(text=EXPRESSIONS)
def test_a_generated_shape_expression_compiles_or_is_refused_in_one_line(text):
    _compile(text)



def _planned(text: str, tmp_path: Path) -> int:
    plan = {**PLAN_TREE, "steps": 2, "shape_constraints": [text]}
    return _plan(yaml.safe_dump(plan, sort_keys=False, width=10_000), tmp_path)


@settings(FUZZ, max_examples=EXPRESSION_CLI_EXAMPLES)
@given(text=EXPRESSIONS)
def test_a_generated_shape_constraint_is_planned_or_answered_in_one_line(text, tmp_path):
    _planned(text, tmp_path)

