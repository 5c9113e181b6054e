"""``tenscli synth`` (Sections 4.2.2, 5.3) on the linear models of the thesis plan."""

import json

import h5py
import numpy as np
import pytest

from tests.conftest import run_cli


@pytest.fixture(scope="module")
def controllers(thesis_controllers):
    return thesis_controllers, json.loads(thesis_controllers.with_suffix(".json").read_text())


def test_stable_and_damped_at_every_thesis_point(controllers):
    from tenscli.artifacts import read_artifact

    path, summary = controllers
    art = read_artifact(path, "synth")
    assert summary["operating_points"] == 53 and summary["all_stable"] and summary["all_reduced_stable"]
    assert np.all(art.data["closed_loop/stable"] == 1)
    # Section 5.3.2: damping from O(1e-3) open loop to >= 0.45 for the modes below about 1000 Hz
    zeta = art.data["closed_loop/min_damping"]
    assert zeta.shape == (53,) and np.all(zeta >= 0.45)
    assert summary["min_damping_below_1000_hz"]["value"] == pytest.approx(zeta.min())
    # the closed-loop poles in the artifact are the eigenvalues of plant + controller rebuilt from the artifact
    lin = read_artifact(path.parent / "lin.h5", "linearize")
    k = 40
    A, B = lin.data["linear/A"][k], lin.data["linear/B"][k]
    names = [str(n) for n in lin.data["linear/output_names"]]
    C = lin.data["linear/C"][k][[names.index(f"p{c}") for c in "1y 3y 4y 5x 5y 6x 6y 7y 8y 9y 10y 11x 11y 12x 12y".split()]]
    Ak, Bk, Ck = (art.data[f"controller/{m}"][k] for m in "ABC")
    A_cl = np.block([[A, B @ Ck], [-Bk @ C, Ak]])  # u = K (p_ref - p)
    poles = np.linalg.eigvals(A_cl)
    stored = art.data["closed_loop/eigenvalues_real"][k] + 1j * art.data["closed_loop/eigenvalues_imag"][k]
    stored = stored[~np.isnan(stored)]
    assert np.allclose(np.sort_complex(poles), np.sort_complex(stored), rtol=1e-8, atol=1e-6)
    # the default weights keep the estimator below about 3 kHz (measured 2893 Hz; a ten times smaller noise
    # weight gave 6.3 kHz modes, which held the closed-loop simulation at DOP853's stability limit)
    assert summary["fastest_closed_loop_mode [Hz]"] == pytest.approx(np.abs(stored).max() / (2 * np.pi), rel=0.05)
    assert summary["fastest_closed_loop_mode [Hz]"] < 4000
    # S + T = I on the stored grid (diagonal magnitudes cannot show it; |S| at low frequency is small)
    S = art.data["responses/S"]
    assert S.shape[0] == 3 and np.all(np.diagonal(S[:, 0], axis1=1, axis2=2) < 0.1)


def test_workers_do_not_change_the_controllers(controllers, tmp_path):
    path, _ = controllers
    out = tmp_path / "ctrl1.h5"
    assert run_cli("synth", path.parent / "lin.h5", "-o", out, "-q").returncode == 0
    with h5py.File(path) as a, h5py.File(out) as b:
        for name in ("controller/A", "controller/B", "controller/C", "closed_loop/min_damping"):
            np.testing.assert_array_equal(a[name][()], b[name][()])


@pytest.mark.parametrize("text, message", [
    ("filters:\n  effort: {dc_gain: 1.0, corner_hz: 1000}\n", "filters.effort: D12 is rank deficient"),
    ("filters:\n  noise: {dc_gain: 1.0e-6, corner_hz: 1000}\n", "filters.noise: D21 is rank deficient"),
    ("filtres: {}\n", "filtres"),
    ("configuration: three_dof\n", "configuration"),
])
def test_bad_synth_files(controllers, tmp_path, text, message):
    path, _ = controllers
    bad = tmp_path / "synth.yaml"
    bad.write_text(text)
    result = run_cli("synth", path.parent / "lin.h5", bad, "-o", tmp_path / "ctrl.h5")
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert not (tmp_path / "ctrl.h5").exists()


def test_not_a_linear_model_artifact(thesis_plan, tmp_path):
    result = run_cli("synth", thesis_plan, "-o", tmp_path / "ctrl.h5")
    assert result.returncode == 2 and "a 'plan' artifact, but a 'linearize' artifact is needed here" in result.stderr
