"""Outputs that cannot be written (issue 16): ``-o`` naming a directory (``''``, ``.``), a path under a
file, or a place the system refuses. Every stage answers with one line naming the path, exit 2, and
leaves no file and no temporary file behind; a path under a file is refused before any work."""

from __future__ import annotations

import pytest
import yaml

from tests.conftest import STRUCTURES, run_cli

#: A directory the kernel refuses to create files in, as root too (procfs).
REFUSED = "/proc/tenscli-test.h5"


def _stage_args(stage, tmp_path, thesis_plan, thesis_linear, thesis_controllers):
    if stage == "plan":  # the thesis shape change in two steps
        plan = yaml.safe_load((STRUCTURES / "thesis2d.yaml").read_text())["plan"] | {"steps": 2}
        (tmp_path / "plan.yaml").write_text(yaml.safe_dump(plan))
    return {"statics": ("statics", STRUCTURES / "cross2d.yaml"),
            "plan": ("plan", STRUCTURES / "thesis2d.yaml", tmp_path / "plan.yaml"),
            "linearize": ("linearize", thesis_plan),
            "synth": ("synth", thesis_linear),
            "simulate": ("simulate", thesis_plan, "--controller", thesis_controllers, "--t-end", "0.01")}[stage]


@pytest.mark.parametrize("stage", ["statics", "plan", "linearize", "synth", "simulate"])
@pytest.mark.parametrize("output, words", [("", "a directory, not a file name"), (".", "a directory, not a file name"),
                                           (REFUSED, "cannot write artifact"),
                                           ("notes.txt/out.h5", "notes.txt is a file, not a directory")])
def test_an_unwritable_output_is_one_line_and_leaves_nothing(stage, output, words, thesis_plan, thesis_linear,
                                                              thesis_controllers, tmp_path):
    (tmp_path / "notes.txt").write_text("a file\n")
    args = _stage_args(stage, tmp_path, thesis_plan, thesis_linear, thesis_controllers)
    before = sorted(p.name for p in tmp_path.iterdir())
    result = run_cli(*args, "-o", output, "-q", cwd=tmp_path)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1 and lines[0].startswith("tenscli: error:"), result.stderr
    assert words in lines[0], lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no artifact, no .NAME.tmp-PID
