"""``tenscli simulate`` (feedforward, Section 5.2.2) on the thesis plan, shortened in time."""

import json

import numpy as np
import pytest

from tests.conftest import STRUCTURES, run_cli


@pytest.fixture(scope="module")
def plan_artifact(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "plan.h5"
    assert run_cli("plan", STRUCTURES / "thesis2d.yaml", "-o", out, "-q").returncode == 0
    return out


def test_feedforward_run(plan_artifact, tmp_path):
    from tenscli.artifacts import read_artifact

    out = tmp_path / "sim.h5"
    # T_traj = 0.2 s keeps the test short; the thesis's 1 s / 1.5 s run is in the README figures.
    result = run_cli("simulate", plan_artifact, "-o", out, "--t-traj", "0.2", "--t-end", "0.25", "--json", "-q")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    art = read_artifact(out, "simulate")
    assert json.loads(art.attrs["upstream"])[0]["stage"] == "plan"
    error, time = art.data["error"], art.data["time"]
    assert art.units["error"] == "m" and np.allclose(np.diff(time), 1e-4)
    assert error.shape[1] == 15  # p_cont of Eq. (5.2)
    assert np.max(np.abs(error[0])) < 1e-12  # starts at rest in the first operating point's equilibrium
    assert np.max(art.data["invariants/bar_length_drift"]) < 1e-9
    # it follows the 5 cm shape change to within a few per cent of it
    assert summary["max_error [m]"] < 0.05 * 0.05
    assert summary["max_error [m]"] == pytest.approx(np.max(np.abs(error)), rel=1e-12)


def test_feedforward_rest_lengths_hit_the_plan_at_operating_points(plan_artifact):
    # Eq. (3.21) on interpolated p_ref, F_t,ref reproduces L_t0,ref exactly at every operating point.
    from tenscli.artifacts import read_artifact
    from tenscli.model.spec import StructureSpec
    from tenscli.model.structure import Structure
    from tenscli.simulate import EQ_3_21, INTERPOLATE, ReferenceSchedule

    art = read_artifact(plan_artifact, "plan")
    s = Structure.from_spec(StructureSpec.model_validate_json(art.structure_json))
    P, F, L0 = art.data["plan/p_ref"], art.data["plan/tendon_forces"], art.data["plan/rest_lengths"]
    times = np.linspace(0, 1.0, P.shape[0])
    for mode in (EQ_3_21, INTERPOLATE):
        schedule = ReferenceSchedule(s, times, P, F, L0, mode)
        for k in (0, 17, 52):
            assert np.allclose(schedule(times[k])[0], L0[k], rtol=1e-14)
    # the rate is the derivative of the schedule (central difference inside a segment)
    schedule = ReferenceSchedule(s, times, P, F, L0, EQ_3_21)
    t, h = 0.5 * (times[10] + times[11]), 1e-7
    fd = (schedule(t + h)[0] - schedule(t - h)[0]) / (2 * h)
    assert np.allclose(schedule(t)[1], fd, rtol=1e-6, atol=1e-8)  # FD noise ~1e-16 m / 1e-7 s


def test_wrong_artifact_stage(tmp_path):
    statics = tmp_path / "statics.h5"
    assert run_cli("statics", STRUCTURES / "cross2d.yaml", "-o", statics, "-q").returncode == 0
    result = run_cli("simulate", statics)
    assert result.returncode == 2
    assert "a 'statics' artifact, but a 'plan' artifact is needed here" in result.stderr


@pytest.mark.parametrize("args, message", [
    (("--t-end", "inf"), "--t-end: expected a finite positive number, got inf"),
    (("--t-traj", "inf"), "--t-traj: expected a finite positive number, got inf"),
    (("--t-end", "1e9"), "--t-end 1e+09 s at --sample-rate 10000 Hz is 1e+13 samples; at most 1e+07"),
    (("--sample-rate", "1e9"), "--t-end 1.5 s at --sample-rate 1e+09 Hz is 1.5e+09 samples; at most 1e+07"),
    (("--friction", "1e-6@1e9"), "--friction: 1e+09 Hz over 1.5 s is 7.5e+10 signal knots"),
])
def test_absurd_durations_rates_and_bands_are_refused_before_any_allocation(plan_artifact, tmp_path, args, message):
    # issue 16: these ended in tracebacks or exhausted memory; the bound is named in the message
    result = run_cli("simulate", plan_artifact, "-o", tmp_path / "sim.h5", *args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tenscli: error: ") and message in lines[0]
    assert not (tmp_path / "sim.h5").exists()


def test_the_tolerances_converge_to_the_tight_run(plan_artifact, tmp_path):
    # the same 0.1 s of the thesis shape change at --rtol 1e-6, 1e-9 and (the reference) 1e-13 with the default
    # --atol scaled alike: DOP853 is 8th order, so the position error falls with the tolerance
    from tenscli.artifacts import read_artifact

    runs = {}
    for rtol, atol in (("1e-6", "1e-8"), ("1e-9", "1e-11"), ("1e-13", "1e-15")):
        out = tmp_path / f"sim{rtol}.h5"
        done = run_cli("simulate", plan_artifact, "-o", out, "--t-traj", "0.2", "--t-end", "0.1", "--rtol", rtol,
                       "--atol", atol, "--json", "-q")
        assert done.returncode == 0, done.stderr
        art = read_artifact(out, "simulate")
        assert art.attrs["rtol"] == float(rtol) and art.attrs["atol_m"] == float(atol)
        runs[rtol] = (art.data["positions"], json.loads(done.stdout)["integrator"]["rhs_evaluations"])
    reference = runs["1e-13"][0]
    loose, tight = (float(np.max(np.abs(runs[r][0] - reference))) for r in ("1e-6", "1e-9"))
    assert tight < loose and tight < 1e-9  # metres, on a 5 cm motion
    assert runs["1e-6"][1] <= runs["1e-9"][1] <= runs["1e-13"][1]


@pytest.mark.parametrize("option, value", [("--rtol", "0"), ("--rtol", "1"), ("--rtol", "nan"), ("--atol", "-1e-9"),
                                           ("--atol", "inf")])
def test_bad_tolerances_are_refused(plan_artifact, tmp_path, option, value):
    out = tmp_path / "sim.h5"
    done = run_cli("simulate", plan_artifact, "-o", out, option, value, "-q")
    assert done.returncode == 2 and not out.exists()
    assert done.stderr.count("\n") == 1 and done.stderr.startswith(f"tenscli: error: {option}: ")


def test_a_wall_time_bound_stops_the_run_naming_the_time_reached(plan_artifact, tmp_path):
    # issue 16: every loop has a bound; --max-wall-time bounds the integration (exit 5, nothing written)
    out = tmp_path / "sim.h5"
    result = run_cli("simulate", plan_artifact, "-o", out, "--t-end", "60", "--sample-rate", "100",
                     "--max-wall-time", "0.5")
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 5 and len(lines) == 1, result.stderr
    assert "the wall-time limit of 0.5 s (--max-wall-time) was reached at t = " in lines[0] and "of 60 s" in lines[0]
    assert not out.exists() and not list(tmp_path.glob(".*tmp-*"))
