"""Integration of the equations of motion (:func:`simulate`): checks of the request, the tolerances, the restarts,
and the choice of integrator (compiled, or scipy's as the reference)."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from tenscli.blas import single_threaded
from tenscli.dynamics.compiled import simulate_compiled
from tenscli.dynamics.integration import COMPILED, SCIPY_PREFIX, Integration
from tenscli.dynamics.inputs import LinearController, NodalLoads, RestLengths, as_schedule
from tenscli.dynamics.kernels.tables import PiecewiseLinear, no_table
from tenscli.dynamics.model import DynamicModel
from tenscli.dynamics.result import Simulation
from tenscli.dynamics.scipy_reference import simulate_scipy


#: Default relative tolerance of :func:`simulate` (see its ``rtol``).
DEFAULT_RTOL = 1e-10
#: Default absolute tolerance of :func:`simulate` on positions, as a fraction of the longest bar.
DEFAULT_ATOL_FRACTION = 1e-12
#: Default ``step_beta`` of :func:`simulate` with a controller in the loop (Hairer's stabilised step-size control).
CLOSED_LOOP_STEP_BETA = 0.04


def scipy_solver_class(method):
    """None for the compiled integrator, else the scipy ``OdeSolver`` class of ``method``."""
    if isinstance(method, type):
        return method
    if method == COMPILED:
        return None
    import scipy.integrate

    if isinstance(method, str) and method.startswith(SCIPY_PREFIX):
        name = method[len(SCIPY_PREFIX):]
        solver = getattr(scipy.integrate, name, None)
        if isinstance(solver, type) and issubclass(solver, scipy.integrate.OdeSolver):
            return solver
    raise ValueError(f"unknown method {method!r}: use {COMPILED!r} (compiled) or "
                     f"'{SCIPY_PREFIX}NAME' with a scipy.integrate OdeSolver, e.g. 'scipy:DOP853', 'scipy:Radau'")


@single_threaded
def simulate(
    model: DynamicModel,
    *,
    t_end: float,
    rest_lengths: RestLengths,
    x0: np.ndarray,
    t_start: float = 0.0,
    sample_rate: float = 10_000.0,
    rtol: float = DEFAULT_RTOL,
    atol: float | np.ndarray | None = None,
    method: str | type = COMPILED,
    breaks: Sequence[float] = (),
    max_step: float = np.inf,
    subdivisions: int = 8,
    max_transitions: int = 100_000,
    loads: NodalLoads | np.ndarray | None = None,
    controller: LinearController | None = None,
    disturbance: PiecewiseLinear | None = None,
    progress: Callable[[float], None] | None = None,
    step_beta: float | None = None,
    position_atol: float | None = None,
    max_wall_time: float | None = None,
) -> Simulation:
    """Integrate the model from ``x0`` at ``t_start`` to ``t_end`` [s].

    Parameters
    ----------
    model
        The dynamic model.
    t_end, t_start
        Time span [s].
    rest_lengths
        The schedule ``t -> (L_t0, L_t0')`` [m, m/s] of the actuated rest lengths,
        or an array of constant rest lengths (n_t,). A schedule with jumps or kinks
        must list their times in ``breaks`` and be right-continuous there. The
        compiled integrator needs a tabulated schedule (one with a
        ``rest_length_table()`` method: :class:`ConstantRestLengths`,
        :class:`TabulatedRestLengths`, :class:`tenscli.simulate.ReferenceSchedule`);
        any callable works with a ``scipy:`` method.
    x0
        Initial state [q, q'] (2 n_q,); it should satisfy the bar constraints
        (:func:`equilibrium_state`, :meth:`DynamicModel.project`).
    sample_rate
        Output samples per second [Hz]; samples at ``t_start + k / sample_rate``,
        interpolated with the integrator's dense output.
    rtol, atol
        Tolerances of the adaptive integrator, applied to the displacement from
        the initial positions and to the velocities. Default ``rtol = 1e-10``;
        ``atol`` defaults to ``1e-12 max L_b`` [m] on positions and that times
        :attr:`DynamicModel.characteristic_frequency` [m/s] on velocities (the
        same error expressed as a velocity of the fastest motion); ``position_atol``
        [m] replaces ``1e-12 max L_b`` in that rule (``atol`` overrides both). README,
        "Simulation tolerances", has what these defaults cost and buy on the
        thesis run.
    method
        ``"DOP853"`` (default): the compiled Dormand-Prince 8(5,3) integrator of
        :mod:`tenscli.dynamics.dop853`, the same algorithm as scipy's, with the event
        location and sampling below inside the compiled loop. ``"scipy:NAME"``: the
        scipy ``OdeSolver`` NAME driven step by step from Python (``"scipy:DOP853"``,
        the independent reference; ``"scipy:Radau"``, implicit, order 5), or an
        ``OdeSolver`` class. The scipy path supports no controller.
    breaks
        Times [s] at which the integrator is restarted because the schedule is
        not smooth there. The knots of ``loads`` and ``controller`` are added.
    max_step
        Largest integrator step [s].
    subdivisions
        Sub-steps of each integrator step at which the switching functions are
        checked for a transition (see Notes).
    max_transitions
        Raise :class:`SimulationError` after this many slack/taut transitions
        (a tendon chattering at zero force).
    max_wall_time
        Raise :class:`SimulationError` naming the simulated time reached when the
        integration has run this many seconds of wall time (None: no limit).
    loads
        External nodal loads w(t) of Eq. (2.14): :class:`NodalLoads` (piecewise
        linear in time) or a constant array (n_nodes, dim) [N]; default the
        structure's ``loads``. The bar weights are always added.
    controller
        A :class:`LinearController` in the loop; its states are integrated with
        the structure's and returned in ``Simulation.controller_states``.
    disturbance
        A rest-length disturbance d(t) [m] (n_t columns) added to the commanded
        rest lengths, e.g. actuator friction (Section 4.2.2); its knots are
        integrator restarts. ``Simulation.rest_lengths`` include it. Compiled
        integrator only.
    progress
        Called with the simulated time reached [s] at every restart time (the
        breaks and knots: operating points, controller switches) and at the end;
        the integration is the same with or without it.
    step_beta
        The compiled integrator's step-size control (``beta`` of
        :func:`tenscli.dynamics.dop853.integrate`): 0 is scipy's, > 0 Hairer's stabilised PI
        control. Default: 0.04 with a controller (with states) in the loop on the
        compiled integrator, 0 otherwise: it pays where stability, not accuracy, limits
        the step (the thesis's H2 closed loops), and costs where accuracy does
        (README, "Simulation tolerances").

    Returns
    -------
    Simulation

    Notes
    -----
    Between transitions each tendon stays on one smooth branch of its force law
    (taut: ``E A e / L_t0 + d_damp e'``; slack: 0), so the right-hand side is
    smooth. After every step the switching functions
    (:meth:`DynamicModel.switching_functions`, zero where ``e = L_t - L_t0``
    is, or where the damping force would make a stretched tendon push) are
    evaluated on the step's dense output at ``subdivisions`` points; the first
    zero is located by root finding, the integrator is stopped there, the tendon
    changes branch, and the integrator restarts from that state. No step
    straddles a kink (or, for a catching damped tendon, the force jump).
    Within an integration segment ``[t, stop)`` the schedule, loads and
    controller are evaluated at ``min(t, stop^-)`` (the float below ``stop``),
    so the last stage of a step ending at a break still sees the piece before it.

    This is the event location of :func:`scipy.integrate.solve_ivp`, done
    step by step because solve_ivp looks for a sign change only between the
    ends of a step and so misses a tendon that goes slack and catches again
    within one step (this happens in cross2d's free vibration). A sample found
    on the wrong side of its branch afterwards (an excursion shorter than a
    sub-step) raises :class:`SimulationError`.
    """
    solver_class = scipy_solver_class(method)
    schedule = as_schedule(rest_lengths)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (2 * model.n_q,):
        raise ValueError(f"x0 must have shape ({2 * model.n_q},), got {x0.shape}")
    if not t_end > t_start:
        raise ValueError(f"t_end ({t_end:g} s) must be after t_start ({t_start:g} s)")
    if isinstance(loads, NodalLoads):
        if loads.table().values.shape[1] != model.n_nodes * model.dim:
            raise ValueError(f"loads: values must have shape (K, {model.n_nodes}, {model.dim})")
    elif loads is not None:
        loads = NodalLoads(np.zeros(1), model.nodal_loads(loads)[None])
    scale = DEFAULT_ATOL_FRACTION * float(np.max(model.bar_lengths)) if position_atol is None else float(position_atol)
    if atol is None:
        atol = np.concatenate([np.full(model.n_q, scale), np.full(model.n_q, scale * model.characteristic_frequency)])
    atol = np.broadcast_to(np.asarray(atol, dtype=float), x0.shape).copy()
    n_samples = int(np.floor((t_end - t_start) * sample_rate * (1 + 1e-12))) + 1
    t_samples = t_start + np.arange(n_samples) / sample_rate
    knots = list(breaks)
    if loads is not None:
        knots += list(loads.times)
    if controller is not None:
        knots += list(controller.knots())
    if disturbance is not None:
        knots += list(disturbance.times)
    stops = sorted({float(b) for b in knots if t_start < b < t_end} | {float(t_end)})
    if disturbance is not None and disturbance.values.shape[1] != model.n_t:
        raise ValueError(f"disturbance: {disturbance.values.shape[1]} columns for {model.n_t} tendons")
    if step_beta is None:
        closed_loop = solver_class is None and controller is not None and controller.n_states > 0
        step_beta = CLOSED_LOOP_STEP_BETA if closed_loop else 0.0
    if not 0.0 <= step_beta <= 0.2:
        raise ValueError(f"step_beta must be in [0, 0.2], got {step_beta:g}")
    if solver_class is not None:
        if step_beta != 0.0:
            raise ValueError("step_beta > 0 (the stabilised step-size control) needs the compiled integrator")
        if disturbance is not None:
            raise ValueError(f"a rest-length disturbance needs the compiled integrator (method={COMPILED!r})")
        if controller is not None:
            raise ValueError(f"a controller needs the compiled integrator (method={COMPILED!r})")
    run = Integration(model, schedule, x0, t_samples, stops, rtol, atol, max_step, subdivisions, max_transitions,
                      float(step_beta), loads, controller, scale, no_table() if disturbance is None else disturbance,
                      progress or _no_progress, max_wall_time)
    return simulate_compiled(run) if solver_class is None else simulate_scipy(run, solver_class)


def _no_progress(_t: float) -> None:
    pass
