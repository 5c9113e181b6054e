"""Our dynamic model (tenscli.dynamics) against MuJoCo running the exported MJCF (tenscli.mjcf), issue 4.

The thesis validated its model against Adams; this does the same with an
independent engine. MuJoCo integrates the structure in joint coordinates
(bodies with the bars' mass and inertia, joints for the supports, one-sided
spatial tendons) with its fixed-step RK4 at STEP; we integrate nodal
coordinates with bar-length constraints and an adaptive DOP853. Three
scenarios, each for thesis2d (2-D, partial supports: hinge and slide joints)
and tower3d (3-D, three pinned nodes: ball joints, and free bars):

(a) at the statics equilibrium (Eq. 2.46-2.59, rest lengths Eq. 3.21) both stay put;
(b) free vibration after a small nodal velocity (consistent with the bars, DynamicModel.project);
(c) the response to a step of -1e-4 relative in one tendon's rest length.

For (b) and (c) the nodal trajectories over T_END agree to within 1 % of the
response amplitude, and the dominant frequency (the largest-amplitude mode of
a matrix-pencil fit, :func:`_modes`) to 0.1 % (the issue's tolerances). Every
tendon stays taut, where the two tendon laws coincide (see tenscli/mjcf.py for
where they differ). Measured values are in the comments and the README.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from tenscli import mjcf
from tenscli.blas import single_threaded
from tenscli.dynamics import DynamicModel, equilibrium_state, simulate
from tests.conftest import load

mujoco = pytest.importorskip("mujoco")

STEP = 1e-5  # MuJoCo's RK4 step [s]: h w_max = 0.08 for the fastest mode (1.2 kHz)
T_END = 0.2  # [s]
RATE = 10_000  # samples per second [Hz]
# Per structure: the perturbed node and direction (0-based) of (b), the stepped tendon (0-based) of (c).
CASES = {
    "thesis2d": {"node": 11, "direction": 1, "tendon": 0},  # node 12 y; tendon 1 (1-2)
    "tower3d": {"node": 15, "direction": 0, "tendon": 0},  # a top node (16), x; tendon 1 (1-6)
}
VELOCITY = 1e-3  # initial nodal velocity of (b) [m/s]
STEP_FRACTION = 1e-4  # relative rest-length step of (c)


@cache
def _setup(name: str):
    structure = load(name)
    model = DynamicModel(structure)
    return structure, model, equilibrium_state(model)


def _scenario(name: str, scenario: str):
    """Rest lengths and initial nodal velocities (n_nodes, dim) of a scenario."""
    structure, model, eq = _setup(name)
    L0 = eq.rest_lengths.copy()
    P_dot = np.zeros_like(structure.nodes)
    if scenario == "vibration":
        P_dot[CASES[name]["node"], CASES[name]["direction"]] = VELOCITY
        _, qd = model.project(model.coordinates(structure.nodes), model.coordinates(P_dot))
        P_dot = model.velocities(qd)
    elif scenario == "step":
        L0[CASES[name]["tendon"]] *= 1 - STEP_FRACTION
    return L0, P_dot


@cache
def _ours(name: str, scenario: str):
    structure, model, _ = _setup(name)
    L0, P_dot = _scenario(name, scenario)
    x0 = model.state(structure.nodes, P_dot)
    return simulate(model, t_end=T_END, rest_lengths=L0, x0=x0, sample_rate=RATE)


@cache
def _mujoco(name: str, scenario: str, step: float = STEP):
    structure, _, _ = _setup(name)
    L0, P_dot = _scenario(name, scenario)
    model, data = mjcf.load_model(structure, L0, timestep=step)
    data.qvel[:] = mjcf.joint_velocities(model, data, P_dot)
    return mjcf.simulate_mujoco(model, data, structure, t_end=T_END, sample_rate=RATE)


@single_threaded  # two BLAS threads make this SVD 20x slower on a busy 2-core machine
def _modes(y: np.ndarray, dt: float, order: int):
    """Poles s [1/s] and complex amplitudes of ``y_k = sum_i a_i exp(s_i k dt)``: a matrix-pencil fit.

    The signal's Hankel matrix is truncated to its ``order`` leading singular
    vectors (a total-least-squares fit of ``order`` damped exponentials); the poles
    are the eigenvalues of the shift between its rows, the amplitudes a linear
    least-squares fit (Hua and Sarkar's matrix pencil method). Exact for a sum of
    ``order`` damped sinusoids without noise.
    """
    n = y.size
    rows = np.lib.stride_tricks.sliding_window_view(y, n // 2 + 1)
    V = np.linalg.svd(rows, full_matrices=False)[2][:order].T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    z = z[np.abs(z) > 1e-12]  # a rank-deficient pencil has zero eigenvalues: no mode
    basis = z[None, :] ** np.arange(n)[:, None]
    amplitudes = np.linalg.lstsq(basis, y.astype(complex), rcond=None)[0]
    return np.log(z) / dt, amplitudes


def _dominant_frequency(time: np.ndarray, positions: np.ndarray, channel: int, n_dof: int) -> float:
    """Frequency [Hz] of the largest-amplitude oscillating mode in one nodal coordinate (samples decimated to 5 kHz)."""
    y = positions.reshape(len(time), -1)[::2, channel]
    s, a = _modes(y - y[-1], 2 * (time[1] - time[0]), 2 * n_dof + 1)
    oscillating = np.abs(s.imag) > 2 * np.pi * 1.0  # not the static offset
    k = np.flatnonzero(oscillating)[np.argmax(np.abs(a[oscillating]))]
    return abs(s[k].imag) / (2 * np.pi)


def _compare(name: str, scenario: str):
    structure, model, _ = _setup(name)
    ours, theirs = _ours(name, scenario), _mujoco(name, scenario)
    assert np.array_equal(ours.time.shape, theirs.time.shape) and np.allclose(ours.time, theirs.time, atol=1e-12)
    assert not ours.slack.any() and not ours.transitions  # taut throughout: the tendon laws coincide
    motion = ours.positions - structure.nodes
    amplitude = np.max(np.abs(motion))
    error = np.max(np.abs(ours.positions - theirs.positions)) / amplitude
    channel = int(np.argmax(np.ptp(motion.reshape(len(ours.time), -1), axis=0)))
    n_dof = model.n_q - structure.n_bars
    f_ours = _dominant_frequency(ours.time, ours.positions, channel, n_dof)
    f_theirs = _dominant_frequency(theirs.time, theirs.positions, channel, n_dof)
    return amplitude, error, f_ours, f_theirs


# -- the export ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", CASES)
def test_exported_model_has_our_masses_coordinates_and_tendon_forces(name):
    structure, model, eq = _setup(name)
    mj, data = mjcf.load_model(structure, eq.rest_lengths, timestep=STEP)
    # Bodies carry the bars' mass; one coordinate per degree of freedom of our model,
    # plus the unexcited spin of each free or ball joint (thesis2d: 15 DOFs, Section 5.2.3).
    assert np.allclose(mj.body_mass[1:], structure.bar_masses, rtol=1e-15)
    spins = sum(j.rotation in ("free", "ball") for j in mjcf.bar_joints(structure))
    assert mj.nv == model.n_q - structure.n_bars + spins
    assert np.allclose(mjcf.node_positions(mj, data, structure.dim), structure.nodes, atol=1e-15)
    # At the file shape MuJoCo's tendons carry the statics forces (Eq. 2.15 with Eq. 3.21):
    # the spring force is stiffness (L - L0) outside the dead band [0, L0].
    k = mj.tendon_stiffness
    assert np.allclose(k * (data.ten_length - eq.rest_lengths), eq.tendon_forces, rtol=1e-9)


# -- (a) equilibrium -----------------------------------------------------------------------


@pytest.mark.parametrize("name", CASES)
def test_both_stay_put_at_the_statics_equilibrium(name):
    structure, _, _ = _setup(name)
    ours, theirs = _ours(name, "rest"), _mujoco(name, "rest")
    drift_ours = np.max(np.abs(ours.positions - structure.nodes))
    drift_theirs = np.max(np.abs(theirs.positions - structure.nodes))
    # [m] over 0.2 s; measured: thesis2d 1.3e-11 (ours), 7.8e-16 (MuJoCo); tower3d 2.1e-11, 9.3e-15
    assert drift_ours < 1e-9 and drift_theirs < 1e-9, (drift_ours, drift_theirs)


# -- (b) free vibration, (c) rest-length step ---------------------------------------------


@pytest.mark.parametrize("scenario", ["vibration", "step"])
@pytest.mark.parametrize("name", CASES)
def test_trajectories_and_dominant_frequency_agree_with_mujoco(name, scenario):
    amplitude, error, f_ours, f_theirs = _compare(name, scenario)
    # Issue 4: within 1 % of the response amplitude over 0.2 s, and the dominant frequency to 0.1 %.
    # Measured (error / amplitude, frequency difference): see the README, "Validation against MuJoCo".
    assert error <= 0.01, f"max |P_ours - P_mujoco| = {error:.2e} of the amplitude {amplitude:.3g} m"
    assert f_ours == pytest.approx(f_theirs, rel=1e-3), (f_ours, f_theirs)


@pytest.mark.parametrize("name", CASES)
def test_mujoco_step_has_converged(name):
    # RK4 at STEP against 2 STEP: the difference bounds the error of the STEP run (by ~15x, fourth
    # order); it is far below the 1 % tolerance, so the comparison above measures the models.
    structure, _, _ = _setup(name)
    fine, coarse = _mujoco(name, "step"), _mujoco(name, "step", 2 * STEP)
    amplitude = np.max(np.abs(fine.positions - structure.nodes))
    assert np.max(np.abs(fine.positions - coarse.positions)) <= 1e-4 * amplitude
