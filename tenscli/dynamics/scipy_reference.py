"""The reference integrator: scipy's ``OdeSolver`` driven step by step from Python, with the event logic of
:func:`tenscli.dynamics.simulate` (transitions located on the dense output) written in Python.

Independent of the compiled loop of :mod:`tenscli.dynamics.dop853` (it shares the
physics kernels only), it is what the compiled integrator is checked against.
"""

from __future__ import annotations

from dataclasses import dataclass
from time import monotonic
from typing import Callable

import numpy as np

from tenscli.dynamics.integration import (EVENT_MARGIN_STRAIN, SCIPY_PREFIX, Integration, out_of_wall_time,
                                          too_many_transitions)
from tenscli.dynamics.inputs import RestLengthSchedule, schedule_at
from tenscli.dynamics.model import DynamicModel
from tenscli.dynamics.result import Simulation, Transition, sampled
from tenscli.errors import SimulationError


@dataclass(frozen=True)
class LeftOf:
    """A schedule (or loads) seen from inside an integration segment [t, stop): evaluated at ``min(t, t_max)``.

    ``t_max`` is the float just below the segment's stop, so the right-hand side and
    the switching functions see the left piece of a schedule with a kink there (a
    break), also in the integrator's last stage at ``t = stop``.
    """

    fn: Callable
    t_max: float

    def __call__(self, t):
        return self.fn(min(t, self.t_max))


class Switches:
    """``g_i = sigma_i s_i + margin_i`` per tendon over one segment (sigma = +1 taut, -1 slack).

    The segment's branch stays valid while every ``g_i > 0``; the first zero is
    the next transition. A tendon that has just changed branch starts at
    ``s_i ~ 0``, on either side by the root finder's rounding; ``margin_i``
    (``max(0, -sigma_i s_i)`` at the start plus ``E A`` times a strain of
    :data:`EVENT_MARGIN_STRAIN`) makes every ``g_i`` start positive, so that a
    return across zero is seen; it moves a transition by a force of order
    1e-15 E A. (The compiled integrator does the same in
    :func:`tenscli.dynamics.kernels.closed_loop.switching_at`.)
    """

    def __init__(self, model: DynamicModel, schedule: RestLengthSchedule, active: np.ndarray, x_ref, t0, z0):
        self.model, self.schedule, self.x_ref = model, schedule, x_ref
        self.sign = np.where(active, 1.0, -1.0)
        self.margin = 0.0
        self.margin = np.maximum(0.0, -self(np.array([t0]), z0[:, None])[0]) + EVENT_MARGIN_STRAIN * model.tendon_axial_stiffness

    def __call__(self, times: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """g at states Z (2 n_q, k) (integrator coordinates) and times (k,). Shape (k, n_t)."""
        L0, L0_dot = schedule_at(self.schedule, times, self.model.n_t)
        q, qd = self.model.split(Z.T + self.x_ref)
        return self.sign * self.model.switching_functions(q, qd, rest_lengths=L0, rest_length_rates=L0_dot) + self.margin


def first_transition(switches: Switches, dense, t_old: float, t_new: float, subdivisions: int):
    """Earliest zero of any g_i in (t_old, t_new] on the step's dense output, or None.

    g is checked at ``subdivisions`` equal sub-steps, not only at the step's
    end: a tendon can go slack and catch again within one step (a grazing
    excursion) without g changing sign between the step's ends. The zero is
    then found by Brent's method on the dense output.
    """
    from scipy.optimize import brentq

    tau = np.linspace(t_old, t_new, subdivisions + 1)
    g = switches(tau, dense(tau))
    crossed = np.flatnonzero((g[1:] <= 0).any(axis=1))
    if crossed.size == 0:
        return None
    j = int(crossed[0])
    best_t, best_i = np.inf, []
    for i in np.flatnonzero(g[j + 1] <= 0):
        def g_i(t, i=i):
            return switches(np.array([t]), dense(t)[:, None])[0, i]

        root = tau[j] if g[j, i] <= 0 else brentq(g_i, tau[j], tau[j + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps)
        if root < best_t:
            best_t, best_i = root, [int(i)]
        elif root == best_t:
            best_i.append(int(i))
    return best_t, best_i


def simulate_scipy(run: Integration, solver_class: type) -> Simulation:
    """:func:`tenscli.dynamics.simulate` with the scipy ``OdeSolver`` ``solver_class``, the event logic in Python."""
    model, schedule, x0, t_samples, loads = run.model, run.schedule, run.x0, run.t_samples, run.loads
    n_samples = t_samples.size
    t_start = float(t_samples[0])
    # The integrator works on z = x - x_ref, x_ref = [q(t_start), 0]: the relative tolerance then
    # scales with the motion, not with the distance of the structure from the origin.
    x_ref = np.concatenate([x0[: model.n_q], np.zeros(model.n_q)])
    states = np.empty((n_samples, x0.size))
    branches = np.empty((n_samples, model.n_t), dtype=bool)
    states[0] = x0
    filled = 1  # samples [0, filled) are done
    transitions: list[Transition] = []
    t, z, nfev, segments = t_start, x0 - x_ref, 0, 0
    deadline = None if run.max_wall_time is None else monotonic() + run.max_wall_time
    for stop in run.stops:
        t_max = float(np.nextafter(stop, -np.inf))
        left = LeftOf(schedule, t_max)
        w = None if loads is None else LeftOf(loads, t_max)
        L0, L0_dot = left(t)
        q, qd = model.split(z + x_ref)
        active = model.switching_functions(q, qd, rest_lengths=L0, rest_length_rates=L0_dot) > 0
        if filled == 1:
            branches[0] = active
        while t < stop:
            segments += 1
            switches = Switches(model, left, active, x_ref, t, z)
            branch = active.astype(float)
            solver = solver_class(
                lambda tt, zz: model.rhs(tt, zz + x_ref, rest_lengths=left, active=branch, loads=w),
                t, z, stop, rtol=run.rtol, atol=run.atol, max_step=run.max_step,
            )
            hit = None
            while solver.status == "running" and hit is None:
                message = solver.step()
                if deadline is not None and monotonic() >= deadline:
                    raise SimulationError(out_of_wall_time(run.max_wall_time, solver.t, run.stops[-1]))
                if solver.status == "failed":
                    raise SimulationError(f"integration failed at t = {solver.t:.6g} s: {message}")
                dense = solver.dense_output()
                hit = first_transition(switches, dense, solver.t_old, solver.t, run.subdivisions)
                t_until = solver.t if hit is None else hit[0]
                done = filled + int(np.searchsorted(t_samples[filled:], t_until, side="right"))
                if done > filled:
                    states[filled:done] = dense(t_samples[filled:done]).T + x_ref
                    branches[filled:done] = active
                    filled = done
                t, z = (solver.t, solver.y) if hit is None else (hit[0], dense(hit[0]))
            nfev += solver.nfev
            if hit is not None:
                for i in hit[1]:
                    active[i] = not active[i]
                    transitions.append(Transition(t, i, bool(active[i])))
                if len(transitions) > run.max_transitions:
                    raise SimulationError(too_many_transitions(run.max_transitions, t, transitions[-1].tendon))
        run.progress(stop)
    time = t_samples[:filled]
    L0, L0_dot = schedule_at(schedule, time, model.n_t)
    method = solver_class.__name__
    return sampled(model, time, states[:filled], np.zeros((filled, 0)), L0, L0_dot, branches[:filled], tuple(transitions),
                    nfev, segments, SCIPY_PREFIX + method, run.rtol, run.atol)
