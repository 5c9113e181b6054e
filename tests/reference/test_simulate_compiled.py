"""The compiled integrator (tenscli.dynamics.dop853) against independent references: issue 4's speed path.

References: the scipy path of :func:`tenscli.dynamics.simulate` (``method="scipy:DOP853"``: scipy's
``OdeSolver`` driven from Python with the event location in Python -- the same algorithm, so the two
must agree to rounding amplified by the dynamics); a tight-tolerance run (the tolerance study of the
issue); an energy balance with external loads; and, for the controller in the loop, a closed-loop
right-hand side written out in this file and integrated by :func:`scipy.integrate.solve_ivp`.
"""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tenscli.artifacts import read_artifact
from tenscli.dynamics import (
    DEFAULT_ATOL_FRACTION, DEFAULT_RTOL, DynamicModel, LinearController, NodalLoads, equilibrium_state, simulate,
)
from tenscli.dynamics.kernels.tables import piecewise_linear
from tenscli.errors import SimulationError
from tenscli.model.spec import StructureSpec
from tenscli.model.structure import Structure
from tenscli.simulate import run_feedforward
from tests.conftest import load


@pytest.fixture(scope="module")
def cross2d():
    return load("cross2d")


@pytest.fixture(scope="module")
def thesis_references(thesis_plan):
    art = read_artifact(thesis_plan, "plan")
    structure = Structure.from_spec(StructureSpec.model_validate_json(art.structure_json))
    refs = {"p_ref": art.data["plan/p_ref"], "tendon_forces": art.data["plan/tendon_forces"],
            "rest_lengths": art.data["plan/rest_lengths"]}
    return structure, refs


def _lifted(model, structure, amount, node=3):
    """A consistent state at rest with ``node`` (0-based) lifted by ``amount`` [m] (projected on the bar constraints)."""
    P = structure.nodes.copy()
    P[node, 1] += amount
    q, qd = model.project(model.coordinates(P), np.zeros(model.n_q))
    return np.concatenate([q, qd])


def _agree(a, b, position_tol, time_tol):
    """Compiled run ``a`` against scipy run ``b``: positions relative to the motion amplitude, and the transitions."""
    amplitude = np.max(np.abs(b.positions - b.positions[0]))
    assert a.time.shape == b.time.shape
    assert np.max(np.abs(a.positions - b.positions)) <= position_tol * amplitude
    assert [(tr.tendon, tr.taut) for tr in a.transitions] == [(tr.tendon, tr.taut) for tr in b.transitions]
    if a.transitions:
        times_a = np.array([tr.time for tr in a.transitions])
        times_b = np.array([tr.time for tr in b.transitions])
        assert np.max(np.abs(times_a - times_b)) <= time_tol
    assert a.segments == b.segments
    assert a.nfev == pytest.approx(b.nfev, rel=0.01)  # the same step sequence (measured: equal)


# -- compiled = scipy path --------------------------------------------------------------------


@pytest.mark.parametrize("damped", [False, True])
def test_compiled_matches_scipy_through_slack_transitions_cross2d(cross2d, damped):
    # cross2d lifted 100 um at node 4 (as test_energy_is_conserved_through_slack_transitions): tendons
    # go slack and catch again. Measured: 193 transitions undamped, 36 damped; positions agree to
    # 7e-10 / 2e-11 of the amplitude, transition times to 7e-13 s / 2e-14 s, equal RHS counts.
    s = cross2d if damped else dataclasses.replace(cross2d, tendon_damping=np.zeros(cross2d.n_tendons))
    model = DynamicModel(s)
    eq = equilibrium_state(model)
    x0 = _lifted(model, s, 1e-4)
    kwargs = dict(t_end=0.1, rest_lengths=eq.rest_lengths, x0=x0, sample_rate=20_000)
    compiled = simulate(model, **kwargs)
    reference = simulate(model, method="scipy:DOP853", **kwargs)
    assert compiled.method == "DOP853" and reference.method == "scipy:DOP853"
    assert len(compiled.transitions) > 20 and compiled.slack.any()
    _agree(compiled, reference, position_tol=1e-8, time_tol=1e-9)


def test_compiled_matches_scipy_on_a_short_thesis_feedforward_run(thesis_references):
    # The feedforward run of Section 5.2.2 (Eq. 3.21 schedule, 53 operating points over 0.2 s, then
    # held): restarts at the 52 breaks, where the rest-length rates change, and at the slack
    # transitions this fast run has. Measured: 85 segments, 32 transitions, positions agree to 2.4e-13
    # of the 51 mm motion, equal RHS counts (24092).
    structure, refs = thesis_references
    kwargs = dict(t_traj=0.2, t_end=0.25, sample_rate=10_000, **refs)
    compiled = run_feedforward(structure, **kwargs)
    reference = run_feedforward(structure, method="scipy:DOP853", **kwargs)
    assert compiled.simulation.segments >= 53
    _agree(compiled.simulation, reference.simulation, position_tol=1e-8, time_tol=1e-9)
    assert np.max(np.abs(compiled.error - reference.error)) <= 1e-8 * np.max(np.abs(reference.error))


def test_tolerance_study_thesis_feedforward(thesis_references):
    # Issue 4 acceptance, on the thesis run (T_traj 1 s, 1.5 s): tightening rtol and atol 10x from the
    # defaults changes the max error in p_cont by less than 1 %, and the defaults are within 1e-5 of a
    # tight run (rtol 1e-13, atol 1e-15 L_b). Measured (max error 0.16584 mm): 10x tighter changes it by
    # 1.8e-8 relative; against the tight run 2.0e-8 relative, positions 1.4e-9 of the 50 mm motion;
    # RHS evaluations 80113 (defaults), 104464 (10x), 181696 (tight).
    structure, refs = thesis_references
    model = DynamicModel(structure)

    def atol(fraction):
        scale = fraction * np.max(model.bar_lengths)
        return np.concatenate([np.full(model.n_q, scale), np.full(model.n_q, scale * model.characteristic_frequency)])

    default = run_feedforward(structure, **refs)
    tighter = run_feedforward(structure, rtol=DEFAULT_RTOL / 10, atol=atol(DEFAULT_ATOL_FRACTION / 10), **refs)
    tight = run_feedforward(structure, rtol=1e-13, atol=atol(1e-15), **refs)
    e_default, e_tighter, e_tight = (np.max(np.abs(r.error)) for r in (default, tighter, tight))
    assert abs(e_tighter - e_default) < 0.01 * e_default
    assert abs(e_default - e_tight) <= 1e-5 * e_tight
    motion = np.max(np.abs(tight.simulation.positions - tight.simulation.positions[0]))
    assert np.max(np.abs(default.simulation.positions - tight.simulation.positions)) <= 1e-5 * motion
    assert e_default == pytest.approx(1.658e-4, rel=1e-3)  # the README figure (0.166 mm)
    assert np.max(default.simulation.length_drift) < 1e-9  # Section 5.2.1 drift limit over 1.5 s


# -- external loads w(t), Eq. (2.14) -------------------------------------------------------------


def test_time_varying_loads_compiled_matches_scipy(cross2d):
    # A vertical force on node 4 ramped from 0 to 20 N over 20 ms, then held (a knot of the table
    # restarts the integrators there). Measured: positions agree to 1.4e-10 of the 36 um motion.
    model = DynamicModel(cross2d)
    eq = equilibrium_state(model)
    extra = np.zeros((3, cross2d.n_nodes, cross2d.dim))
    extra[1:, 3, 1] = 20.0
    loads = NodalLoads(np.array([0.0, 0.02, 0.05]), cross2d.loads[None] + extra)
    kwargs = dict(t_end=0.05, rest_lengths=eq.rest_lengths, x0=eq.x0, sample_rate=10_000, loads=loads)
    compiled = simulate(model, **kwargs)
    reference = simulate(model, method="scipy:DOP853", **kwargs)
    assert not compiled.transitions
    assert compiled.segments == 2  # the knot at 20 ms
    _agree(compiled, reference, position_tol=1e-8, time_tol=1e-9)
    assert np.ptp(compiled.positions[:, 3, 1]) > 1e-6  # it does move


def test_constant_extra_load_does_work_against_its_potential(cross2d):
    # Undamped, a constant extra load dw on node 4 from t = 0 (a two-knot table with equal values,
    # so the time-varying code path runs): T + V_elastic + V_gravity - (w + dw) . p is conserved.
    # model.energy takes the load potential from the structure's loads, so it is evaluated on a copy
    # of the structure carrying w + dw. Measured error 2.5e-7 of the work of dw (7.8e-4 J).
    s = dataclasses.replace(cross2d, tendon_damping=np.zeros(cross2d.n_tendons))
    model = DynamicModel(s)
    eq = equilibrium_state(model)
    w = s.loads.copy()
    w[3, 1] += 15.0
    loads = NodalLoads(np.array([0.0, 1.0]), np.stack([w, w]))
    sim = simulate(model, t_end=0.1, rest_lengths=eq.rest_lengths, x0=eq.x0, sample_rate=10_000, loads=loads)
    assert not sim.transitions
    loaded = DynamicModel(dataclasses.replace(s, loads=w))
    q, qd = model.split(sim.states)
    E = loaded.energy(q, qd, rest_lengths=eq.rest_lengths).total
    put_in = np.max(np.abs(15.0 * (sim.positions[:, 3, 1] - sim.positions[0, 3, 1])))  # work of dw [J]
    assert put_in > 1e-4
    assert np.max(np.abs(E - E[0])) <= 1e-5 * put_in


# -- a controller in the loop --------------------------------------------------------------------


def _controller(model, structure, eq, switch):
    """A first-order controller on node 4's height acting on tendon 1's rest length, switched at ``switch`` [s]."""
    node4_y = 3 * structure.dim + 1
    y0 = structure.nodes[3, 1]
    reference = piecewise_linear([0.0, 0.05, 0.1], [[y0], [y0 + 5e-6], [y0 + 5e-6]])  # a 5 um ramp, then held
    A = np.array([[[-300.0]], [[-80.0]]])  # x_c' = A x_c + B e,  u = C x_c + D e  [m]
    B = np.array([[[300.0]], [[80.0]]])
    C = np.array([[[0.4]], [[-0.3]]])
    D = np.array([[[0.2]], [[0.0]]])
    P = np.zeros((model.n_t, 1))
    P[0, 0] = 1.0  # u changes the rest length of tendon 1 (nodes 1-2)
    return LinearController(outputs=np.array([node4_y]), reference=reference, A=A, B=B, C=C, D=D, P=P,
                            switch_times=np.array([0.0, switch]), x0=np.array([1e-6]))


def _closed_loop_reference(model, structure, eq, ctl, x0, t_samples, switch, state_map=None):
    """The same closed loop written out independently: Python right-hand side, scipy's DOP853 at rtol 1e-12.

    Integrated piecewise between the switch and the reference's knots (the loop is not smooth there);
    ``state_map``: the controller state is multiplied by it at the switch.
    """
    k_y = int(np.flatnonzero(model.free_index == ctl.outputs[0])[0])  # node 4's y in q
    n = model.n_q
    times, values = ctl.reference.times, ctl.reference.values[:, 0]

    def r(t):
        """r(t) and r'(t): linear between the knots, held outside (numpy, not the kernel's table code)."""
        if t < times[0] or t >= times[-1]:
            return float(np.interp(t, times, values)), 0.0
        k = int(np.searchsorted(times, t, side="right")) - 1
        slope = (values[k + 1] - values[k]) / (times[k + 1] - times[k])
        return float(values[k] + (t - times[k]) * slope), float(slope)

    def rhs(t, x, seg):
        q, qd, xc = x[:n], x[n : 2 * n], x[2 * n :]
        ref, ref_dot = r(t)
        e, e_dot = q[k_y] - ref, qd[k_y] - ref_dot
        A, B, C, D = (M[seg] for M in (ctl.A, ctl.B, ctl.C, ctl.D))
        xc_dot = A @ xc + B[:, 0] * e
        u, u_dot = C @ xc + D[:, 0] * e, C @ xc_dot + D[:, 0] * e_dot
        L0 = eq.rest_lengths + ctl.P @ u
        L0_dot = ctl.P @ u_dot
        acc = model.accelerations(q, qd, rest_lengths=L0, rest_length_rates=L0_dot)
        return np.concatenate([qd, acc.qdd, xc_dot])

    atol = np.concatenate([np.full(n, 1e-14), np.full(n, 1e-14 * model.characteristic_frequency), [1e-14]])
    out = np.empty((t_samples.size, x0.size))
    out[0] = x0
    x = x0
    edges = [0.0, switch, 0.05, 0.1]
    for a, b in zip(edges[:-1], edges[1:]):
        seg = 0 if a < switch else 1
        inside = (t_samples > a) & (t_samples <= b)
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12, atol=atol, t_eval=t_samples[inside],
                        args=(seg,), dense_output=True)
        assert sol.success
        out[inside] = sol.y.T
        x = sol.sol(b)
        if b == switch and state_map is not None:
            x = np.concatenate([x[: 2 * n], state_map @ x[2 * n :]])
    return out


def test_controller_in_the_loop_against_an_independent_closed_loop(cross2d):
    # cross2d lifted 20 um (no tendon goes slack), a first-order controller from node 4's height to
    # tendon 1's rest length, tracking a 5 um ramp, with its matrices switched at 40 ms (the state is
    # carried across). Both integrations at rtol 1e-12 (at the defaults the compiled run is 3e-7 of
    # the motion off, its tolerance). Measured: positions agree with the independent loop to 3.3e-9 of
    # the motion, the controller state to 4.6e-10 of its range; the loop changes the motion by 83 %.
    model = DynamicModel(cross2d)
    eq = equilibrium_state(model)
    x0 = _lifted(model, cross2d, 2e-5)
    switch = 0.04
    ctl = _controller(model, cross2d, eq, switch)
    scale = 1e-14 * np.max(model.bar_lengths)
    atol = np.concatenate([np.full(model.n_q, scale), np.full(model.n_q, scale * model.characteristic_frequency)])
    sim = simulate(model, t_end=0.1, rest_lengths=eq.rest_lengths, x0=x0, sample_rate=10_000, controller=ctl,
                   rtol=1e-12, atol=atol)
    assert not sim.transitions
    assert sim.controller_states.shape == (sim.time.size, 1)
    x_ref = _closed_loop_reference(model, cross2d, eq, ctl, np.concatenate([x0, ctl.initial_state()]), sim.time, switch)
    P_ref = model.positions(x_ref[:, : model.n_q])
    motion = np.max(np.abs(P_ref - P_ref[0]))
    assert np.max(np.abs(sim.positions - P_ref)) <= 1e-8 * motion
    xc_range = np.ptp(x_ref[:, -1])
    assert np.max(np.abs(sim.controller_states[:, 0] - x_ref[:, -1])) <= 1e-8 * xc_range
    # the commanded rest lengths are reported: L_t0 = L_t0,ff + P u
    assert np.ptp(sim.rest_lengths[:, 0]) > 1e-7 and np.ptp(sim.rest_lengths[:, 1]) == 0.0
    # and the loop matters: without it the motion differs by a good part of its amplitude
    free = simulate(model, t_end=0.1, rest_lengths=eq.rest_lengths, x0=x0, sample_rate=10_000)
    assert np.max(np.abs(free.positions - sim.positions)) > 0.1 * motion


def test_a_switch_map_carries_the_controller_state_into_the_next_basis(cross2d):
    # The loop above with its controller state multiplied by -2.5 where the second controller takes over
    # (LinearController.switch_maps: controllers designed on per-point reduced plants read their state in
    # each point's own basis); the independent loop applies the same map at the switch.
    model = DynamicModel(cross2d)
    eq = equilibrium_state(model)
    x0 = _lifted(model, cross2d, 2e-5)
    switch = 0.04
    ctl = dataclasses.replace(_controller(model, cross2d, eq, switch), switch_maps=np.array([[[1.0]], [[-2.5]]]))
    scale = 1e-14 * np.max(model.bar_lengths)
    atol = np.concatenate([np.full(model.n_q, scale), np.full(model.n_q, scale * model.characteristic_frequency)])
    sim = simulate(model, t_end=0.1, rest_lengths=eq.rest_lengths, x0=x0, sample_rate=10_000, controller=ctl,
                   rtol=1e-12, atol=atol)
    x_ref = _closed_loop_reference(model, cross2d, eq, ctl, np.concatenate([x0, ctl.initial_state()]), sim.time,
                                   switch, state_map=np.array([[-2.5]]))
    P_ref = model.positions(x_ref[:, : model.n_q])
    assert np.max(np.abs(sim.positions - P_ref)) <= 1e-8 * np.max(np.abs(P_ref - P_ref[0]))
    assert np.max(np.abs(sim.controller_states[:, 0] - x_ref[:, -1])) <= 1e-8 * np.ptp(x_ref[:, -1])
    at = int(np.flatnonzero(sim.time == switch)[0])  # the sample at the switch is taken before the map
    assert sim.controller_states[at + 1, 0] * sim.controller_states[at, 0] < 0


def test_the_empty_controller_changes_nothing(cross2d):
    # Zero-size matrices (n_c = n_y = n_u = 0) are the default; passing them explicitly gives the same run.
    model = DynamicModel(cross2d)
    eq = equilibrium_state(model)
    x0 = _lifted(model, cross2d, 2e-5)
    empty = LinearController(outputs=np.zeros(0, dtype=int), reference=piecewise_linear([0.0], np.zeros((1, 0))),
                             A=np.zeros((0, 0)), B=np.zeros((0, 0)), C=np.zeros((0, 0)), D=np.zeros((0, 0)),
                             P=np.zeros((model.n_t, 0)))
    a = simulate(model, t_end=0.02, rest_lengths=eq.rest_lengths, x0=x0, controller=empty)
    b = simulate(model, t_end=0.02, rest_lengths=eq.rest_lengths, x0=x0)
    assert np.array_equal(a.states, b.states) and a.controller_states.shape == (a.time.size, 0)


# -- input checks -----------------------------------------------------------------------------------


def test_methods_and_schedules_are_checked(cross2d):
    model = DynamicModel(cross2d)
    eq = equilibrium_state(model)
    with pytest.raises(ValueError, match="unknown method 'Radau'.*scipy:Radau"):
        simulate(model, t_end=0.01, rest_lengths=eq.rest_lengths, x0=eq.x0, method="Radau")
    L0 = eq.rest_lengths

    def callable_schedule(t):
        return L0, np.zeros_like(L0)

    with pytest.raises(ValueError, match="needs a tabulated rest-length schedule"):
        simulate(model, t_end=0.01, rest_lengths=callable_schedule, x0=eq.x0)
    # ... which the scipy path takes, with the same result as the tabulated constant schedule
    a = simulate(model, t_end=0.01, rest_lengths=callable_schedule, x0=eq.x0, method="scipy:DOP853")
    b = simulate(model, t_end=0.01, rest_lengths=L0, x0=eq.x0, method="scipy:DOP853")
    assert np.array_equal(a.states, b.states)


# -- the wall-time bound (issue 16) -------------------------------------------------------------


@pytest.mark.parametrize("method", ["DOP853", "scipy:DOP853"])
def test_a_run_past_its_wall_time_names_the_time_it_reached(cross2d, method):
    # 1,000 s of cross2d ringing (steps of microseconds) takes far longer than 0.3 s of wall time
    model = DynamicModel(cross2d)
    eq = equilibrium_state(model)
    with pytest.raises(SimulationError, match=r"wall-time limit of 0.3 s \(--max-wall-time\) was reached at "
                                              r"t = [0-9.e-]+ s of 1000 s"):
        simulate(model, t_end=1000.0, sample_rate=10.0, rest_lengths=eq.rest_lengths, x0=_lifted(model, cross2d, 1e-4), method=method,
                 max_wall_time=0.3)
