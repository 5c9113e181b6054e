"""Plant order reduction before synthesis (issue 15, part 3; :mod:`tenscli.synth.reduction`) and the H2 design
of a plant with a direct term D22 (the reduced plant's), against independent computations: the full model's
eigenvalues and frequency response, a Lyapunov solution of the closed loop with D22 in it, and python-control's
``h2syn`` on the plant without the direct term."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest

from tenscli.synth.h2 import closed_loop_weighted, h2_controller, h2_norm
from tenscli.synth.plant import augmented_plant
from tenscli.synth.reduction import plant_basis, reduce_plant
from tenscli.synth.spec import SynthSpec
from tests.conftest import run_cli


def _response(A, B, C, D, f_hz):
    s = 2j * np.pi * f_hz
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + (0.0 if D is None else D)


def test_the_modal_basis_keeps_the_slow_modes_and_the_static_response(thesis_plant):
    full = np.linalg.eigvals(thesis_plant.A)
    basis = plant_basis(thesis_plant, max_frequency_hz=500.0)
    slow = np.sort_complex(full[np.abs(full) < 2 * np.pi * 500.0])
    assert basis.order == slow.size == 12 and np.max(np.abs(basis.W.T @ basis.V - np.eye(12))) < 1e-12
    reduced = reduce_plant(thesis_plant, basis)
    kept = np.sort_complex(np.linalg.eigvals(reduced.A))
    assert np.max(np.abs(kept - slow) / np.abs(slow)) < 1e-12  # the invariant subspace: its eigenvalues exactly
    for C, D, C_r, D_r in ((thesis_plant.C_p, None, reduced.C_p, reduced.D_p),
                           (thesis_plant.C_F, thesis_plant.D_F, reduced.C_F, reduced.D_F),
                           (thesis_plant.C_L, None, reduced.C_L, reduced.D_L)):
        # the truncated modes lie above 500 Hz: what they add grows as f / 500 Hz (their damping's share; measured
        # up to 5e-5 at 1 Hz and 6e-4 at 10 Hz, in the forces); at 0 Hz the direct term makes it exact
        for f_hz, tol in ((0.0, 1e-10), (1.0, 1e-4), (10.0, 1e-3)):
            G = _response(thesis_plant.A, thesis_plant.B, C, D, f_hz)
            G_r = _response(reduced.A, reduced.B, C_r, D_r, f_hz)
            assert np.max(np.abs(G_r - G)) <= tol * np.max(np.abs(G))
    # a complex pair is never split: 13 states asked for keep 14
    assert plant_basis(thesis_plant, modes=13).order == 14


def test_the_h2_design_of_a_plant_with_a_direct_term(thesis_plant):
    spec = SynthSpec()
    P = augmented_plant(reduce_plant(thesis_plant, plant_basis(thesis_plant, max_frequency_hz=700.0)), spec)
    assert np.max(np.abs(P.D22)) > 1e-3  # the static response of the truncated modes reaches the measurement
    ones = np.ones(P.n)
    ours = h2_controller(P, ones)
    # closed loop with D22 inside (x_c' = A_k x_c + B_k (C2 x + D21 w + D22 u)) by a Lyapunov solve
    lyapunov = h2_norm(*closed_loop_weighted(P, ours.controller, ones))
    assert lyapunov == pytest.approx(ours.norm, rel=1e-8)
    # the optimum does not depend on D22 (loop shifting): h2syn on the plant without it gives the same norm
    Ps = control.ss(P.A, np.hstack([P.B1, P.B2]), np.vstack([P.C1, P.C2]),
                    np.block([[P.D11, P.D12], [P.D21, np.zeros_like(P.D22)]]))
    K = control.h2syn(Ps, P.C2.shape[0], P.B2.shape[1])
    A_cl = np.block([[P.A, P.B2 @ K.C], [K.B @ P.C2, K.A]])
    B_cl = np.vstack([P.B1, K.B @ P.D21])
    C_cl = np.hstack([P.C1, P.D12 @ K.C])
    assert h2_norm(A_cl, B_cl, C_cl) == pytest.approx(ours.norm, rel=1e-6)


def test_synth_with_a_reduced_plant_reports_the_check_on_the_whole_model(thesis_linear, tmp_path):
    spec = tmp_path / "reduced.yaml"
    spec.write_text("plant_reduction: {method: modal, max_frequency_hz: 1100}\n")
    out = tmp_path / "ctrl.h5"
    result = run_cli("synth", thesis_linear, spec, "-o", out, "--json", "-q", "--workers", "2")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    reduction = summary["plant_reduction"]
    assert reduction["states"] == 28 and reduction["of"] == 30 and reduction["fastest kept [Hz]"] < 1100
    # the thesis controllers reach beyond 1 kHz (their fastest closed-loop mode is at 2.9 kHz): the 1.2 kHz mode
    # left out of the design destabilises the loop, and the check on the whole linear model says so
    assert reduction["stable_on_full_model"] < summary["operating_points"] and not summary["all_stable"]
    import h5py

    with h5py.File(out) as f:
        assert f["plant_reduction/V"].shape == (53, 30, 28) and f["controller/A"].shape[1] == 141 - 2  # the augmented plant: 141 states with the whole model
        assert f["closed_loop/stable"][()].sum() == reduction["stable_on_full_model"]


@pytest.mark.parametrize("text, message", [
    ("{method: modal, modes: 0}", "plant_reduction.modes: must be in [1, 1e+06] (got 0)"),
    ("{method: modal}", "method modal needs exactly one of 'modes' and 'max_frequency_hz'"),
    ("{method: none, modes: 4}", "'modes' and 'max_frequency_hz' need method: modal"),
    ("{method: modal, modes: 30}", "plant_reduction.modes: 30 states kept of a plant of 30: nothing to reduce"),
    ("{method: modal, max_frequency_hz: 10}", "no mode of the plant lies below 10 Hz"),
])
def test_bad_reductions_are_one_line_and_exit_2(thesis_linear, tmp_path, text, message):
    spec = tmp_path / "bad.yaml"
    spec.write_text(f"plant_reduction: {text}\n")
    result = run_cli("synth", thesis_linear, spec, "-o", tmp_path / "ctrl.h5")
    assert result.returncode == 2 and not (tmp_path / "ctrl.h5").exists()
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tenscli: error:") and message in lines[0]
