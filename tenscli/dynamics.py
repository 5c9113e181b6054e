"""The nonlinear dynamic model of a Class 1 tensegrity structure (Section 2.3), and its simulation.

One implementation, used by simulation and linearisation. It models
the same physics as Section 2.3 -- rigid uniform bars without axial spin,
massless one-sided tendon springs with damping (Eq. 2.14-2.15), gravity,
external nodal loads and joints that fix nodal directions (Section 2.3.2) --
but in a form without the singularities of Euler angles or the drift of the
Euler-parameter norm that Section 2.3.1 discusses:

* **Coordinates.** The generalised coordinates ``q`` are the free nodal
  coordinates: every entry of ``p = P.reshape(-1)`` (node-major, as in
  :mod:`tenscli.model.kinematics`) that ``Structure.supported`` does not fix.
  Fixed entries keep the values of the structure file. 2-D and 3-D are the
  same code.
* **Inertia.** A rigid uniform tube with end nodes p1, p2, ``d = p2 - p1`` and
  ``|d| = L`` has exactly the kinetic energy
  ``T = 1/2 m |(p1' + p2')/2|^2 + 1/2 (J / L^2) |p2' - p1'|^2`` with the
  transverse inertia ``J = m (L^2/12 + (r_o^2 + r_i^2)/4)``; spin about the
  axis is not excited (no torque about it, Section 2.1) and is left out. The
  nodal mass matrix is therefore constant,
  ``M_bar = m/4 [[I, I], [I, I]] + J/L^2 [[I, -I], [-I, I]]``.
* **Bars.** The bar lengths are holonomic constraints
  ``c_b = (|d_b|^2 - L_b^2) / 2 = 0`` with Jacobian ``G`` (rows ``-d_b^T``,
  ``+d_b^T`` at the free coordinates of the bar's nodes), enforced with Lagrange
  multipliers at acceleration level::

      [M  G^T] [q'' ]   [f                                   ]
      [G   0 ] [lam ] = [-|d'|^2 - 2 w_B c' - w_B^2 c  (per bar)]

  The last two terms are Baumgarte stabilisation, critically damped with the
  rate ``w_B`` (:attr:`DynamicModel.baumgarte_frequency`): any integration error
  in the constraint obeys ``c'' + 2 w_B c' + w_B^2 c = 0`` and decays at that rate
  instead of accumulating. On the constraint manifold they are exactly zero, so
  they do not change the physics. ``lam L_b`` is the axial bar force (tension
  positive, as ``StaticsSolution.bar_forces``). In a Class 1 structure every node
  is on one bar, so M is block diagonal per bar, ``G M^-1 G^T`` is diagonal and
  each multiplier has a closed form
  (:func:`tenscli.dynamics_kernels.accelerations_into`).
* **Forces.** Tendons by Eq. (2.15), with the treatment of damping at slack
  described in :meth:`DynamicModel.tendon_forces`; half the weight ``m G / 2`` of
  a bar at each of its nodes (exact for a uniform bar: it is the virtual work of
  the weight at the centre of mass); the external loads ``w`` of Eq. (2.14),
  constant (the structure's) or piecewise linear in time (:class:`NodalLoads`).

The per-state physics is compiled (numba) in :mod:`tenscli.dynamics_kernels`;
the methods of :class:`DynamicModel` call those kernels, vectorised over
samples, and so does the compiled integrator of :mod:`tenscli.dop853` that
:func:`simulate` uses by default. :func:`simulate` restarts the integrator at
every slack/taut transition of a tendon, located on the integrator's dense
output, so no step straddles the kink; ``method="scipy:DOP853"`` (or another
``scipy:`` solver) runs the same event logic in Python around
:mod:`scipy.integrate`, the independent reference. A linear controller in the
loop (:class:`LinearController`) adds states to the compiled run.
:func:`equilibrium_state` gives the state at rest at the structure's shape with
the rest lengths of Eq. (3.21).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, NamedTuple, Sequence, Union

import numpy as np

from tenscli import dynamics_kernels as kernels
from tenscli.blas import single_threaded
from tenscli.dynamics_kernels import PiecewiseLinear, RestLengthTable, piecewise_linear
from tenscli.errors import InfeasibleError, SimulationError, StructureError
from tenscli.model.kinematics import element_lengths, incidence_matrix
from tenscli.model.structure import Structure
from tenscli.statics import GRAVITY, bar_label, half_bar_weights, rest_lengths as rest_lengths_eq_3_21, solve_statics

#: A rest-length schedule: ``t [s] -> (L_t0 (n_t,) [m], L_t0' (n_t,) [m/s])``.
RestLengthSchedule = Callable[[float], tuple[np.ndarray, np.ndarray]]
RestLengths = Union[RestLengthSchedule, np.ndarray, Sequence[float]]

#: The compiled integrator (:mod:`tenscli.dop853`), the default of :func:`simulate`.
COMPILED = "DOP853"
#: Prefix of a method run by scipy's ``OdeSolver`` classes, e.g. ``"scipy:DOP853"``, ``"scipy:Radau"``.
SCIPY_PREFIX = "scipy:"
#: Default relative tolerance of :func:`simulate` (see its ``rtol``).
DEFAULT_RTOL = 1e-10
#: Default absolute tolerance of :func:`simulate` on positions, as a fraction of the longest bar.
DEFAULT_ATOL_FRACTION = 1e-12
#: Default Baumgarte rate as a fraction of :attr:`DynamicModel.characteristic_frequency`.
BAUMGARTE_FRACTION = 0.1
#: Default ``step_beta`` of :func:`simulate` with a controller in the loop (Hairer's stabilised step-size control).
CLOSED_LOOP_STEP_BETA = 0.04
#: Event margin of :class:`_Switches`, as a tendon strain.
EVENT_MARGIN_STRAIN = 1e-15
#: A sample this far (as a tendon strain) on the wrong side of its branch means a missed transition.
MISSED_TRANSITION_STRAIN = 1e-12


class Accelerations(NamedTuple):
    """Solution of the KKT system at one state.

    ``qdd`` (n_q,) [m/s^2]; ``multipliers`` (n_b,) [N/m], the Lagrange multipliers
    of ``c_b = (|d_b|^2 - L_b^2)/2``; ``bar_forces`` (n_b,) [N], ``multipliers * L_b``,
    the axial bar forces (tension positive); ``tendon_forces`` (n_t,) [N].
    """

    qdd: np.ndarray
    multipliers: np.ndarray
    bar_forces: np.ndarray
    tendon_forces: np.ndarray


class GeneralizedForces(NamedTuple):
    """Terms of the generalised force on the free coordinates [N]: ``tendons`` (..., n_q), ``weights`` and ``loads`` (n_q,)."""

    tendons: np.ndarray
    weights: np.ndarray
    loads: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.tendons + self.weights + self.loads


class Energy(NamedTuple):
    """Mechanical energy [J], each term of shape ``(...)`` (one per state).

    ``gravity`` is ``-sum_b m_b G . (p1 + p2)/2``, ``loads`` is ``-w . p`` (the
    potential of the structure's constant loads), ``elastic`` is
    ``sum 1/2 (E A / L_t0) max(0, L_t - L_t0)^2`` (Eq. 2.15 without damping).
    """

    kinetic: np.ndarray
    gravity: np.ndarray
    elastic: np.ndarray
    loads: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.kinetic + self.gravity + self.elastic + self.loads


class ConstraintDrift(NamedTuple):
    """Violation of the bar-length invariants, each of shape ``(...)``.

    ``length`` [1]: ``max_b |L_b - L_b0| / L_b0``; ``rate`` [1/s]: ``max_b |L_b'| / L_b0``,
    the velocity-level residual ``G q' = d . d'`` divided by ``L_b0^2``.
    """

    length: np.ndarray
    rate: np.ndarray


class EquilibriumState(NamedTuple):
    """The static equilibrium at the structure's shape (Section 2.4, Eq. 3.21).

    ``x0 = [q, 0]`` (2 n_q,); ``rest_lengths`` L_t0 (n_t,) [m] from Eq. (3.21) with the
    gravity-case forces ``tendon_forces`` (n_t,) [N]; ``bar_forces`` (n_b,) [N].
    """

    x0: np.ndarray
    rest_lengths: np.ndarray
    tendon_forces: np.ndarray
    bar_forces: np.ndarray


class Transition(NamedTuple):
    """A tendon changing state during a simulation: ``time`` [s], 0-based ``tendon``, ``taut`` after it."""

    time: float
    tendon: int
    taut: bool


@dataclass(frozen=True)
class TabulatedRestLengths:
    """A rest-length schedule ``t -> (L_t0, L_t0')`` given by a :class:`~tenscli.dynamics_kernels.RestLengthTable`.

    Tabulated schedules are what the compiled integrator can evaluate; calling one
    evaluates the same compiled function (:func:`tenscli.dynamics_kernels.rest_lengths_into`).
    """

    table: RestLengthTable

    def rest_length_table(self) -> RestLengthTable:
        return self.table

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return rest_lengths_at(self.table, t)


@dataclass(frozen=True)
class ConstantRestLengths:
    """The schedule ``t -> (L_t0, 0)``: rest lengths held constant."""

    values: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "_table", kernels.constant_rest_length_table(self.values))

    def rest_length_table(self) -> RestLengthTable:
        """A one-knot table (:func:`tenscli.dynamics_kernels.constant_rest_length_table`)."""
        return self._table

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return rest_lengths_at(self._table, t)


def rest_lengths_at(table: RestLengthTable, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``(L_t0 (n_t,) [m], L_t0' (n_t,) [m/s])`` of a rest-length table at time t [s] (the compiled evaluation)."""
    L0, L0_dot = kernels.rest_lengths_batch(table, np.array([float(t)]))
    return L0[0], L0_dot[0]


def as_schedule(rest_lengths: RestLengths) -> RestLengthSchedule:
    """A callable schedule from a callable (returned unchanged) or an array of constant rest lengths [m]."""
    if callable(rest_lengths):
        return rest_lengths
    return ConstantRestLengths(np.array(rest_lengths, dtype=float))


@dataclass(frozen=True)
class NodalLoads:
    """External nodal loads w(t) of Eq. (2.14), piecewise linear in time.

    ``times (K,)`` [s] increasing, ``values (K, n_nodes, dim)`` [N]; linear between the
    knots and held at the first and last value outside them. They take the place of
    the structure's constant ``loads`` (so a disturbance on top of them is
    ``structure.loads + disturbance``); the bar weights are always added.
    :func:`simulate` restarts its integrator at the knots inside the span.
    """

    times: np.ndarray
    values: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "_table", piecewise_linear(self.times, self.values))

    def table(self) -> PiecewiseLinear:
        """The knots as a :class:`~tenscli.dynamics_kernels.PiecewiseLinear` table (values flattened to p)."""
        return self._table

    def __call__(self, t: float) -> np.ndarray:
        """w(t) (n_nodes dim,) [N], flat as p (the compiled evaluation)."""
        tab = self._table
        return kernels.piecewise_linear_batch(tab.times, tab.values, tab.slopes, np.array([float(t)]))[0][0]


@dataclass(frozen=True)
class LinearController:
    """A linear time-invariant controller in the loop, switched per segment (for the feedback runs of Section 5.3.3).

    With the measured coordinates ``y = p[outputs]`` and their reference r(t)::

        x_c' = A_c x_c + B_c (y + n(t) - r(t))
        L_t0 = L_t0,ff(t) + P (C_c x_c + D_c (y + n(t) - r(t)))

    where ``L_t0,ff`` is the rest-length schedule of :func:`simulate` and n(t) an
    optional measurement noise. The matrices
    switch at ``switch_times``: segment s (``A[s]``, ...) applies from
    ``switch_times[s]`` on (segment 0 also before); the state x_c is carried across a
    switch unchanged. :func:`simulate` restarts its integrator at the switch times and
    at the reference's knots inside the span.

    Parameters
    ----------
    outputs : (n_y,) int
        What y is: flat 0-based indices ``node * dim + direction`` into p, or with
        ``measure="tendon_lengths"`` 0-based tendons, whose lengths L_t (Eq. 2.4) are measured.
    reference : PiecewiseLinear
        r(t) of those coordinates [m] (:func:`tenscli.dynamics_kernels.piecewise_linear`);
        for tendon lengths the reference tendon vectors (n_y * dim columns, linear in t),
        whose lengths and their rates are r and r'.
    A, B, C, D : (S, n_c, n_c), (S, n_c, n_y), (S, n_u, n_c), (S, n_u, n_y)
        The controller per segment; a 2-D matrix is one segment.
    P : (n_t, n_u)
        Rest-length change [m] per unit of controller output.
    switch_times : (S,) [s]
        Start of each segment; default ``[0]``.
    x0 : (n_c,)
        Initial controller state; default 0.
    state_atol : float or (n_c,)
        Absolute integration tolerance of x_c; default (None) the smallest of the positions'.
    observer : (A_o, B_o, C_o), each (S, ...) or 2-D, optional
        A split ``A = A_o + B_o C + B C_o`` with sparse ``A_o (n_c, n_c)``,
        ``B_o (n_c, n_u)``, ``C_o (n_y, n_c)``, such as an observer-based controller's
        (plant model, input and measurement matrices: :mod:`tenscli.synth.h2`). The
        loop then evaluates ``x_c' = A_o x_c + B_o (C x_c) + B (C_o x_c + e)``, which
        costs O(nnz + n_c (2 n_u + n_y)) instead of n_c^2 (the thesis's closed loop runs
        2.1 x faster than with the dense A). Checked to reproduce A to 1e-9 of its largest
        entry; ``u'`` is formed with the split's A, so it is the rate of the integrated u.
        Default: ``A_o = A``, no ``B_o``, ``C_o``.
    measure : "positions" or "tendon_lengths"
        The kind of ``outputs`` (default positions).
    noise : PiecewiseLinear, optional
        Measurement noise n(t) on y [m] (n_y columns); default none. Its knots are
        integrator restarts, like the reference's (on the thesis closed loop, noise
        knots at 2 kHz cost 3.3 x the evaluations as restarts and 5.6 x inside steps).
    """

    outputs: np.ndarray
    reference: PiecewiseLinear
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    P: np.ndarray
    switch_times: np.ndarray = field(default_factory=lambda: np.zeros(1))
    x0: np.ndarray | None = None
    state_atol: float | np.ndarray | None = None
    observer: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    measure: str = "positions"
    noise: PiecewiseLinear | None = None

    def table(self, model: DynamicModel) -> kernels.ControllerTable:
        """The :class:`~tenscli.dynamics_kernels.ControllerTable` for ``model``; checks every shape."""
        A, B, C, D = (np.asarray(M, dtype=float) for M in (self.A, self.B, self.C, self.D))
        A, B, C, D = (M[None] if M.ndim == 2 else M for M in (A, B, C, D))
        switch = np.asarray(self.switch_times, dtype=float).reshape(-1)
        outputs = np.asarray(self.outputs, dtype=np.int64).reshape(-1)
        P = np.asarray(self.P, dtype=float)
        S, n_c, n_y = switch.size, A.shape[-1], outputs.size
        n_u = P.shape[1] if P.ndim == 2 else -1
        expected = {"A": (S, n_c, n_c), "B": (S, n_c, n_y), "C": (S, n_u, n_c), "D": (S, n_u, n_y)}
        for name, M in zip("ABCD", (A, B, C, D)):
            if M.shape != expected[name]:
                raise ValueError(f"controller {name}: expected shape {expected[name]} (segments, ...), got {M.shape}")
        if P.shape != (model.n_t, n_u):
            raise ValueError(f"controller P: expected shape ({model.n_t}, n_u), got {P.shape}")
        if np.any(np.diff(switch) <= 0):
            raise ValueError("controller switch_times must increase strictly")
        lengths = self.measure == "tendon_lengths"
        if self.measure not in ("positions", "tendon_lengths"):
            raise ValueError(f"controller measure: 'positions' or 'tendon_lengths', got {self.measure!r}")
        top, what = (model.n_t, "tendon indices") if lengths else (model.n_nodes * model.dim, "flat indices into p")
        if np.any((outputs < 0) | (outputs >= top)):
            raise ValueError(f"controller outputs: {what} must be in [0, {top})")
        columns = n_y * model.dim if lengths else n_y
        if self.reference.values.shape[1] != columns:
            raise ValueError(f"controller reference: {self.reference.values.shape[1]} columns for {n_y} outputs "
                             f"(expected {columns})")
        if self.noise is not None and self.noise.values.shape[1] != n_y:
            raise ValueError(f"controller noise: {self.noise.values.shape[1]} columns for {n_y} outputs")
        A_o, B_o, C_o = self._observer_split(A, B, C)
        q_index = np.full(model.n_nodes * model.dim, -1, dtype=np.int64)
        q_index[model.free_index] = np.arange(model.n_q)
        c = kernels.kernel_array
        where = np.full(n_y, -1, dtype=np.int64) if lengths else q_index[outputs]
        return kernels.ControllerTable(
            c(switch), kernels.sparse_rows(np.concatenate([A_o, B_o], axis=2)), kernels.sparse_rows(C_o),
            c(B.transpose(0, 2, 1)), c(np.concatenate([C, C @ (A_o + B_o @ C + B @ C_o)], axis=1)), c(D), c(C @ B),
            kernels.sparse_rows(P[None]), n_u,
            kernels.MEASURE_TENDON_LENGTHS if lengths else kernels.MEASURE_POSITIONS,
            c(np.stack([outputs, where]), np.int64),
            self.reference, kernels.no_table() if self.noise is None else self.noise)

    def _observer_split(self, A, B, C):
        """``(A_o, B_o, C_o)`` per segment (see ``observer``), checked against A."""
        S, n_c, n_y, n_u = A.shape[0], A.shape[1], B.shape[2], C.shape[1]
        if self.observer is None:
            return A, np.zeros((S, n_c, n_u)), np.zeros((S, n_y, n_c))
        parts = [np.asarray(M, dtype=float) for M in self.observer]
        A_o, B_o, C_o = (M[None] if M.ndim == 2 else M for M in parts)
        for name, M, shape in (("A_o", A_o, (S, n_c, n_c)), ("B_o", B_o, (S, n_c, n_u)), ("C_o", C_o, (S, n_y, n_c))):
            if M.shape != shape:
                raise ValueError(f"controller observer {name}: expected shape {shape}, got {M.shape}")
        mismatch = np.abs(A_o + B_o @ C + B @ C_o - A).max(axis=(1, 2)) / np.maximum(np.abs(A).max(axis=(1, 2)), 1e-300)
        if np.any(mismatch > 1e-9):
            s = int(np.argmax(mismatch))
            raise ValueError(f"controller observer split: A_o + B_o C + B C_o differs from A by {mismatch[s]:.2g} "
                             f"(relative) in segment {s}")
        return A_o, B_o, C_o

    @property
    def n_states(self) -> int:
        A = np.asarray(self.A)
        return int(A.shape[-1])

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.n_states) if self.x0 is None else np.asarray(self.x0, dtype=float).reshape(self.n_states)

    def knots(self) -> np.ndarray:
        """The times at which the closed loop is not smooth: switch times, the reference's and the noise's knots [s]."""
        noise = np.zeros(0) if self.noise is None else self.noise.times
        return np.concatenate([np.asarray(self.switch_times, dtype=float).reshape(-1), self.reference.times, noise])


class DynamicModel:
    """The equations of motion of a structure in its free nodal coordinates (see the module docstring).

    Parameters
    ----------
    structure
        The structure; its file shape fixes the bar lengths L_b and the values of
        the supported coordinates.
    baumgarte_frequency
        The rate ``w_B`` [rad/s] of the critically damped Baumgarte stabilisation
        (gains ``2 w_B`` on ``c'`` and ``w_B^2`` on ``c``). Default:
        ``0.1 *`` :attr:`characteristic_frequency` (:data:`BAUMGARTE_FRACTION`):
        constraint errors then decay an order of magnitude slower than the fastest
        vibration, well inside the stability region of an explicit integrator at
        the steps it takes anyway. (Measured on cross2d over 4 s: bar-length drift
        2e-12 without stabilisation, 2e-15 with ``0.1``, and 4e-10 with ``1.0``,
        where the critically damped double pole sits at DOP853's stability limit
        once the vibration has died out.) ``0`` switches stabilisation off, e.g.
        for a linearisation that must not contain the constraint poles at
        ``-w_B``.

    Attributes
    ----------
    free : ndarray of bool, (n_nodes dim,)
        Which entries of ``p`` are generalised coordinates.
    free_index : ndarray of int, (n_q,)
        Their indices in ``p``.
    mass_matrix : ndarray, (n_q, n_q)
        Constant M on the free coordinates.
    bar_transverse_inertia : ndarray, (n_b,)
        J of each bar [kg m^2].
    characteristic_frequency : float
        An upper bound of the natural frequencies [rad/s] (see
        :meth:`_characteristic_frequency`); sets the default Baumgarte rate and
        velocity tolerance.
    kernel_arrays : :class:`~tenscli.dynamics_kernels.ModelArrays`
        The model's constants as the compiled kernels read them.

    Raises
    ------
    StructureError
        If the supports fix the length of a bar (its constraint is then
        dependent and the KKT system singular).
    """

    def __init__(self, structure: Structure, *, baumgarte_frequency: float | None = None):
        from scipy.linalg.lapack import dposv

        s = structure
        self.structure = s
        self.n_nodes, self.dim = s.n_nodes, s.dim
        self.n_t = s.n_tendons
        self.free = ~s.supported.reshape(-1)
        self.free_index = np.flatnonzero(self.free)
        self.n_q = int(self.free_index.size)
        self.bar_lengths = s.bar_lengths.copy()
        self._p_fixed = np.where(self.free, 0.0, s.nodes.reshape(-1))
        # Element vectors t = [t_tendons; d_bars] = C p (Eq. 2.3) are affine in q: t = q A^T + t_fixed.
        C = np.kron(incidence_matrix(s.elements, s.n_nodes), np.eye(s.dim))
        self._A = C[:, self.free_index].copy()
        self._t_fixed = C @ self._p_fixed
        self._At = self._A[: self.n_t * s.dim]  # tendon rows
        self._Ab = self._A[self.n_t * s.dim :]  # bar rows
        self._sum_dim = np.kron(np.eye(s.n_bars), np.ones((1, s.dim)))  # adds up each bar's dim rows
        self._Lb_sq = self.bar_lengths**2
        self._EA = s.tendon_youngs_modulus * s.tendon_area
        self._damping = s.tendon_damping.copy()
        self._dposv = dposv

        m, L = s.bar_masses, self.bar_lengths
        J = m * (L**2 / 12 + (s.bar_outer_radius**2 + s.bar_inner_radius**2) / 4)
        self.bar_transverse_inertia = J
        M_nodes = np.zeros((s.n_nodes, s.n_nodes))
        for (i, j), mb, Jb, Lb in zip(s.bars, m, J, L):
            M_nodes[[i, j], [i, j]] += mb / 4 + Jb / Lb**2
            M_nodes[[i, j], [j, i]] += mb / 4 - Jb / Lb**2
        self.mass_matrix = np.kron(M_nodes, np.eye(s.dim))[np.ix_(self.free_index, self.free_index)]
        M_inv = np.linalg.inv(self.mass_matrix)
        self._M_inv = 0.5 * (M_inv + M_inv.T)

        # Constant nodal forces: half the bar weights and the loads w (Eq. 2.14).
        self._weights = half_bar_weights(s).reshape(-1)
        self._loads = s.loads.reshape(-1).astype(float)
        self._f_const = (self._weights + self._loads)[self.free_index]
        self._static_arrays = self._kernel_constants(m, J)
        self.baumgarte_frequency = 0.0  # for the set-up below; the rate is chosen with the frequency

        G0 = self._constraints(self.coordinates(s.nodes), np.zeros(self.n_q))[0]
        if np.linalg.matrix_rank(G0) < s.n_bars:
            degenerate = [b for b in range(s.n_bars) if not np.any(G0[b])]
            which = ", ".join(bar_label(s, b) for b in degenerate) if degenerate else "some bars"
            raise StructureError(
                f"the supports fix the length of {which} (its free coordinates cannot change it, Section 2.3.2): "
                "the bar-length constraints are dependent; free a direction of one of its nodes"
            )
        self.characteristic_frequency = self._characteristic_frequency()
        self.baumgarte_frequency = (
            BAUMGARTE_FRACTION * self.characteristic_frequency if baumgarte_frequency is None else float(baumgarte_frequency)
        )
        if self.baumgarte_frequency < 0:
            raise ValueError(f"baumgarte_frequency must be >= 0, got {self.baumgarte_frequency:g}")

    def _kernel_constants(self, bar_masses, J) -> dict:
        """The arrays of :class:`~tenscli.dynamics_kernels.ModelArrays`, but the Baumgarte rate.

        The mass block of bar b in direction r is ``[[a, o], [o, a]]`` with ``a = m/4 + J/L^2``,
        ``o = m/4 - J/L^2``; its inverse on the bar's free entries goes into ``bars[b, 1 + 3 r:]``.
        """
        s, dim = self.structure, self.dim
        bars = np.zeros((s.n_bars, 1 + 3 * dim))
        bars[:, 0] = self.bar_lengths
        for b, ((i, j), mb, Jb, Lb) in enumerate(zip(s.bars, bar_masses, J, self.bar_lengths)):
            a, o = mb / 4 + Jb / Lb**2, mb / 4 - Jb / Lb**2
            for r in range(dim):
                fi, fj = self.free[i * dim + r], self.free[j * dim + r]
                if fi and fj:
                    det = (a - o) * (a + o)
                    bars[b, 1 + 3 * r : 4 + 3 * r] = a / det, -o / det, a / det
                elif fi:
                    bars[b, 1 + 3 * r] = 1.0 / a
                elif fj:
                    bars[b, 3 + 3 * r] = 1.0 / a
        c = kernels.kernel_array
        return dict(
            dim=int(dim), n_t=int(self.n_t), elements=c(s.elements, np.int64), free_index=c(self.free_index, np.int64),
            nodal=c(np.stack([self._p_fixed, self._weights])), tendons=c(np.stack([self._EA, self._damping])), bars=bars,
        )

    @property
    def kernel_arrays(self) -> kernels.ModelArrays:
        """The model as :class:`~tenscli.dynamics_kernels.ModelArrays` (rebuilt if the Baumgarte rate was changed)."""
        arrays = getattr(self, "_arrays", None)
        if arrays is None or arrays.baumgarte != self.baumgarte_frequency:
            arrays = kernels.ModelArrays(baumgarte=float(self.baumgarte_frequency), **self._static_arrays)
            self._arrays = arrays
        return arrays

    # -- coordinates -------------------------------------------------------------
    def positions(self, q: np.ndarray) -> np.ndarray:
        """Nodal positions P (..., n_nodes, dim) [m] from q (..., n_q); fixed coordinates from the file."""
        q = np.asarray(q, dtype=float)
        p = np.broadcast_to(self._p_fixed, q.shape[:-1] + self._p_fixed.shape).copy()
        p[..., self.free_index] = q
        return p.reshape(q.shape[:-1] + (self.n_nodes, self.dim))

    def velocities(self, qd: np.ndarray) -> np.ndarray:
        """Nodal velocities P' (..., n_nodes, dim) [m/s] from q' (..., n_q); zero in fixed directions."""
        qd = np.asarray(qd, dtype=float)
        v = np.zeros(qd.shape[:-1] + self._p_fixed.shape)
        v[..., self.free_index] = qd
        return v.reshape(qd.shape[:-1] + (self.n_nodes, self.dim))

    def coordinates(self, P: np.ndarray) -> np.ndarray:
        """q (..., n_q) from nodal positions (or q' from velocities) P (..., n_nodes, dim)."""
        P = np.asarray(P, dtype=float)
        return P.reshape(P.shape[:-2] + (-1,))[..., self.free_index]

    def state(self, P: np.ndarray, P_dot: np.ndarray | None = None) -> np.ndarray:
        """x = [q, q'] (2 n_q,) from nodal positions and velocities (default: at rest)."""
        qd = np.zeros(self.n_q) if P_dot is None else self.coordinates(P_dot)
        return np.concatenate([self.coordinates(P), qd])

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, q') from states x (..., 2 n_q)."""
        x = np.asarray(x, dtype=float)
        return x[..., : self.n_q], x[..., self.n_q :]

    # -- element kinematics and forces (the compiled kernels, over samples) ----------------
    def _states(self, q, qd):
        """States (..., n_q) as two C-contiguous (N, n_q) arrays and the leading shape."""
        q, qd = np.broadcast_arrays(np.asarray(q, dtype=float), np.asarray(qd, dtype=float))
        lead = q.shape[:-1]
        N = int(np.prod(lead, dtype=int))
        return kernels.kernel_array(q.reshape(N, self.n_q)), kernels.kernel_array(qd.reshape(N, self.n_q)), lead

    def _per_tendon(self, value, lead, fill: float = 0.0) -> np.ndarray:
        """A per-tendon quantity ((n_t,) or (..., n_t); None: ``fill``) as a C-contiguous (N, n_t) array."""
        if value is None:
            value = fill
        shape = lead + (self.n_t,)
        N = int(np.prod(lead, dtype=int))
        return kernels.kernel_array(np.broadcast_to(np.asarray(value, dtype=float), shape).reshape(N, self.n_t))

    def _elements(self, q, qd):
        """Element vectors t (..., n_e, dim) (tendons first, as S = [S_t; S_b]), rates t', lengths, rates of length."""
        Q, QD, lead = self._states(q, qd)
        t, t_dot, L, L_dot = kernels.element_kinematics_batch(self.kernel_arrays, Q, QD)
        n_e = t.shape[1]
        return (t.reshape(lead + (n_e, self.dim)), t_dot.reshape(lead + (n_e, self.dim)),
                L.reshape(lead + (n_e,)), L_dot.reshape(lead + (n_e,)))

    def _constraints(self, q, qd):
        """At one state: G = dc/dq (n_b, n_q), c, c' = G q' and |d_b'|^2 (n_b,), ``c_b = (|d_b|^2 - L_b^2)/2``."""
        return self._constraint_terms(*self._elements(q, qd))

    def _constraint_terms(self, t, t_dot, L, L_dot):
        """:meth:`_constraints` from the element kinematics of one state.

        Row b of G is ``d_b^T dd_b/dq``; ``c = (L_b^2 - L_b0^2)/2``, ``c' = L_b L_b'``, and
        ``c'' = G q'' + |d_b'|^2``.
        """
        n_t = self.n_t
        d, d_dot, L_b = t[n_t:], t_dot[n_t:], L[n_t:]
        G = self._sum_dim @ (d.reshape(-1, 1) * self._Ab)
        return G, 0.5 * (L_b * L_b - self._Lb_sq), L_b * L_dot[n_t:], np.sum(d_dot * d_dot, axis=-1)

    def _law(self, L, L_dot, L0, L0_dot, active):
        """Tendon forces from lengths and rates (..., n_t): the physical law, or the branches ``active`` (see below).

        :func:`tenscli.dynamics_kernels.tendon_force` on every entry.
        """
        arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (L, L_dot, L0, L0_dot)))
        lead = arrays[0].shape[:-1]
        L, L_dot, L0, L0_dot = (self._per_tendon(v, lead) for v in arrays)
        branch = self._per_tendon(active, lead, kernels.PHYSICAL)
        return kernels.tendon_law_batch(L, L_dot, L0, L0_dot, self._static_arrays["tendons"],
                                        branch).reshape(lead + (self.n_t,))

    def _tendon_terms(self, q, qd, rest_lengths, rest_length_rates, active):
        """F_t (..., n_t) and the generalised tendon force ``-C_t^T F_t`` (..., n_q), Eq. (2.14)-(2.15)."""
        Q, QD, lead = self._states(q, qd)
        L0 = self._per_tendon(rest_lengths, lead)
        L0_dot = self._per_tendon(rest_length_rates, lead)
        branch = self._per_tendon(active, lead, kernels.PHYSICAL)
        F, f = kernels.tendon_terms_batch(self.kernel_arrays, Q, QD, L0, L0_dot, branch)
        return F.reshape(lead + (self.n_t,)), f.reshape(lead + (self.n_q,))

    def tendon_forces(self, q, qd, *, rest_lengths, rest_length_rates=None) -> np.ndarray:
        """Tendon forces F_t [N] (tension positive), Eq. (2.15), for states (..., n_q). Shape ``(..., n_t)``.

        With elongation ``e = L_t - L_t0`` and ``e' = L_t' - L_t0'``::

            F_t = max(0, E A e / L_t0 + d_damp e')   if e > 0
            F_t = 0                                   if e <= 0 (slack)

        For ``e > 0`` this is Eq. (2.15) as printed (the damping term
        ``d_damp e'`` acts on a taut tendon; a slack tendon has neither stiffness
        nor damping). The outer ``max(0, .)`` is an addition: when a stretched
        tendon shortens so fast that the damping term would exceed the elastic
        one, Eq. (2.15) would make it push; a tendon cannot push (Section 2.1),
        so its force is zero until ``E A e / L_t0 + d_damp e'`` is positive again.
        The force is continuous when a tendon goes slack and jumps from 0 to
        ``d_damp e'`` when a slack tendon is re-stretched (a Kelvin-Voigt tendon
        catching). Both branches dissipate: ``dE/dt <= 0`` for constant rest lengths.
        (:func:`tenscli.dynamics_kernels.tendon_force`.)
        """
        return self._tendon_terms(q, qd, rest_lengths, rest_length_rates, None)[0]

    def generalized_forces(self, q, qd, *, rest_lengths, rest_length_rates=None, active=None) -> GeneralizedForces:
        """The terms of the generalised force on the free coordinates, for states (..., n_q) [N].

        Tendons ``-C_t^T F_t`` (Eq. 2.14) with the force law of :meth:`tendon_forces`
        (or the branches ``active``, see :meth:`accelerations`); half bar weights
        ``m G / 2`` per node; loads ``w``.
        """
        f = self._tendon_terms(q, qd, rest_lengths, rest_length_rates, active)[1]
        return GeneralizedForces(f, self._weights[self.free_index], self._loads[self.free_index])

    def switching_functions(self, q, qd, *, rest_lengths, rest_length_rates=None) -> np.ndarray:
        """``s = min(k e, k e + d_damp e')`` per tendon [N], ``e = L_t - L_t0``, ``k = E A / L_t0``.

        A tendon pulls exactly where ``s > 0`` (:meth:`tendon_forces`), and ``s`` is
        continuous in time, so its zeros are the slack/taut transitions that
        :func:`simulate` locates. Shape ``(..., n_t)``.
        (:func:`tenscli.dynamics_kernels.switching_function`.)
        """
        Q, QD, lead = self._states(q, qd)
        L0 = self._per_tendon(rest_lengths, lead)
        L0_dot = self._per_tendon(rest_length_rates, lead)
        return kernels.switching_functions_batch(self.kernel_arrays, Q, QD, L0, L0_dot).reshape(lead + (self.n_t,))

    def _nodal_loads(self, loads) -> np.ndarray:
        """External loads w as a flat (n_nodes dim,) array [N]; None: the structure's."""
        if loads is None:
            return self._loads
        w = kernels.kernel_array(np.asarray(loads, dtype=float).reshape(-1))
        if w.size != self._loads.size:
            raise ValueError(f"loads must have {self.n_nodes} x {self.dim} entries, got {w.size}")
        return w

    def accelerations(self, q, qd, *, rest_lengths, rest_length_rates=None, active=None, loads=None) -> Accelerations:
        """Solve the KKT system of the module docstring at one state (q, q') of shape (n_q,).

        ``rest_lengths`` L_t0 (n_t,) [m] and ``rest_length_rates`` L_t0' (n_t,) [m/s]
        (default 0). The generalised force is ``f = (-C_t^T F_t + w)`` (Eq. 2.14) on
        the free coordinates plus the half bar weights; ``loads`` w (n_nodes, dim) [N]
        defaults to the structure's. ``active`` (n_t,) of 0/1
        fixes each tendon's branch of the force law (``E A e / L_t0 + d_damp e'``
        where 1, zero where 0) instead of the physical law of :meth:`tendon_forces`;
        :func:`simulate` uses it between transitions so the right-hand side is smooth.

        The KKT system is solved by its Schur complement, which is diagonal for a
        Class 1 structure (:func:`tenscli.dynamics_kernels.accelerations_into`).
        """
        n_t = self.n_t
        c = kernels.kernel_array
        L0 = c(np.broadcast_to(np.asarray(rest_lengths, dtype=float), (n_t,)))
        L0_dot = np.zeros(n_t) if rest_length_rates is None else c(
            np.broadcast_to(np.asarray(rest_length_rates, dtype=float), (n_t,)))
        branch = np.full(n_t, kernels.PHYSICAL) if active is None else c(np.asarray(active, dtype=float))
        qdd, lam, F_t, status = kernels.accelerations(
            self.kernel_arrays, c(np.asarray(q, dtype=float)), c(np.asarray(qd, dtype=float)),
            L0, L0_dot, branch, self._nodal_loads(loads),
        )
        if status != 0:
            raise SimulationError("the bar-constraint matrix G M^-1 G^T is singular (a bar whose free coordinates "
                                  "cannot change its length)")
        return Accelerations(qdd, lam, lam * self.bar_lengths, F_t)

    def rhs(self, t: float, x: np.ndarray, *, rest_lengths: RestLengths, active=None, loads=None) -> np.ndarray:
        """x' = [q', q''] (2 n_q,) at time t [s] for the rest-length schedule (or constant array) ``rest_lengths``.

        ``loads``: w as an array (n_nodes, dim) [N], a callable ``t -> w`` (e.g.
        :class:`NodalLoads`), or None (the structure's).
        """
        L0, L0_dot = as_schedule(rest_lengths)(t)
        w = loads(t) if callable(loads) else loads
        n = self.n_q
        acc = self.accelerations(x[:n], x[n:], rest_lengths=L0, rest_length_rates=L0_dot, active=active, loads=w)
        return np.concatenate([x[n:], acc.qdd])

    def _solve_spd(self, A: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Solve the small symmetric positive definite system A x = b (LAPACK dposv: little call overhead)."""
        _, x, info = self._dposv(A, b)
        if info != 0:
            raise SimulationError(f"the bar-constraint matrix G M^-1 G^T is singular (LAPACK info {info})")
        return x
    # -- invariants ----------------------------------------------------------------------
    def energy(self, q, qd, *, rest_lengths) -> Energy:
        """Kinetic, gravity, elastic and load energy [J] of states (..., n_q) (see :class:`Energy`).

        Constant in time for constant rest lengths and zero damping; with damping
        it decreases (see :meth:`tendon_forces`).
        """
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        _, _, L, _ = self._elements(q, qd)
        return self._energy(q, qd, L[..., : self.n_t], np.asarray(rest_lengths, dtype=float))

    def _energy(self, q, qd, L_t, L0) -> Energy:
        """:meth:`energy` with the tendon lengths L_t (..., n_t) given."""
        kinetic = 0.5 * np.sum((qd @ self.mass_matrix) * qd, axis=-1)
        p = self.positions(q).reshape(q.shape[:-1] + (-1,))
        stretch = np.maximum(L_t - L0, 0.0)
        elastic = 0.5 * np.sum(self._EA / L0 * stretch**2, axis=-1)
        return Energy(kinetic, -(p @ self._weights), elastic, -(p @ self._loads))

    def constraint_drift(self, q, qd) -> ConstraintDrift:
        """Relative bar-length error and its rate for states (..., n_q) (see :class:`ConstraintDrift`)."""
        _, _, L, L_dot = self._elements(np.asarray(q, dtype=float), np.asarray(qd, dtype=float))
        return self._drift(L, L_dot)

    def _drift(self, L, L_dot) -> ConstraintDrift:
        """:meth:`constraint_drift` from the element lengths and rates (..., n_e)."""
        L_b, L_b_dot = L[..., self.n_t :], L_dot[..., self.n_t :]
        return ConstraintDrift(
            np.max(np.abs(L_b - self.bar_lengths) / self.bar_lengths, axis=-1),
            np.max(np.abs(L_b_dot) / self.bar_lengths, axis=-1),
        )

    def project(self, q, qd, *, tol: float = 1e-15, max_iterations: int = 20) -> tuple[np.ndarray, np.ndarray]:
        """The nearest consistent state: q on ``c(q) = 0`` and q' with ``G q' = 0``, both in the M-norm.

        Positions by Gauss-Newton steps ``dq = -M^-1 G^T (G M^-1 G^T)^-1 c`` until
        ``max |c_b| / L_b^2 <= tol``; velocities by the M-orthogonal projection onto
        the null space of G.
        """
        q = np.array(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        for _ in range(max_iterations):
            G, c, _, _ = self._constraints(q, qd)
            if np.max(np.abs(c) / self._Lb_sq) <= tol:
                break
            GMi = G @ self._M_inv
            q = q - self._solve_spd(GMi @ G.T, c) @ GMi
        G = self._constraints(q, qd)[0]
        GMi = G @ self._M_inv
        return q, qd - self._solve_spd(GMi @ G.T, G @ qd) @ GMi

    def _characteristic_frequency(self) -> float:
        """Upper bound [rad/s] of the natural frequencies at the file shape, or the pendulum rate.

        ``sqrt(max eig(K_t, M))`` with the axial tendon stiffness
        ``K_t = sum (E A / L_t) u u^T`` on the free coordinates (the bar constraints
        only lower the highest frequency), and ``sqrt(|G| / min L_b)``; at least 1 rad/s.
        """
        import scipy.linalg

        s = self.structure
        candidates = [1.0]
        if s.n_tendons:
            t, _, L, _ = self._elements(self.coordinates(s.nodes), np.zeros(self.n_q))
            u = t[: self.n_t] / L[: self.n_t, None]
            B = (u[:, :, None] * self._At.reshape(self.n_t, s.dim, self.n_q)).sum(axis=1)  # dL_t/dq
            K = B.T @ ((self._EA / L[: self.n_t])[:, None] * B)
            top = scipy.linalg.eigh(K, self.mass_matrix, eigvals_only=True)[-1]
            candidates.append(float(np.sqrt(max(top, 0.0))))
        g = float(np.linalg.norm(s.gravity))
        if g > 0:
            candidates.append(float(np.sqrt(g / np.min(self.bar_lengths))))
        return max(candidates)




def equilibrium_state(model: DynamicModel) -> EquilibriumState:
    """The state at rest at the structure's shape and the rest lengths that hold it there.

    Tendon forces from the gravity-case statics (Eq. 2.46-2.59, :func:`tenscli.statics.solve_statics`),
    rest lengths from Eq. (3.21), ``L_t0 = L_t / (1 + F_t / (E A_t))``; with these,
    Eq. (2.15) gives back exactly F_t at the shape. Raises :class:`InfeasibleError`
    if the statics is infeasible.
    """
    s = model.structure
    sol = solve_statics(s, GRAVITY)
    if not sol.feasible:
        raise InfeasibleError(sol.message)
    L_t = element_lengths(s.nodes, s.tendons)
    L0 = rest_lengths_eq_3_21(L_t, sol.tendon_forces, s.tendon_youngs_modulus * s.tendon_area)
    return EquilibriumState(model.state(s.nodes), L0, sol.tendon_forces, sol.bar_forces)


@dataclass(frozen=True)
class Simulation:
    """A simulated response sampled at a fixed rate; ``n_s`` samples.

    Attributes
    ----------
    time : (n_s,) [s]
    states : (n_s, 2 n_q) x = [q, q'] [m, m/s]
    positions, velocities : (n_s, n_nodes, dim) [m], [m/s]
    rest_lengths : (n_s, n_t) [m], the rest lengths at the samples (with a controller: the commanded ones)
    rest_length_rates : (n_s, n_t) [m/s], their rates (the force law's damping term reads them)
    tendon_forces : (n_s, n_t) [N], the physical law of :meth:`DynamicModel.tendon_forces`
    elongations : (n_s, n_t) [m], L_t - L_t0
    slack : (n_s, n_t) bool, True where a tendon carries no force
    length_drift : (n_s,) [1], max_b |L_b - L_b0| / L_b0
    rate_drift : (n_s,) [1/s], max_b |L_b'| / L_b0
    energy : :class:`Energy` of (n_s,) arrays [J]
    transitions : every slack/taut transition, in time order
    nfev : right-hand-side evaluations
    segments : integrations between restarts (transitions and breaks)
    method, rtol, atol : the integrator and its tolerances (atol per integrated state)
    step_beta : its step-size control (0: scipy's; > 0: stabilised, see :func:`simulate`)
    controller_states : (n_s, n_c), the states x_c of a :class:`LinearController` (n_c = 0 without)
    """

    time: np.ndarray
    states: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    rest_lengths: np.ndarray
    tendon_forces: np.ndarray
    elongations: np.ndarray
    slack: np.ndarray
    length_drift: np.ndarray
    rate_drift: np.ndarray
    energy: Energy
    transitions: tuple[Transition, ...]
    nfev: int
    segments: int
    method: str
    rtol: float
    atol: np.ndarray
    controller_states: np.ndarray | None = None
    rest_length_rates: np.ndarray | None = None
    step_beta: float = 0.0


def _schedule_at(schedule: RestLengthSchedule, times: np.ndarray, n_t: int) -> tuple[np.ndarray, np.ndarray]:
    """The schedule at several times: L_t0 and L_t0', each (len(times), n_t)."""
    table = getattr(schedule, "rest_length_table", None)
    if table is not None:
        return kernels.rest_lengths_batch(table(), kernels.kernel_array(np.asarray(times, dtype=float)))
    values = [schedule(float(t)) for t in times]
    return (np.array([v[k] for v in values], dtype=float).reshape(times.size, n_t) for k in (0, 1))


@dataclass(frozen=True)
class _LeftOf:
    """A schedule (or loads) seen from inside an integration segment [t, stop): evaluated at ``min(t, t_max)``.

    ``t_max`` is the float just below the segment's stop, so the right-hand side and
    the switching functions see the left piece of a schedule with a kink there (a
    break), also in the integrator's last stage at ``t = stop``.
    """

    fn: Callable
    t_max: float

    def __call__(self, t):
        return self.fn(min(t, self.t_max))


class _Switches:
    """``g_i = sigma_i s_i + margin_i`` per tendon over one segment (sigma = +1 taut, -1 slack).

    The segment's branch stays valid while every ``g_i > 0``; the first zero is
    the next transition. A tendon that has just changed branch starts at
    ``s_i ~ 0``, on either side by the root finder's rounding; ``margin_i``
    (``max(0, -sigma_i s_i)`` at the start plus ``E A`` times a strain of
    :data:`EVENT_MARGIN_STRAIN`) makes every ``g_i`` start positive, so that a
    return across zero is seen; it moves a transition by a force of order
    1e-15 E A. (The compiled integrator does the same in
    :func:`tenscli.dynamics_kernels.switching_at`.)
    """

    def __init__(self, model: DynamicModel, schedule: RestLengthSchedule, active: np.ndarray, x_ref, t0, z0):
        self.model, self.schedule, self.x_ref = model, schedule, x_ref
        self.sign = np.where(active, 1.0, -1.0)
        self.margin = 0.0
        self.margin = np.maximum(0.0, -self(np.array([t0]), z0[:, None])[0]) + EVENT_MARGIN_STRAIN * model._EA

    def __call__(self, times: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """g at states Z (2 n_q, k) (integrator coordinates) and times (k,). Shape (k, n_t)."""
        L0, L0_dot = _schedule_at(self.schedule, times, self.model.n_t)
        q, qd = self.model.split(Z.T + self.x_ref)
        return self.sign * self.model.switching_functions(q, qd, rest_lengths=L0, rest_length_rates=L0_dot) + self.margin


def _first_transition(switches: _Switches, dense, t_old: float, t_new: float, subdivisions: int):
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


def _solver_class(method):
    """None for the compiled integrator, else the scipy ``OdeSolver`` class of ``method``."""
    import scipy.integrate

    if isinstance(method, type):
        return method
    if method == COMPILED:
        return None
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
        same error expressed as a velocity of the fastest motion). On the thesis
        feedforward run these defaults give the max error in p_cont to 2e-8
        relative (against rtol 1e-13), and tightening both 10x changes it by
        1.8e-8 relative (``tests/reference/test_simulate_compiled.py``). Looser
        defaults would still meet the issue's 1e-5 (rtol 1e-9: 2e-7, 20 % fewer
        evaluations; 1e-8: 2e-6, 36 % fewer), but energy conservation through free
        vibration degrades in proportion (cross2d: 4e-5 of the added energy at
        1e-10, 5.5e-4 at 1e-9), and the compiled run is fast enough at 1e-10.
    method
        ``"DOP853"`` (default): the compiled Dormand-Prince 8(5,3) integrator of
        :mod:`tenscli.dop853`, the same algorithm as scipy's, with the event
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
        :func:`tenscli.dop853.integrate`): 0 is scipy's, > 0 Hairer's stabilised PI
        control. Default: 0.04 with a controller (with states) in the loop on the
        compiled integrator, 0 otherwise. It pays where stability, not accuracy, limits
        the step: the thesis's H2 closed loops (fastest modes 2.9 kHz), where the plain
        control rejects 2027 of about 7400 steps over 1.5 s; there 0.04 cuts the
        evaluations from 104968 to 89731 (15 %). Where accuracy limits the step it costs:
        13 % more on the open-loop thesis run (80113 -> 90880), 13 % on a slow
        one-state loop on cross2d (1177 -> 1330), and 22 % on the thesis closed loop with
        `--friction 1e-6` (852 restarts, each a slower start: 160890 -> 196329).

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
    solver_class = _solver_class(method)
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
        loads = NodalLoads(np.zeros(1), model._nodal_loads(loads)[None])
    scale = DEFAULT_ATOL_FRACTION * float(np.max(model.bar_lengths))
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
        return _simulate_scipy(model, schedule, x0, t_samples, stops, rtol, atol, solver_class, max_step, subdivisions,
                               max_transitions, loads, controller, progress or _no_progress)
    return _simulate_compiled(model, schedule, x0, t_samples, stops, rtol, atol, max_step, subdivisions,
                              max_transitions, float(step_beta), loads, controller, scale,
                              kernels.no_table() if disturbance is None else disturbance, progress or _no_progress)


def _no_progress(_t: float) -> None:
    pass


def _simulate_scipy(model, schedule, x0, t_samples, stops, rtol, atol, solver_class, max_step, subdivisions,
                    max_transitions, loads, controller, progress) -> Simulation:
    """:func:`simulate` with a scipy ``OdeSolver``, the event logic in Python."""
    if controller is not None:
        raise ValueError(f"a controller needs the compiled integrator (method={COMPILED!r})")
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
    for stop in stops:
        t_max = float(np.nextafter(stop, -np.inf))
        left = _LeftOf(schedule, t_max)
        w = None if loads is None else _LeftOf(loads, t_max)
        L0, L0_dot = left(t)
        q, qd = model.split(z + x_ref)
        active = model.switching_functions(q, qd, rest_lengths=L0, rest_length_rates=L0_dot) > 0
        if filled == 1:
            branches[0] = active
        while t < stop:
            segments += 1
            switches = _Switches(model, left, active, x_ref, t, z)
            branch = active.astype(float)
            solver = solver_class(
                lambda tt, zz: model.rhs(tt, zz + x_ref, rest_lengths=left, active=branch, loads=w),
                t, z, stop, rtol=rtol, atol=atol, max_step=max_step,
            )
            hit = None
            while solver.status == "running" and hit is None:
                message = solver.step()
                if solver.status == "failed":
                    raise SimulationError(f"integration failed at t = {solver.t:.6g} s: {message}")
                dense = solver.dense_output()
                hit = _first_transition(switches, dense, solver.t_old, solver.t, subdivisions)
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
                if len(transitions) > max_transitions:
                    raise SimulationError(_too_many(max_transitions, t, transitions[-1].tendon))
        progress(stop)
    time = t_samples[:filled]
    L0, L0_dot = _schedule_at(schedule, time, model.n_t)
    method = solver_class.__name__
    return _sampled(model, time, states[:filled], np.zeros((filled, 0)), L0, L0_dot, branches[:filled], tuple(transitions),
                    nfev, segments, SCIPY_PREFIX + method, rtol, atol)


def _too_many(max_transitions, t, tendon) -> str:
    return (f"more than {max_transitions} slack/taut transitions by t = {t:.6g} s "
            f"(last: tendon {tendon + 1}); a tendon is chattering at zero force")


def _simulate_compiled(model, schedule, x0, t_samples, stops, rtol, atol, max_step, subdivisions,
                       max_transitions, step_beta, loads, controller, scale, disturbance, progress) -> Simulation:
    """:func:`simulate` with the compiled integrator :func:`tenscli.dop853.integrate`."""
    from tenscli import dop853

    get_table = getattr(schedule, "rest_length_table", None)
    if get_table is None:
        raise ValueError(f"the compiled integrator (method={COMPILED!r}) needs a tabulated rest-length schedule "
                         "(an array, ConstantRestLengths, TabulatedRestLengths, tenscli.simulate.ReferenceSchedule); "
                         f"use method='{SCIPY_PREFIX}DOP853' for an arbitrary callable")
    table = get_table()
    if table.EA.size != model.n_t:
        raise ValueError(f"the rest-length schedule has {table.EA.size} tendons, the structure {model.n_t}")
    n_q, n_t = model.n_q, model.n_t
    if controller is None:
        ctl, xc0, atol_c = kernels.no_controller(n_t), np.zeros(0), np.zeros(0)
    else:
        ctl, xc0 = controller.table(model), controller.initial_state()
        default_c = float(np.min(atol[:n_q])) if n_q else scale
        atol_c = np.broadcast_to(default_c if controller.state_atol is None else np.asarray(controller.state_atol, float),
                                 xc0.shape).astype(float)
    w = loads.table() if loads is not None else piecewise_linear(np.zeros(1), model._loads[None])
    x_full = np.concatenate([x0, xc0])
    x_ref = kernels.kernel_array(np.concatenate([x0[:n_q], np.zeros(n_q + xc0.size)]))
    prob = kernels.Problem(model.kernel_arrays, table, w, ctl, x_ref, disturbance)
    atol_full = kernels.kernel_array(np.concatenate([atol, atol_c]))
    n_samples = t_samples.size
    states = np.empty((n_samples, x_full.size))
    states[0] = x_full
    branches = np.empty((n_samples, n_t), dtype=np.bool_)
    size = max_transitions + n_t + 1
    tr_time, tr_tendon, tr_taut = np.empty(size), np.empty(size, dtype=np.int64), np.empty(size, dtype=np.bool_)
    counts = np.zeros(5, dtype=np.int64)
    z, t, code = x_full - x_ref, float(t_samples[0]), dop853.OK
    for stop in stops:  # one call per stop: the same run as one call over all stops, with progress between
        code, t_code = dop853.integrate(
            prob, dop853.TABLEAU, z, t, np.array([stop], dtype=float), t_samples,
            float(rtol), atol_full, float(max_step), int(subdivisions), int(max_transitions), step_beta,
            EVENT_MARGIN_STRAIN * model._EA, states, branches, tr_time, tr_tendon, tr_taut, counts,
        )
        if code != dop853.OK:
            break
        t = stop
        progress(stop)
    filled, nfev, segments, n_tr = (int(c) for c in counts[:4])
    if code == dop853.STEP_TOO_SMALL:
        raise SimulationError(f"integration failed at t = {t_code:.6g} s: required step size is less than spacing between numbers.")
    if code == dop853.SINGULAR_CONSTRAINTS:
        raise SimulationError(f"the bar-constraint matrix G M^-1 G^T became singular at t = {t_code:.6g} s")
    if code == dop853.ROOT_NOT_FOUND:
        raise SimulationError(f"the transition of tendon {counts[4] + 1} near t = {t_code:.6g} s could not be located")
    if code == dop853.TOO_MANY_TRANSITIONS:
        raise SimulationError(_too_many(max_transitions, t_code, int(tr_tendon[n_tr - 1])))
    transitions = tuple(Transition(float(tr_time[k]), int(tr_tendon[k]), bool(tr_taut[k])) for k in range(n_tr))
    time, X = t_samples[:filled], states[:filled]
    L0, L0_dot = kernels.commanded_rest_lengths_batch(prob, time, X)
    sim = _sampled(model, time, X[:, : 2 * n_q].copy(), X[:, 2 * n_q :].copy(), L0, L0_dot, branches[:filled],
                   transitions, nfev, segments, COMPILED, rtol, atol_full)
    return replace(sim, step_beta=step_beta)


def _sampled(model, time, X, Xc, L0, L0_dot, branches, transitions, nfev, segments, method, rtol, atol) -> Simulation:
    """Derived per-sample quantities of a simulation (vectorised over samples).

    ``L0``, ``L0_dot`` (n_s, n_t) are the rest lengths and rates at the samples (the
    schedule's, right-continuous at breaks, with a controller's contribution).
    Also checks that every sample lies on the side of each tendon's switching
    function that its integration branch assumed; a sample on the other side
    means a slack excursion shorter than a sub-step went unseen.
    """
    q, qd = model.split(X)
    _, _, L_all, L_dot_all = model._elements(q, qd)
    L, L_dot = L_all[:, : model.n_t], L_dot_all[:, : model.n_t]
    tendons = model.kernel_arrays.tendons
    c = kernels.kernel_array
    s = kernels.switching_batch(c(L), c(L_dot), c(L0), c(L0_dot), tendons)
    wrong = np.where(branches, s, -s) < -MISSED_TRANSITION_STRAIN * model._EA
    if wrong.any():
        k, i = np.argwhere(wrong)[0]
        raise SimulationError(
            f"tendon {i + 1} was {'slack' if branches[k, i] else 'taut'} at t = {time[k]:.6g} s, but the integrator "
            "stepped over its transition (an excursion within one sub-step); raise subdivisions or lower max_step"
        )
    forces = model._law(L, L_dot, L0, L0_dot, None)
    drift = model._drift(L_all, L_dot_all)
    return Simulation(
        time=time,
        states=X,
        positions=model.positions(q),
        velocities=model.velocities(qd),
        rest_lengths=L0,
        tendon_forces=forces,
        elongations=L - L0,
        slack=forces <= 0.0,
        length_drift=drift.length,
        rate_drift=drift.rate,
        energy=model._energy(q, qd, L, L0),
        transitions=transitions,
        nfev=nfev,
        segments=segments,
        method=method,
        rtol=rtol,
        atol=atol,
        controller_states=Xc,
        rest_length_rates=L0_dot,
    )
