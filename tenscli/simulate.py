"""Feedforward runs of a planned shape change, Section 5.2.2 (``tenscli simulate``).

The reference signals p_ref, F_t,ref and L_t0,ref of the plan are spread over
the trajectory time T_traj (operating point k at ``t_k = k T_traj / K-1``) and
linearly interpolated between operating points. The feedforward rest lengths
are, by default, the thesis's better choice: Eq. (3.21) applied to the
*interpolated* p_ref and F_t,ref at every instant, so rest length, reference
shape and reference tension agree at all times. The alternative (the thesis's
first choice, worse) interpolates L_t0,ref directly. After T_traj the
references hold their last value. The run starts at rest in the equilibrium of
the first operating point and is integrated by :func:`tenscli.dynamics.simulate`,
restarted at every operating point (the schedule's slope changes there).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tenscli.blas import single_threaded
from tenscli.dynamics import DynamicModel, Simulation, equilibrium_state, simulate
from tenscli.model.structure import Structure

EQ_3_21 = "eq_3_21"
INTERPOLATE = "interpolate"


@dataclass(frozen=True)
class ReferenceSchedule:
    """Linearly interpolated references of a plan and the feedforward rest lengths (Section 5.2.2).

    ``times (K,)`` [s], ``P (K, n, dim)`` [m], ``F (K, n_t)`` [N], ``L0 (K, n_t)`` [m].
    Calling it gives ``(L_t0(t), L_t0'(t))``.
    """

    structure: Structure
    times: np.ndarray
    P: np.ndarray
    F: np.ndarray
    L0: np.ndarray
    mode: str

    @cached_property
    def _tables(self):
        """Per-segment starts and slopes, tendon end indices and E A (computed once; this is the hot path)."""
        T = self.times
        h = np.diff(T)
        s = self.structure
        return {
            "times": T.tolist(),
            "P": self.P, "dP": np.diff(self.P, axis=0) / h[:, None, None],
            "dD": np.diff(self.P[:, s.tendons[:, 1]] - self.P[:, s.tendons[:, 0]], axis=0) / h[:, None, None],
            "F": self.F, "dF": np.diff(self.F, axis=0) / h[:, None],
            "L0": self.L0, "dL0": np.diff(self.L0, axis=0) / h[:, None],
            "D": self.P[:, s.tendons[:, 1]] - self.P[:, s.tendons[:, 0]],  # tendon vectors at the points
            "EA": s.tendon_youngs_modulus * s.tendon_area,
        }

    def _segment(self, t: float) -> tuple[int, float, bool]:
        """Segment index, time into it, and whether the references still move (t < T_traj)."""
        times = self._tables["times"]
        if t >= times[-1]:
            return len(times) - 2, times[-1] - times[-2], False
        i = min(max(bisect.bisect_right(times, t) - 1, 0), len(times) - 2)
        return i, t - times[i], True

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """p_ref(t) and its rate, (n, dim) each."""
        tab = self._tables
        i, tau, moving = self._segment(t)
        rate = tab["dP"][i]
        return tab["P"][i] + tau * rate, (rate if moving else np.zeros_like(rate))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        tab = self._tables
        i, tau, moving = self._segment(t)
        if self.mode == INTERPOLATE:
            rate = tab["dL0"][i]
            return tab["L0"][i] + tau * rate, (rate if moving else np.zeros_like(rate))
        EA = tab["EA"]
        # p_ref is linear in t on a segment, so are the tendon vectors d = p_b - p_a
        d_dot = tab["dD"][i]
        d = tab["D"][i] + tau * d_dot
        F = tab["F"][i] + tau * tab["dF"][i]
        L = np.sqrt(np.einsum("ij,ij->i", d, d))
        if moving:
            L_dot, F_dot = np.einsum("ij,ij->i", d, d_dot) / L, tab["dF"][i]
        else:
            L_dot, F_dot = np.zeros_like(L), np.zeros_like(F)
        den = 1.0 + F / EA
        # Eq. (3.21), L_t0 = L_t / (1 + F_t / (E A_t)), and its time derivative
        return L / den, L_dot / den - L * (F_dot / EA) / den**2


@dataclass(frozen=True)
class FeedforwardRun:
    """A feedforward simulation with its references and the tracking error in p_cont."""

    simulation: Simulation
    schedule: ReferenceSchedule
    t_traj: float
    reference_positions: np.ndarray  # (n_s, n, dim) [m]
    error: np.ndarray  # (n_s, n_cont) [m], p - p_ref in the controlled directions
    controlled: np.ndarray  # flat indices


@single_threaded
def run_feedforward(
    structure: Structure,
    *,
    p_ref: np.ndarray,
    tendon_forces: np.ndarray,
    rest_lengths: np.ndarray,
    t_traj: float = 1.0,
    t_end: float = 1.5,
    mode: str = EQ_3_21,
    sample_rate: float = 10_000.0,
    rtol: float | None = None,
) -> FeedforwardRun:
    """Simulate the feedforward shape change of Section 5.2.2 from rest at the first operating point.

    ``p_ref (K, n, dim)``, ``tendon_forces (K, n_t)`` and ``rest_lengths (K, n_t)`` are a plan's
    references (Eq. 3.21 ties them together).
    """
    if mode not in (EQ_3_21, INTERPOLATE):
        raise ValueError(f"unknown feedforward mode {mode!r}")
    K = p_ref.shape[0]
    times = np.linspace(0.0, t_traj, K)
    schedule = ReferenceSchedule(structure, times, np.asarray(p_ref), np.asarray(tendon_forces), np.asarray(rest_lengths), mode)
    start = structure if np.array_equal(p_ref[0], structure.nodes) else None
    if start is None:
        from dataclasses import replace

        start = replace(structure, nodes=np.asarray(p_ref[0]))
    model = DynamicModel(start)
    x0 = equilibrium_state(model).x0
    kwargs = {} if rtol is None else {"rtol": rtol}
    sim = simulate(model, t_end=t_end, rest_lengths=schedule, x0=x0, sample_rate=sample_rate,
                   breaks=list(times[1:]), **kwargs)
    refs = np.array([schedule.reference(t)[0] for t in sim.time])
    controlled = structure.controlled
    error = (sim.positions - refs).reshape(len(sim.time), -1)[:, controlled]
    return FeedforwardRun(sim, schedule, t_traj, refs, error, controlled)


def slack_events(run: FeedforwardRun) -> list[dict]:
    """Every interval in which a tendon was slack: tendon, start and end [s] (end None: still slack)."""
    sim = run.simulation
    events = []
    for i in np.flatnonzero(sim.slack.any(axis=0)):
        flag = sim.slack[:, i].astype(int)
        edges = np.diff(np.concatenate([[0], flag, [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for a, b in zip(starts, ends):
            events.append({"tendon": int(i + 1), "from [s]": float(sim.time[a]),
                           "to [s]": None if b >= len(sim.time) else float(sim.time[b])})
    return sorted(events, key=lambda e: e["from [s]"])


def feedforward_summary(run: FeedforwardRun) -> dict:
    """Max and RMS error in p_cont, slack events, residual vibration after T_traj, drift, cost."""
    sim = run.simulation
    s = run.schedule.structure
    after = sim.time >= run.t_traj
    residual = run.error[after]
    names = [f"{i // s.dim + 1}{'xyz'[i % s.dim]}" for i in run.controlled]
    worst = np.unravel_index(np.argmax(np.abs(run.error)), run.error.shape)
    return {
        "stage": "simulate",
        "structure": s.spec.name,
        "feedforward": run.schedule.mode,
        "t_traj [s]": run.t_traj,
        "t_end [s]": float(sim.time[-1]),
        "samples": int(sim.time.size),
        "max_error [m]": float(np.max(np.abs(run.error))),
        "max_error_at": {"direction": names[worst[1]], "time [s]": float(sim.time[worst[0]])},
        "rms_error [m]": float(np.sqrt(np.mean(run.error**2))),
        "residual_vibration [m]": float(np.max(np.ptp(residual, axis=0)) / 2) if residual.shape[0] > 1 else None,
        "slack_events": slack_events(run),
        "max_bar_length_drift [1]": float(np.max(sim.length_drift)),
        "integrator": {"method": sim.method, "rtol": sim.rtol, "rhs_evaluations": sim.nfev, "segments": sim.segments},
    }


def feedforward_datasets(run: FeedforwardRun) -> dict:
    """The datasets of a simulation artifact."""
    from tenscli.artifacts import Dataset, structure_datasets

    sim = run.simulation
    s = run.schedule.structure
    return structure_datasets(s) | {
        "time": Dataset(sim.time, "s", "sample times (fixed rate)"),
        "positions": Dataset(sim.positions, "m", "nodal positions p(t), (n_s, n_nodes, dim)"),
        "reference_positions": Dataset(run.reference_positions, "m", "p_ref(t), linearly interpolated"),
        "error": Dataset(run.error, "m", "p - p_ref in the controlled directions p_cont (Eq. 5.2)"),
        "controlled": Dataset(run.controlled, "1", "flat indices node*dim + direction (0-based) of p_cont"),
        "rest_lengths": Dataset(sim.rest_lengths, "m", "feedforward rest lengths L_t0(t)"),
        "tendon_forces": Dataset(sim.tendon_forces, "N", "tendon forces, Eq. (2.15)"),
        "elongations": Dataset(sim.elongations, "m", "L_t - L_t0"),
        "slack": Dataset(sim.slack.astype(np.int8), "1", "1 where a tendon carries no force"),
        "invariants/bar_length_drift": Dataset(sim.length_drift, "1", "max |L_b - L_b0| / L_b0"),
        "energy/total": Dataset(sim.energy.total, "J", "kinetic + gravity + elastic energy"),
    }
