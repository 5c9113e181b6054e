"""Issue 16's list of hostile inputs, each a named case (the rest are named where their stage is tested:
test_bad_input.py and tests/data/bad/, test_nonfinite_input.py, test_plan_cli.py, test_wrong_answers.py,
test_damaged_artifacts.py, test_unwritable_outputs.py, test_simulate_cli.py, test_signals.py).

Each answer is exit 2, 3 or 4 with exactly one stderr line starting ``tenscli: error:`` that names the
file and the field or element, and no artifact. Hang cases carry a bound (``run_cli``'s timeout, or the
one given), a correctness bound against the hangs of the audit, not a speed target.
"""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
import yaml

from tests.conftest import STRUCTURES, one_error_line, run_cli

THESIS = (STRUCTURES / "thesis2d.yaml").read_text()


def _statics(tmp_path, text: str, code: int, timeout: float = 300) -> str:
    """``tenscli statics`` of ``text``: its one error line, checked to come with exit ``code``."""
    path, out = tmp_path / "s.yaml", tmp_path / "statics.h5"
    path.write_text(text)
    result = subprocess.run([sys.executable, "-m", "tenscli", "statics", str(path), "-o", str(out), "-q"],
                            capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    line = one_error_line(result, code)
    assert out.exists() == (code == 4) and not list(tmp_path.glob(".*tmp-*"))  # exit 4 writes the artifact
    return line


@pytest.mark.parametrize("where", ["tendons", "nodes", "description"])
def test_deeply_nested_yaml_isone_error_line(tmp_path, where):
    # [[[[...]]]] 5,000 levels deep ended in RecursionError
    data = yaml.safe_load(THESIS)
    data[where] = "NESTED"
    text = yaml.safe_dump(data).replace("NESTED", "[" * 5000 + "]" * 5000)
    line = _statics(tmp_path, text, 2)
    assert "nest" in line, line


def test_a_4_mb_structure_file_is_answered_within_a_minute(tmp_path):
    # 3.9 MB of duplicated tendon rows took 98 s to validate; the answer names the first duplicate
    rows = "".join("  - [1, 2]\n" for _ in range(400_000))
    text = re.sub(r"(?m)^tendons:.*\n", "tendons:\n" + rows, THESIS, count=1)
    assert len(text) > 4_000_000
    line = _statics(tmp_path, text, 2, timeout=60)
    assert "tendon" in line and ("twice" in line or "duplicate" in line or "same nodes" in line), line


@pytest.mark.parametrize("value, words", [("18446744073709551617", "an integer of 20 digits (at most 18)"),
                                          ("1844674407370955", "fraction_of_max_tendon_force: must be in [1e-09, 1]")])
def test_a_huge_fraction_names_the_limit(tmp_path, value, words):
    # 2**64 + 1 as max_force_change.fraction_of_max_tendon_force hung the planner
    text = re.sub(r"fraction_of_max_tendon_force: [0-9.e-]+", f"fraction_of_max_tendon_force: {value}", THESIS, count=1)
    assert text != THESIS
    line = _statics(tmp_path, text, 2)
    assert words in line, line


@pytest.mark.parametrize("old, new, field", [
    ("wire: {radius: 1.0e-3}", "wire: {radius: .inf}", "tendon_sections.wire.radius"),
    ("yield_stress: 4.0e8", "yield_stress: .inf", "materials.steel.yield_stress"),
])
def test_an_infinite_radius_or_yield_stress_is_bad_input(tmp_path, old, new, field):
    assert old in THESIS
    line = _statics(tmp_path, THESIS.replace(old, new, 1), 2)
    assert f"{field}: Input should be a finite number" in line, line


@pytest.mark.parametrize("old, new, field, words", [
    # finite but absurd: an infinite buckling force and NaN forces were written
    ("wire: {radius: 1.0e-3}", "wire: {radius: 1.0e308}", "tendon_sections.wire.radius", "must be in [1e-06, 10]"),
    ("youngs_modulus: 2.07e11", "youngs_modulus: 1e308", "materials.steel.youngs_modulus", "must be in [1000, 1e+13]"),
    ("density: 7801", "density: 5e-324", "materials.steel.density", "must be in [0.001, 100000]"),
    ("tube: {outer_radius: 10.0e-3", "tube: {outer_radius: 1e-300", "bar_sections.tube.outer_radius", "must be in [1e-06, 10]"),
])
def test_an_absurd_material_or_section_names_its_range(tmp_path, old, new, field, words):
    assert old in THESIS
    line = _statics(tmp_path, THESIS.replace(old, new, 1), 2)
    assert f"{field}: {words}" in line, line


@pytest.mark.parametrize("pattern, new, field", [
    (r"(?m)^(  min_tendon_force:).*$", r"\1 75.4", "integrity.min_tendon_force"),
    (r"(?m)^  - \{node: 2, fixed: \[x, y\]\}$", "  - 3", "supports[0]"),
    (r"(?m)^(  steel:).*$", r"\1 12", "materials.steel"),
])
def test_a_value_where_a_mapping_belongs_is_named_without_class_names(tmp_path, pattern, new, field):
    # pydantic's "valid dictionary or instance of MinTendonForce" named a class the user never wrote
    text, count = re.subn(pattern, new, THESIS, count=1)
    assert count == 1, pattern
    line = _statics(tmp_path, text, 2)
    assert f"{field}: expected a mapping of keys" in line and "instance" not in line, line


def test_node_0_says_nodes_count_from_1(tmp_path):
    text = re.sub(r"(?m)^(tendons:.*\n  - )\[1, 2\]", r"\1[0, 2]", THESIS, count=1)
    assert text != THESIS
    line = _statics(tmp_path, text, 2)
    assert "node 0 is out of range: nodes count from 1 to 12" in line, line


def test_infeasible_statics_names_the_short_tendons(tmp_path):
    # the message once read "tendons  stay below alpha" with an empty list; cross2d with node 4 moved inside
    # the triangle 1-2-3 is no tensegrity (its one self-stress compresses tendons 1 and 2)
    text = (STRUCTURES / "cross2d.yaml").read_text().replace("  - [0.5, 0.25]   # 4", "  - [0.2, 0.1]    # 4")
    line = _statics(tmp_path, text, 3)
    assert line.endswith("in the closest equilibrium tendons 1 (1-2), 2 (1-3) stay below alpha"), line


def test_hundreds_of_collisions_are_one_short_line(tmp_path):
    # every bar of tower3d 0.3 m thick: hundreds of colliding pairs, once all listed on one line
    text = (STRUCTURES / "tower3d.yaml").read_text()
    text, count = re.subn(r"outer_radius: [0-9.e-]+", "outer_radius: 0.3", text)
    assert count >= 1
    text = re.sub(r"inner_radius: [0-9.e-]+", "inner_radius: 0.0", text)
    line = _statics(tmp_path, text, 4)
    found = re.search(r"(\d+) colliding element pair", line)
    assert found and int(found.group(1)) > 50 and re.search(r"and \d+ more", line) and len(line) < 600, line


def test_noise_at_a_gigahertz_is_refused_before_allocating(thesis_plan, tmp_path):
    # --noise 1e-7@1e9 exhausted the memory and was killed after 50 s
    result = run_cli("simulate", thesis_plan, "-o", tmp_path / "sim.h5", "--noise", "1e-7@1e9")
    line = one_error_line(result, 2)
    assert "--noise" in line and "knots" in line, line
    assert not (tmp_path / "sim.h5").exists()


HANGING_BAR = """\
name: hang2d
dimension: 2
nodes: [[0.0, 0.0], [1.0, 0.0], [0.5, -0.5], [0.5, -1.0]]
tendons: [[1, 3], [2, 3]]
bars: [[1, 2], [3, 4]]
materials:
  steel: {density: 7801, youngs_modulus: 2.07e11, yield_stress: 4.0e8, damping: 12}
bar_sections:
  tube: {outer_radius: 10.0e-3, inner_radius: 7.0e-3}
tendon_sections:
  wire: {radius: 1.0e-3}
supports: [{node: 1, fixed: [x, y]}, {node: 2, fixed: [x, y]}, {node: 4, fixed: [x]}]
gravity: [0.0, -9.81]
integrity:
  min_tendon_force: {absolute: 0.5}
checks:
  collision: false
"""


def test_a_case_infeasible_only_without_gravity_writes_a_finite_artifact(tmp_path):
    # a bar hung from two tendons: its weight tensions them (feasible), without gravity nothing does
    # (no self-stress); that case's forces were NaN, which the writer now refuses (exit 1)
    import h5py
    import numpy as np

    path, out = tmp_path / "hang.yaml", tmp_path / "statics.h5"
    path.write_text(HANGING_BAR)
    result = run_cli("statics", path, "-o", out, "-q")
    assert result.returncode == 0, result.stderr
    with h5py.File(out, "r") as f:
        assert f["statics/gravity/tendon_forces"].attrs["feasible"] == 1
        assert f["statics/no_gravity/tendon_forces"].attrs["feasible"] == 0
        assert np.all(f["statics/no_gravity/tendon_forces"][()] == 0.0)
        assert np.all(f["statics/gravity/tendon_forces"][()] >= 0.5)  # alpha
