"""Closed-loop ``tenscli simulate --controller`` (Section 5.3.3, Fig. 5.17) against the feedforward run.

The thesis run: T_traj = 1 s, 1.5 s simulated. Expected values are relations
between the two runs the issue asks for (error reduction, slack, decay of the
residual vibration), and identities of the artifact (effort = commanded minus
feedforward rest lengths).
"""

import json

import numpy as np
import pytest

from tests.conftest import run_cli


def _run(plan, out, *args):
    result = run_cli("simulate", plan, "-o", out, "--json", "-q", *args)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


@pytest.fixture(scope="module")
def runs(thesis_plan, thesis_controllers, tmp_path_factory):
    d = tmp_path_factory.mktemp("feedback")
    return {
        "ff": (d / "ff.h5", _run(thesis_plan, d / "ff.h5")),
        "fb": (d / "fb.h5", _run(thesis_plan, d / "fb.h5", "--controller", thesis_controllers)),
        "fb_smooth": (d / "fbs.h5", _run(thesis_plan, d / "fbs.h5", "--controller", thesis_controllers, "--timing", "smooth")),
    }


def test_feedback_reduces_errors_and_damps_the_residual_vibration(runs):
    ff, fb = runs["ff"][1], runs["fb"][1]
    # the thesis: about an order of magnitude (Fig. 5.19); measured 16 x (max) and 204 x (RMS)
    assert fb["max_error [m]"] < ff["max_error [m]"] / 10
    assert fb["rms_error [m]"] < ff["rms_error [m]"] / 10
    # residual vibration after T_traj decays at least 10 x faster (measured 0.17 -> 110 1/s)
    assert fb["residual_decay_rate [1/s]"] > 10 * ff["residual_decay_rate [1/s]"]
    assert fb["residual_vibration [m]"] < ff["residual_vibration [m]"] / 10
    # no tendon slack during the shape change; the abrupt stop at T_traj may slacken some briefly (as in the thesis)
    assert all(e["from [s]"] >= 1.0 for e in fb["slack_events"])
    assert 0 < fb["feedback"]["max_correction [m]"] < 1e-3
    # the closed loop steps with the stabilised control by default, the open loop with scipy's
    assert fb["integrator"]["step_beta"] == 0.04 and ff["integrator"]["step_beta"] == 0.0


def test_smooth_end_avoids_slack(runs):
    fbs = runs["fb_smooth"][1]
    assert fbs["timing"] == "smooth" and fbs["slack_events"] == []
    assert fbs["max_error [m]"] < runs["fb"][1]["max_error [m]"]


def test_feedback_artifact(runs):
    from tenscli.artifacts import read_artifact

    art = read_artifact(runs["fb"][0], "simulate")
    d = art.data
    np.testing.assert_allclose(d["feedback_effort"], d["rest_lengths"] - d["feedforward_rest_lengths"], rtol=0, atol=1e-15)
    assert np.max(np.abs(d["feedback_effort"])) == pytest.approx(runs["fb"][1]["feedback"]["max_correction [m]"])
    assert [u["stage"] for u in json.loads(art.attrs["upstream"])] == ["plan", "synth"]
    assert d["controller_states"].shape[1] == 141 and int(art.attrs["feedback"]) == 1
    # tendon lengths are the lengths of the tendon vectors of the stored positions (Eq. 2.4)
    from tenscli.model.kinematics import element_lengths

    tendons = d["structure/tendons"] - 1
    k = 12345
    np.testing.assert_allclose(d["tendon_lengths"][k], element_lengths(d["positions"][k], tendons), rtol=1e-14)
    # the feedforward part of the closed-loop run is exactly the feedforward run's rest lengths
    ff = read_artifact(runs["ff"][0], "simulate").data
    np.testing.assert_allclose(d["feedforward_rest_lengths"], ff["rest_lengths"], rtol=0, atol=1e-15)


def test_controller_must_fit_the_plan(thesis_plan, thesis_linear, tmp_path):
    result = run_cli("simulate", thesis_plan, "--controller", thesis_linear, "-o", tmp_path / "x.h5")
    assert result.returncode == 2 and "a 'linearize' artifact, but a 'synth' artifact is needed here" in result.stderr
    assert not (tmp_path / "x.h5").exists()
