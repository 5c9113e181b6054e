"""Named regressions of issue 16's audit of plan and synth files: every absurd number is refused at
validation in one ``tenscli: error:`` line naming the field and its accepted range, with exit 2 and
no output; non-real shape expressions are exit 2 naming the constraint.

Before the fix: ``shape.height: 1e308`` ended in a LinAlgError traceback, ``shape.step: +-1e308`` in an
OverflowError traceback, ``objective.control_effort: 1e308`` in exit 0 under 332 warning lines;
``y3 = sqrt(-1)`` planned "complete" under ComplexWarning lines (a wrong answer), ``x3 = sqrt(-1)``
was exit 3 in 11 lines; a synth gain 1e308 was exit 3 under RuntimeWarning lines, a ``5e-324``
dc_gain wrote a controller, a corner frequency 1e308 hung synth (SIGTERM unanswered).
"""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from tests.conftest import STRUCTURES, one_error_line, run_cli

THESIS = STRUCTURES / "thesis2d.yaml"
PLAN = {**yaml.safe_load(THESIS.read_text())["plan"], "steps": 2}
SYNTH = yaml.safe_load((STRUCTURES / "synth" / "thesis2d.yaml").read_text())


def _with(tree: dict, path: tuple, value) -> dict:
    out = copy.deepcopy(tree)
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


def _plan(tmp_path: Path, plan: dict):
    path, out = tmp_path / "plan.yaml", tmp_path / "out.h5"
    path.write_text(yaml.safe_dump(plan, sort_keys=False))
    return run_cli("plan", THESIS, path, "-o", out, "-q"), out


PLAN_CASES = {
    "height_1e308": (("shape", "height"), 1e308, "shape.height: must be in [-1e+06, 1e+06] [m] (got 1e+308)"),
    "height_beyond_the_structure": (("shape", "height"), 1e5, "shape.height: must be in [-12, 12] m (10 times the structure's size"),
    "step_1e308": (("shape", "step"), 1e308, "shape.step: must be in [-1e+06, 1e+06] [m] (got 1e+308)"),
    "step_minus_1e308": (("shape", "step"), -1e308, "shape.step: must be in [-1e+06, 1e+06] [m] (got -1e+308)"),
    "step_beyond_the_structure": (("shape", "step"), -500.0, "shape.step: must be in [-12, 12] m"),
    "breakpoints_1e308": (("shape", "breakpoints"), [1.2, 1.35, 1.55, 1e308], "shape.breakpoints[3]: must be in [-1e+06, 1e+06] [m]"),
    "breakpoints_touching": (("shape", "breakpoints"), [1.2, 1.2 + 1e-12, 1.55, 1.7],
                             "shape.breakpoints: x1 - x0 and x3 - x2 must be at least 1.2e-06 m"),
    "control_effort_1e308": (("objective", "control_effort"), 1e308,
                             "objective.control_effort: must be 0 or in [1e-12, 1e+12] (got 1e+308)"),
    "forces_weight_5e-324": (("objective", "forces"), 5e-324, "objective.forces: must be 0 or in [1e-12, 1e+12] (got 5e-324)"),
    "min_tendon_length_1e308": (("constraints", "min_tendon_length"), 1e308,
                                "constraints.min_tendon_length: must be in [1e-09, 1e+06] (got 1e+308)"),
    "min_tendon_length_5e-324": (("constraints", "min_tendon_length"), 5e-324,
                                 "constraints.min_tendon_length: must be in [1e-09, 1e+06] (got 5e-324)"),
    "force_change_fraction_5e-324": (("constraints", "max_force_change", "fraction_of_max_tendon_force"), 5e-324,
                                     "fraction_of_max_tendon_force: must be in [1e-09, 1] (got 5e-324)"),
    "condition_number_1e308": (("constraints", "max_condition_number"), 1e308,
                               "constraints.max_condition_number: must be in (1, 1e+12] (got 1e+308)"),
}


@pytest.mark.parametrize("path, value, message", PLAN_CASES.values(), ids=PLAN_CASES.keys())
def test_an_absurd_plan_number_is_refused_with_its_range(tmp_path, path, value, message):
    result, out = _plan(tmp_path, _with(PLAN, path, value))
    assert result.returncode == 2, result.stderr
    assert message in one_error_line(result)
    assert not out.exists()


EXPRESSIONS = {
    "y3_sqrt_minus_one": ("y3 = sqrt(-1)", "a complex (non-real) value, sqrt(-1) = 0+1j"),
    "x3_sqrt_minus_one": ("x3 = sqrt(-1)", "a complex (non-real) value, sqrt(-1) = 0+1j"),
    "asin_2": ("y3 = asin(2) * x3", "a complex (non-real) value, asin(2)"),
    "log_minus_one": ("y3 = log(-1) + x3", "a complex (non-real) value, log(-1)"),
    "fractional_power_of_a_negative": ("y3 = (-8)**(1/3) + x3", "a complex (non-real) value, (-8) ** (1 / 3)"),
    "exp_1000": ("y3 = exp(1000) * x3", "infinite or undefined, exp(1000)"),
    "literal_beyond_double": ("y3 = 1e999 * x3", "infinite or undefined, 1e309"),
    "exp_tower": ("y3 = exp(exp(exp(exp(exp(1))))) + x3", "infinite or undefined"),
    "nested_calls": ("y3 = " + "sin(" * 40 + "x3" + ")" * 40, "function calls nested 40 deep (at most 16)"),
}


@pytest.mark.parametrize("expression, message", EXPRESSIONS.values(), ids=EXPRESSIONS.keys())
def test_a_non_real_shape_constraint_is_refused_naming_it(tmp_path, expression, message):
    result, out = _plan(tmp_path, {**PLAN, "shape_constraints": [expression]})
    assert result.returncode == 2, result.stderr
    line = one_error_line(result)
    assert "shape_constraints[0]" in line and message in line, line
    assert not out.exists()


def test_a_shape_constraint_undefined_where_the_planner_looks_is_refused_naming_it(tmp_path):
    # real at some positions only: sqrt of a negative number at the shape of step 1 (x3 is about 0.5 m)
    result, out = _plan(tmp_path, {**PLAN, "shape_constraints": ["y3 = sqrt(x3 - 10)"]})
    assert result.returncode == 2, result.stderr
    line = one_error_line(result)
    assert "shape_constraints[0]" in line and "'y3 = sqrt(x3 - 10)' is not a real finite number at step 1" in line
    assert "its value is nan" in line
    assert not out.exists()


@pytest.mark.parametrize("step", [0, 5e-324])
def test_a_shape_that_does_not_move_plans_without_warnings(tmp_path, step):
    # step 0 (and 5e-324, squared) divided the control-effort scale by zero (RuntimeWarning lines; found by the fuzz)
    result, out = _plan(tmp_path, _with(PLAN, ("shape", "step"), step))
    assert result.returncode == 0 and not result.stderr, result.stderr
    assert out.exists()


@pytest.fixture(scope="module")
def linear(tmp_path_factory) -> Path:
    """Linear models of a one-step thesis plan (two operating points)."""
    root = tmp_path_factory.mktemp("bounds_synth")
    plan = root / "plan.yaml"
    plan.write_text(yaml.safe_dump({**PLAN, "steps": 1}, sort_keys=False))
    assert run_cli("plan", THESIS, plan, "-o", root / "plan.h5", "-q").returncode == 0
    assert run_cli("linearize", root / "plan.h5", "-o", root / "lin.h5", "-q").returncode == 0
    return root / "lin.h5"


SYNTH_CASES = {
    "gain_1e308": (("filters", "error", "dc_gain"), 1e308, "filters.error.dc_gain: must be 0 or in [1e-12, 1e+12] (got 1e+308)"),
    "gain_5e-324": (("filters", "error", "dc_gain"), 5e-324, "filters.error.dc_gain: must be 0 or in [1e-12, 1e+12] (got 5e-324)"),
    "hf_gain_1e13": (("filters", "effort", "hf_gain"), 1e13, "filters.effort.hf_gain: must be 0 or in [1e-12, 1e+12] (got 10000000000000.0)"),
    "corner_1e308": (("filters", "error", "corner_hz"), 1e308, "filters.error.corner_hz: must be in [1e-06, 1e+09] Hz (got 1e+308)"),
    "corner_5e-324": (("filters", "noise", "corner_hz"), 5e-324, "filters.noise.corner_hz: must be in [1e-06, 1e+09] Hz (got 5e-324)"),
    "frequency_grid_reversed": (("frequencies_hz",), [100.0, 1.0, 50], "frequencies_hz: 'from' must be below 'to'"),
    "frequency_grid_too_fine": (("frequencies_hz",), [1.0, 100.0, 10**9], "frequencies_hz: points must be in [2, 10000]"),
    "robustness_damping_1e308": (("checks",), {"robustness": {"damping": [0.5, 1e308]}},
                                 "checks.robustness.damping[1]: must be in [0.001, 1000] (got 1e+308)"),
}


@pytest.mark.parametrize("path, value, message", SYNTH_CASES.values(), ids=SYNTH_CASES.keys())
def test_an_absurd_synth_number_is_refused_with_its_range(tmp_path, linear, path, value, message):
    synth, out = tmp_path / "synth.yaml", tmp_path / "ctrl.h5"
    synth.write_text(yaml.safe_dump(_with(SYNTH, path, value), sort_keys=False))
    result = run_cli("synth", linear, synth, "-o", out, "-q")
    assert result.returncode == 2, result.stderr
    assert message in one_error_line(result)
    assert not out.exists()


def test_the_ranges_are_in_the_schema():
    import json

    plan = json.loads(run_cli("schema", "--plan").stdout)["$defs"]
    assert plan["SecondOrderShape"]["properties"]["height"]["maximum"] == 1e6
    assert "10 times the structure's size" in plan["SecondOrderShape"]["properties"]["height"]["description"]
    assert "[1e-12, 1e+12]" in plan["Objective"]["properties"]["control_effort"]["description"]
    from tenscli.synth.spec import Filter

    fields = Filter.model_json_schema()["properties"]
    assert fields["corner_hz"]["maximum"] == 1e9 and "[1e-06, 1e+09]" in fields["corner_hz"]["description"]
    assert "0 or in [1e-12, 1e+12]" in fields["dc_gain"]["description"]
