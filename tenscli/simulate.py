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

from dataclasses import dataclass, replace
from functools import cached_property
from typing import Callable

import numpy as np

from tenscli.blas import single_threaded
from tenscli.dynamics import (
    COMPILED, DynamicModel, LinearController, NodalLoads, Simulation, equilibrium_state, rest_lengths_at, simulate,
)
from tenscli.dynamics_kernels import (
    MODE_EQ_3_21, MODE_INTERPOLATE, PiecewiseLinear, RestLengthTable, kernel_array, piecewise_linear, piecewise_linear_batch,
    rest_length_table,
)
from tenscli.model.structure import Structure

EQ_3_21 = "eq_3_21"
INTERPOLATE = "interpolate"
LINEAR = "linear"
SMOOTH = "smooth"


def operating_point_times(K: int, t_traj: float, timing: str = LINEAR) -> np.ndarray:
    """When the references pass operating points 0..K-1 [s].

    ``linear``: ``t_k = k T_traj / (K-1)`` (Section 5.2.2), a constant pace that stops
    abruptly at T_traj. ``smooth``: the progress ``k / (K-1)`` follows the minimum-jerk law
    ``s(t) = 10 tau^3 - 15 tau^4 + 6 tau^5``, ``tau = t / T_traj``, which starts and ends with
    zero velocity and acceleration (the smooth stop Section 5.3.3 recommends; the peak
    pace is 1.875 x the linear one); ``t_k`` solves ``s(t_k) = k / (K-1)``.
    """
    progress = np.linspace(0.0, 1.0, K)
    if timing == LINEAR:
        return t_traj * progress
    if timing != SMOOTH:
        raise ValueError(f"unknown timing {timing!r} (expected '{LINEAR}' or '{SMOOTH}')")
    from scipy.optimize import brentq

    law = lambda tau, target: tau**3 * (10 - 15 * tau + 6 * tau**2) - target  # noqa: E731
    inner = [brentq(law, 0.0, 1.0, args=(p,), xtol=1e-15) for p in progress[1:-1]]
    return t_traj * np.concatenate([[0.0], inner, [1.0]])


@dataclass(frozen=True)
class ReferenceSchedule:
    """Linearly interpolated references of a plan and the feedforward rest lengths (Section 5.2.2).

    ``times (K,)`` [s], ``P (K, n, dim)`` [m], ``F (K, n_t)`` [N], ``L0 (K, n_t)`` [m].
    Calling it gives ``(L_t0(t), L_t0'(t))``; after the last point the references hold
    their last value. The rest lengths are evaluated from :meth:`rest_length_table` by
    the compiled :func:`tenscli.dynamics_kernels.rest_lengths_into` -- the same function
    the compiled integrator calls -- and p_ref from :meth:`reference_table`.
    """

    structure: Structure
    times: np.ndarray
    P: np.ndarray
    F: np.ndarray
    L0: np.ndarray
    mode: str

    @cached_property
    def _rest_length_table(self) -> RestLengthTable:
        s = self.structure
        EA = s.tendon_youngs_modulus * s.tendon_area
        if self.mode == INTERPOLATE:
            return rest_length_table(MODE_INTERPOLATE, self.times, np.asarray(self.L0)[:, :, None], EA)
        # p_ref is linear in t on a segment, so are the tendon vectors d = p_b - p_a: interpolate [d, F_t]
        D = self.P[:, s.tendons[:, 1]] - self.P[:, s.tendons[:, 0]]
        return rest_length_table(MODE_EQ_3_21, self.times, np.concatenate([D, np.asarray(self.F)[:, :, None]], axis=2), EA)

    def rest_length_table(self) -> RestLengthTable:
        """The schedule as a :class:`~tenscli.dynamics_kernels.RestLengthTable` (mode Eq. 3.21 or interpolate)."""
        return self._rest_length_table

    def reference_table(self, indices: np.ndarray | None = None) -> PiecewiseLinear:
        """p_ref(t) as a :class:`~tenscli.dynamics_kernels.PiecewiseLinear` table, flat as p; ``indices``: those entries only.

        E.g. the reference r(t) of a :class:`tenscli.dynamics.LinearController` on p_cont.
        """
        flat = np.asarray(self.P, dtype=float).reshape(self.P.shape[0], -1)
        return piecewise_linear(self.times, flat if indices is None else flat[:, np.asarray(indices, dtype=int)])

    def tendon_vector_table(self) -> PiecewiseLinear:
        """The tendon vectors d = p_b - p_a of p_ref(t), flat (n_t * dim columns): linear in t, as p_ref.

        The reference of a controller that measures tendon lengths is their length,
        ``L_t(p_ref(t)) = |d(t)|`` (Eq. 2.4), which the compiled loop evaluates; interpolating
        the lengths at the operating points instead would be off by up to 1.5e-6 m between
        the thesis plan's points (the tendons turn), ten times the loop's RMS error.
        """
        s = self.structure
        D = self.P[:, s.tendons[:, 1]] - self.P[:, s.tendons[:, 0]]
        return piecewise_linear(self.times, D.reshape(D.shape[0], -1))

    @cached_property
    def _reference(self) -> PiecewiseLinear:
        return self.reference_table()

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """p_ref(t) and its rate, (n, dim) each."""
        P, rate = self.references(np.array([t], dtype=float))
        return P[0], rate[0]

    def references(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """p_ref and its rate at several times, (len(times), n, dim) each."""
        tab = self._reference
        P, rate = piecewise_linear_batch(tab.times, tab.values, tab.slopes, kernel_array(np.asarray(times, dtype=float)))
        shape = (len(times),) + self.P.shape[1:]
        return P.reshape(shape), rate.reshape(shape)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return rest_lengths_at(self._rest_length_table, t)


@dataclass(frozen=True)
class FeedforwardRun:
    """A feedforward simulation with its references and the tracking error in p_cont."""

    simulation: Simulation
    schedule: ReferenceSchedule
    t_traj: float
    reference_positions: np.ndarray  # (n_s, n, dim) [m]
    error: np.ndarray  # (n_s, n_cont) [m], p - p_ref in the controlled directions
    controlled: np.ndarray  # flat indices
    feedforward_rest_lengths: np.ndarray | None = None  # (n_s, n_t) [m], with a controller in the loop
    timing: str = LINEAR
    noise: np.ndarray | None = None  # (n_s, n_y) [m], measurement noise on the measured signals at the samples
    friction: np.ndarray | None = None  # (n_s, n_t) [m], rest-length disturbance at the samples

    @property
    def feedback_effort(self) -> np.ndarray | None:
        """The controller's rest-length corrections u_fb (n_s, n_t) [m] (Fig. 5.22), or None without one.

        The rest lengths are ``L_t0,ff + d + u_fb`` (d the friction disturbance, if any)."""
        if self.feedforward_rest_lengths is None:
            return None
        u = self.simulation.rest_lengths - self.feedforward_rest_lengths
        return u if self.friction is None else u - self.friction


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
    atol: float | np.ndarray | None = None,
    method: str = COMPILED,
    loads: NodalLoads | np.ndarray | None = None,
    controller: "LinearController | ControllerSchedule | None" = None,
    timing: str = LINEAR,
    perturbation: np.ndarray | None = None,
    noise: PiecewiseLinear | None = None,
    friction: PiecewiseLinear | None = None,
    progress: "Callable[[float], None] | None" = None,
    step_beta: float | None = None,
) -> FeedforwardRun:
    """Simulate the feedforward shape change of Section 5.2.2 from rest at the first operating point.

    ``p_ref (K, n, dim)``, ``tendon_forces (K, n_t)`` and ``rest_lengths (K, n_t)`` are a plan's
    references (Eq. 3.21 ties them together). ``rtol``, ``atol``, ``method`` (default the
    compiled DOP853), ``loads`` (w(t), Eq. 2.14) and ``controller`` go to
    :func:`tenscli.dynamics.simulate` (None: its defaults); a :class:`ControllerSchedule`
    (the controllers of a synth artifact) is put in the loop of Fig. 5.17.
    ``timing`` places the operating points in time (:func:`operating_point_times`:
    ``linear``, the thesis's constant pace with its abrupt stop at T_traj, or ``smooth``,
    a minimum-jerk time law that starts and stops at rest, Section 5.3.3's
    recommendation). ``perturbation`` (n_nodes, dim) [m] displaces the initial shape
    (projected onto the bar-length constraints), at rest. ``noise`` n(t) on what the
    controller measures (needs a controller) and ``friction`` d(t) on the rest lengths are tables as
    :func:`measurement_noise` and :func:`actuator_friction` make them. ``progress``
    receives the simulated time reached and ``step_beta`` sets the step-size control (both see
    :func:`tenscli.dynamics.simulate`).
    """
    if mode not in (EQ_3_21, INTERPOLATE):
        raise ValueError(f"unknown feedforward mode {mode!r}")
    K = p_ref.shape[0]
    times = operating_point_times(K, t_traj, timing)
    schedule = ReferenceSchedule(structure, times, np.asarray(p_ref), np.asarray(tendon_forces), np.asarray(rest_lengths), mode)
    start = structure if np.array_equal(p_ref[0], structure.nodes) else replace(structure, nodes=np.asarray(p_ref[0]))
    model = DynamicModel(start)
    x0 = equilibrium_state(model).x0
    if perturbation is not None:
        q, qd = model.project(model.coordinates(np.asarray(p_ref[0]) + perturbation), np.zeros(model.n_q))
        x0 = np.concatenate([q, qd])
    if isinstance(controller, ControllerSchedule):
        controller = controller.linear_controller(schedule)
    if noise is not None:
        if controller is None:
            raise ValueError("measurement noise needs a controller in the loop (it enters through the measurement)")
        controller = replace(controller, noise=noise)
    kwargs = {} if rtol is None else {"rtol": rtol}
    if atol is not None:
        kwargs["atol"] = atol
    sim = simulate(model, t_end=t_end, rest_lengths=schedule, x0=x0, sample_rate=sample_rate,
                   breaks=list(times[1:]), method=method, loads=loads, controller=controller, disturbance=friction,
                   progress=progress, step_beta=step_beta, **kwargs)
    refs = schedule.references(sim.time)[0]
    controlled = structure.controlled
    error = (sim.positions - refs).reshape(len(sim.time), -1)[:, controlled]
    feedforward = None
    ts = kernel_array(np.asarray(sim.time, dtype=float))
    if controller is not None:
        from tenscli.dynamics_kernels import rest_lengths_batch

        feedforward = rest_lengths_batch(schedule.rest_length_table(), ts)[0]
    at = lambda table: None if table is None else piecewise_linear_batch(table.times, table.values, table.slopes, ts)[0]  # noqa: E731
    return FeedforwardRun(sim, schedule, t_traj, refs, error, controlled, feedforward, timing, at(noise), at(friction))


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
        "timing": run.timing,
        "t_traj [s]": run.t_traj,
        "t_end [s]": float(sim.time[-1]),
        "samples": int(sim.time.size),
        "max_error [m]": float(np.max(np.abs(run.error))),
        "max_error_at": {"direction": names[worst[1]], "time [s]": float(sim.time[worst[0]])},
        "rms_error [m]": float(np.sqrt(np.mean(run.error**2))),
        "residual_vibration [m]": float(np.max(np.ptp(residual, axis=0)) / 2) if residual.shape[0] > 1 else None,
        "residual_decay_rate [1/s]": residual_decay_rate(run),
        "slack_events": slack_events(run),
        "max_bar_length_drift [1]": float(np.max(sim.length_drift)),
        "energy [J]": {"initial": float(sim.energy.total[0]), "final": float(sim.energy.total[-1]),
                       "final_kinetic": float(sim.energy.kinetic[-1])},
        "integrator": {"method": sim.method, "rtol": sim.rtol, "step_beta": sim.step_beta, "rhs_evaluations": sim.nfev,
                       "segments": sim.segments},
    } | _feedback_summary(run) | _signals_summary(run) | _distance_summary(run)


def _signals_summary(run: FeedforwardRun) -> dict:
    """RMS of the measurement noise and friction at the samples (present keys only where given)."""
    rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
    out = {}
    if run.noise is not None:
        out["measurement_noise_rms [m]"] = rms(run.noise)
    if run.friction is not None:
        out["friction_rms [m]"] = rms(run.friction)
    return out


def residual_decay_rate(run: FeedforwardRun, window: float = 0.01) -> float | None:
    """Exponential decay rate [1/s] of the residual vibration after T_traj, or None if too short.

    The envelope is the largest |error| in p_cont per ``window`` [s] after T_traj; the
    rate is minus the slope of a straight-line fit to its logarithm, over the windows
    until the envelope falls below 1e-3 of the first one (the numerical floor).
    """
    time, error = run.simulation.time, run.error
    edges = np.arange(run.t_traj, time[-1] + 1e-12, window)
    if edges.size < 4:
        return None
    env = np.array([np.max(np.abs(error[(time >= a) & (time < a + window)]), initial=0.0) for a in edges[:-1]])
    keep = np.flatnonzero(env > 1e-3 * env[0])
    last = keep[-1] + 1 if keep.size else 0
    if last < 3:
        return None
    centres = edges[:last] + window / 2
    return float(-np.polyfit(centres, np.log(env[:last]), 1)[0])


def _feedback_summary(run: FeedforwardRun) -> dict:
    u = run.feedback_effort
    if u is None:
        return {"feedback": None}
    worst = np.unravel_index(np.argmax(np.abs(u)), u.shape)
    return {"feedback": {"max_correction [m]": float(np.max(np.abs(u))), "at_tendon": int(worst[1] + 1),
                         "at_time [s]": float(run.simulation.time[worst[0]]),
                         "rms_correction [m]": float(np.sqrt(np.mean(u**2)))}}


def _distance_summary(run: FeedforwardRun) -> dict:
    d = min_element_distance(run)
    if d is None:
        return {}
    k = int(np.argmin(d.clearance))
    return {"min_element_clearance": {"clearance [m]": float(d.clearance[k]), "time [s]": float(d.time[k]),
                                      "elements": [int(e) + 1 for e in d.pairs[k]]}}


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
        "tendon_lengths": Dataset(sim.elongations + sim.rest_lengths, "m", "tendon lengths L_t, Eq. (2.4)"),
        "elongations": Dataset(sim.elongations, "m", "L_t - L_t0"),
        "slack": Dataset(sim.slack.astype(np.int8), "1", "1 where a tendon carries no force"),
        "invariants/bar_length_drift": Dataset(sim.length_drift, "1", "max |L_b - L_b0| / L_b0"),
        "energy/total": Dataset(sim.energy.total, "J", "kinetic + gravity + elastic + load energy"),
        "energy/kinetic": Dataset(sim.energy.kinetic, "J", "kinetic energy"),
        "energy/elastic": Dataset(sim.energy.elastic, "J", "elastic energy of the tendons"),
        "invariants/bar_length_rate_drift": Dataset(sim.rate_drift, "1/s", "max |L_b'| / L_b0"),
    } | _optional_datasets(run)


def _optional_datasets(run: FeedforwardRun) -> dict:
    from tenscli.artifacts import Dataset

    out = {}
    if run.feedback_effort is not None:
        out["feedback_effort"] = Dataset(run.feedback_effort, "m", "rest-length corrections u_fb of the controller (Fig. 5.22)")
        out["feedforward_rest_lengths"] = Dataset(run.feedforward_rest_lengths, "m", "the feedforward part L_t0,ff(t)")
        out["controller_states"] = Dataset(run.simulation.controller_states, "1", "controller states x_c (scaled)")
    if run.noise is not None:
        out["measurement_noise"] = Dataset(run.noise, "m", "measurement noise n(t) on the measured signals (p_cont or L_t: the controller reads y + n - y_ref)")
    if run.friction is not None:
        out["friction"] = Dataset(run.friction, "m", "actuator friction d(t): rest-length disturbance (rest_lengths include it)")
    d = min_element_distance(run)
    if d is not None:
        out["collision/time"] = Dataset(d.time, "s", "times of the distance check (every 10th sample)")
        out["collision/min_clearance"] = Dataset(d.clearance, "m", "smallest element clearance (distance minus radii), Section 3.2")
        out["collision/closest_pair"] = Dataset(d.pairs + 1, "1", "the closest element pair (tendons first, then bars)", {"numbering": "1-based"})
    return out


@dataclass(frozen=True)
class ElementDistances:
    """The smallest clearance between any two elements over time (Section 3.2), and which pair."""

    time: np.ndarray
    clearance: np.ndarray  # [m]
    pairs: np.ndarray  # (n, 2) 0-based element indices (S = [S_t; S_b])


def min_element_distance(run: FeedforwardRun, every: int = 10) -> ElementDistances | None:
    """Element clearances at every ``every``-th sample when the structure's collision check is on, else None.

    Section 3.2 advises checking collisions during a simulated shape change, since the
    plan checks only the operating points; the exact segment distances of
    :func:`tenscli.checks.collision.segment_distances` (Eq. 3.7-3.10) are used.
    """
    from tenscli.checks.collision import candidate_pairs, element_segments, segment_distances

    s = run.schedule.structure
    if not s.collision_check:
        return None
    elements, radii = s.elements, s.element_radii
    pairs = candidate_pairs(elements)
    if pairs.size == 0:
        return None
    idx = np.arange(0, run.simulation.time.size, every)
    clear = np.empty(idx.size)
    closest = np.empty((idx.size, 2), dtype=int)
    margin = radii[pairs[:, 0]] + radii[pairs[:, 1]]
    for j, k in enumerate(idx):
        distance, _ = segment_distances(*element_segments(run.simulation.positions[k], elements, pairs))
        c = distance - margin
        m = int(np.argmin(c))
        clear[j], closest[j] = c[m], pairs[m]
    return ElementDistances(run.simulation.time[idx], clear, closest)


# -- feedback (Section 5.3.3) ---------------------------------------------------------------------------

#: Largest tolerated rest-length error [m] from integrating a controller's states (sets their atol, see below).
CONTROLLER_OUTPUT_ATOL = 1e-11


@dataclass(frozen=True)
class ControllerSchedule:
    """The controllers of a synth artifact, one per operating point, in the loop of Fig. 5.17.

    ``A, B, C, D`` (K, ...) are the full-order observer-form controllers
    ``x_c' = A x_c + B (p_ref - p_cont)``, ``u_fb = C x_c + D (p_ref - p_cont)``; ``tendons``
    the 0-based active tendons that ``u_fb`` corrects. All share one state basis
    (estimates of the minimal coordinates and filter states, one scaling), so the
    controller state is carried unchanged when the run passes from one operating
    point's controller to the next; switching happens half way between operating
    points (the controller of the nearest point acts). ``observer`` (optional): the
    plant model each controller runs, ``A = A_o + B_o C - B C_o`` (synth's
    ``controller/observer_*``), through which the loop evaluates the controllers fast.
    ``measurement``: ``positions`` (p_cont) or ``tendon_lengths`` (L_t of every tendon);
    ``B``, ``D`` act on ``sign * (y - y_ref)``: sign -1 for one_dof controllers (they read
    ``y_ref - y``), +1 for the measurement block of two_dof ones (see :func:`controller_schedule`).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    tendons: np.ndarray
    observer: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    measurement: str = "positions"
    sign: float = -1.0

    @property
    def n_measured(self) -> int:
        """The number of measured signals (columns of a measurement noise table)."""
        return self.B.shape[2]

    def linear_controller(self, schedule: ReferenceSchedule) -> LinearController:
        """The :class:`tenscli.dynamics.LinearController` for a run over ``schedule``'s operating points.

        The loop measures y (p_cont or L_t) against its reference r(t) and feeds
        ``sign * (y - r)``. The controller states' absolute tolerance is
        :data:`CONTROLLER_OUTPUT_ATOL` divided by each state's largest gain to a rest length
        (a state that reaches no rest length needs no accuracy).
        """
        s = schedule.structure
        times = schedule.times
        if self.A.shape[0] != times.size:
            raise ValueError(f"{self.A.shape[0]} controllers for {times.size} operating points")
        P = np.zeros((s.n_tendons, self.tendons.size))
        P[self.tendons, np.arange(self.tendons.size)] = 1.0
        gain = np.abs(self.C).max(axis=(0, 1))
        atol = np.minimum(CONTROLLER_OUTPUT_ATOL / np.maximum(gain, 1e-300), 1.0)
        switch = np.concatenate([[0.0], 0.5 * (times[1:] + times[:-1])])
        if self.measurement == "tendon_lengths":
            outputs, reference = np.arange(s.n_tendons), schedule.tendon_vector_table()
        else:
            outputs, reference = s.controlled, schedule.reference_table(s.controlled)
        return LinearController(outputs=outputs, reference=reference, A=self.A, B=self.sign * self.B, C=self.C,
                                D=self.sign * self.D, P=P,
                                switch_times=switch, state_atol=atol, observer=self.observer, measure=self.measurement)


def controller_schedule(artifact, structure_json: str, n_points: int) -> ControllerSchedule:
    """The controllers of a ``synth`` artifact for a plan of ``n_points`` operating points on the structure
    ``structure_json`` (the plan artifact's); checked.

    A one_dof controller reads ``y_ref - y``. A two_dof controller reads the references
    (p_ref, F_t,ref) and the measurement separately, each as a deviation from the
    operating point, which would jump at every switch. Here the nonlinear feedforward
    already realises the reference trajectory, so the loop feeds deviations from that
    trajectory instead: zero references and the measurement ``y - y_ref(t)``. Only the
    measurement block of B and D is kept, and the reference blocks' part of the observer
    split is folded into its A (``A = A_o + B_o C - B C_o`` over all inputs).
    """
    from tenscli.errors import ArtifactError

    d = artifact.data
    measurement = str(artifact.attrs.get("measurement"))
    configuration = str(artifact.attrs.get("configuration"))
    if configuration not in ("one_dof", "two_dof"):
        raise ArtifactError(f"{artifact.path}: unknown controller configuration {configuration!r}")
    if d["controller/A"].shape[0] != n_points:
        raise ArtifactError(f"{artifact.path}: {d['controller/A'].shape[0]} controllers, but the plan has {n_points} "
                            "operating points; synthesise from this plan's linear models")
    if artifact.structure_json != structure_json:
        raise ArtifactError(f"{artifact.path}: designed for a different structure than the plan's")
    tendons = np.array([int(str(n).removeprefix("L0_t")) - 1 for n in d["controller/output_names"]])
    A, B, C, D = (d[f"controller/{m}"] for m in "ABCD")
    observer = tuple(d[f"controller/observer_{m}"] for m in "ABC") if "controller/observer_A" in d else None
    if configuration == "one_dof":
        return ControllerSchedule(A, B, C, D, tendons, observer, measurement, -1.0)
    names = [str(n) for n in d["controller/input_names"]]
    m = np.array([not n.endswith("_ref") for n in names])  # the measurement block
    if observer is not None:
        A_o, B_o, C_o = observer
        observer = (A_o - B[:, :, ~m] @ C_o[:, ~m], B_o, -C_o[:, m])
    return ControllerSchedule(A, B[:, :, m], C, D[:, :, m], tendons, observer, measurement, 1.0)


def _nodal_item(structure: Structure, text: str, option: str) -> tuple[int, int, str]:
    """``'5y=...'`` -> (node 0-based, direction index, the value text); errors name the option."""
    from tenscli.errors import StructureError

    name, sep, value = text.partition("=")
    node, direction = name[:-1], name[-1:]
    axes = "xyz"[: structure.dim]
    if not sep or not node.isdigit() or direction not in axes or not 1 <= int(node) <= structure.n_nodes:
        raise StructureError(f"{option}: expected NODE{{{','.join(axes)}}}=VALUE with a node 1..{structure.n_nodes}, got '{text}'")
    flat = (int(node) - 1) * structure.dim + axes.index(direction)
    if structure.supported.reshape(-1)[flat]:
        raise StructureError(f"{option}: {name} is a supported direction")
    return int(node) - 1, axes.index(direction), value


def parse_nodal_values(structure: Structure, items: list[str], option: str) -> np.ndarray:
    """Nodal displacements from ``['5y=1e-4', ...]`` as (n_nodes, dim) [m]."""
    from tenscli.errors import StructureError

    out = np.zeros((structure.n_nodes, structure.dim))
    for text in items:
        node, axis, value = _nodal_item(structure, text, option)
        try:
            out[node, axis] += float(value)
        except ValueError:
            raise StructureError(f"{option}: '{value}' in '{text}' is not a number") from None
    return out


def disturbance_loads(structure: Structure, items: list[str], t_end: float, ramp: float = 1e-4) -> NodalLoads:
    """External force pulses ``['11y=-20@0.5:0.51', ...]`` [N, s] on top of the structure's loads (Eq. 2.14).

    Each pulse ramps linearly over ``ramp`` [s] at both ends (the integrator restarts at the knots).
    """
    from tenscli.errors import StructureError

    pulses = []
    for text in items:
        node, axis, value = _nodal_item(structure, text, "--disturbance")
        force, _, window = value.partition("@")
        try:
            t0, t1 = (float(v) for v in window.split(":"))
            f = float(force)
        except ValueError:
            raise StructureError(f"--disturbance: expected NODEDIR=NEWTON@T0:T1, got '{text}'") from None
        if not 0 <= t0 < t1:
            raise StructureError(f"--disturbance: the window of '{text}' must satisfy 0 <= T0 < T1")
        pulses.append((node, axis, f, t0, t1))
    knots = sorted({0.0, t_end} | {t for *_, t0, t1 in pulses for t in (t0, t0 + ramp, t1, t1 + ramp)})
    values = np.repeat(structure.loads[None].astype(float), len(knots), axis=0)
    for node, axis, f, t0, t1 in pulses:
        values[:, node, axis] += f * np.interp(knots, [t0, t0 + ramp, t1, t1 + ramp], [0.0, 1.0, 1.0, 0.0])
    return NodalLoads(np.array(knots), values)


def _gaussian_knots(rng: np.random.Generator, t_end: float, rate: float, columns: int) -> tuple[np.ndarray, np.ndarray]:
    """Knot times ``k / rate`` covering [0, t_end] and standard normal values (K, columns) drawn from ``rng``."""
    times = np.arange(int(np.ceil(t_end * rate)) + 1) / rate
    return times, rng.standard_normal((times.size, columns))


def measurement_noise(columns: int, rms: float, bandwidth: float, t_end: float, seed: int) -> PiecewiseLinear:
    """Seeded white measurement noise [m] on ``columns`` measured coordinates, up to ``bandwidth`` [Hz].

    Independent normal values at knots ``2 * bandwidth`` per second (the Nyquist rate of
    the band), linear in between; the same ``seed`` gives the same noise. Linear
    interpolation between independent values of variance s^2 averages to (2/3) s^2 over
    time, so the knots have standard deviation ``sqrt(3/2) rms``: the signal's RMS over
    time is ``rms``. The integrator restarts at every knot. (The synth design weights
    noise by a high-pass filter, Section 4.2.2; in simulation it is white up to the
    bandwidth.)
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0])
    times, values = _gaussian_knots(rng, t_end, 2.0 * bandwidth, columns)
    return piecewise_linear(times, np.sqrt(1.5) * rms * values)


def actuator_friction(n_t: int, rms: float, corner: float, t_end: float, seed: int) -> PiecewiseLinear:
    """Seeded actuator friction [m]: a low-frequency rest-length disturbance per tendon (Section 4.2.2).

    The thesis models friction in the actuators as a disturbance on the rest lengths,
    "mainly a low frequent phenomenon" (low-pass weighted in the design). Here each
    tendon gets an independent first-order low-pass (Ornstein-Uhlenbeck) process with
    corner ``corner`` [Hz] and stationary standard deviation ``rms``, sampled exactly
    (``d_{k+1} = a d_k + sqrt(1 - a^2) rms xi_k``, ``a = exp(-2 pi corner / rate)``) at
    knots ``rate = 50 * corner`` per second, linear in between (integrator restarts),
    started from its stationary distribution. Its own random stream: adding noise does
    not change it.
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
    rate = 50.0 * corner
    times, xi = _gaussian_knots(rng, t_end, rate, n_t)
    a = np.exp(-2.0 * np.pi * corner / rate)
    d = np.empty_like(xi)
    d[0] = rms * xi[0]
    for k in range(1, xi.shape[0]):
        d[k] = a * d[k - 1] + np.sqrt(1.0 - a * a) * rms * xi[k]
    return piecewise_linear(times, d)


def parse_signal_option(text: str, option: str, default_hz: float) -> tuple[float, float]:
    """``'RMS[@HZ]'`` -> (rms [m], frequency [Hz], default ``default_hz``) of --noise / --friction; errors name the option."""
    from tenscli.errors import StructureError

    rms, _, hz = text.partition("@")
    try:
        values = float(rms), float(hz) if hz else default_hz
    except ValueError:
        raise StructureError(f"{option}: expected METRES_RMS[@HZ], e.g. 1e-6@1000, got '{text}'") from None
    if not (values[0] >= 0 and values[1] > 0 and np.all(np.isfinite(values))):
        raise StructureError(f"{option}: the RMS must be >= 0 and the frequency > 0, got '{text}'")
    return values
