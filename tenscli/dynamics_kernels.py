"""Compiled per-state physics of :mod:`tenscli.dynamics` (Section 2.3) and the time tables that drive it.

The one implementation of the element kinematics (Eq. 2.3), the tendon force law
of Eq. (2.15), the switching functions of the slack/taut transitions, the
accelerations (the KKT system of the bar constraints), and the evaluation of the
input tables: rest lengths (Eq. 3.21 or interpolated), external loads w(t)
(Eq. 2.14) and a linear controller in the loop. :class:`tenscli.dynamics.DynamicModel`
calls these functions for its public methods (vectorised over samples by the
``*_batch`` functions) and :mod:`tenscli.dop853` calls them inside its compiled
integration loop. Everything here is ``numba.njit(cache=True)`` on plain arrays,
grouped in NamedTuples; indices are 0-based, ``p`` is the flat node-major nodal
coordinate vector (``P.reshape(-1)``), ``q`` its free entries.

Class 1 structure (every node is the end of exactly one bar) makes the nodal
mass matrix block diagonal per bar and per direction, so ``G M^-1 G^T`` is
diagonal and the multiplier of each bar has the closed form of
:func:`accelerations_into`.

Speed and compile time: numba's compile time grows with the number of call
sites and with the number of arrays passed at each, and at run time every array
argument and view is reference-counted. So the tables pack related arrays into
a few 2-D ones, the scratch arrays of one evaluation live in one
:class:`Workspace` whose rows the kernels index directly (no views), the state is
passed whole (``x = [q, q', x_c]``), and the functions run per evaluation are
compiled without reference counting (:data:`HOT`).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

#: Options of the kernels that allocate nothing (those run per right-hand side or switching
#: evaluation): compiled without numba's reference counting (``_nrt=False``, a numba flag meant for
#: such code). With it every array they touch costs an atomic increment and decrement, which made the
#: thesis2d right-hand side 2.4 x slower (measured 2.9 against 1.2 us per evaluation).
HOT = {"cache": True, "_nrt": False}

#: A ``branch`` entry selecting the physical force law of Eq. (2.15) (instead of a fixed branch 1 or 0).
PHYSICAL = -1.0

#: What a controller in the loop measures: coordinates of p, or tendon lengths L_t (Eq. 2.4).
MEASURE_POSITIONS = 0
MEASURE_TENDON_LENGTHS = 1

#: Rest-length table modes: interpolate L_t0 directly, or Eq. (3.21) on interpolated tendon vectors and forces.
MODE_INTERPOLATE = 0
MODE_EQ_3_21 = 1

# -- tables -------------------------------------------------------------------------------------


class ModelArrays(NamedTuple):
    """The constant data of a :class:`~tenscli.dynamics.DynamicModel` that the kernels read.

    ``elements (n_e, 2)`` start and end nodes, tendons first (``S = [S_t; S_b]``; element
    vector ``t = p_end - p_start``, Eq. 2.3); ``free_index (n_q,)`` the entries of p that are
    q; ``nodal (2, n_p)``: the file values of the supported coordinates [m] (0 where free)
    and the half bar weights per node [N]; ``tendons (2, n_t)``: ``E A`` [N] and ``d_damp``
    [N s/m]; ``bars (n_b, 1 + 3 dim)``: the length L_b [m], then per direction r the
    entries ``(ii, ij, jj)`` [1/kg] of the inverse of the bar's 2x2 nodal mass block on its
    free coordinates (0 where fixed); ``baumgarte`` w_B [rad/s].
    """

    dim: int
    n_t: int
    baumgarte: float
    elements: np.ndarray
    free_index: np.ndarray
    nodal: np.ndarray
    tendons: np.ndarray
    bars: np.ndarray


class PiecewiseLinear(NamedTuple):
    """Values linear in time between knots, held constant outside them.

    ``times (K,)`` [s] increasing; ``values (K, n)``; ``slopes (max(K-1, 0), n)`` per segment
    (``(values[k+1] - values[k]) / (times[k+1] - times[k])``, see :func:`piecewise_linear`).
    Right-continuous: at a knot the segment that starts there applies.
    """

    times: np.ndarray
    values: np.ndarray
    slopes: np.ndarray


class RestLengthTable(NamedTuple):
    """A rest-length schedule as tables, evaluated by :func:`rest_lengths_into`.

    ``values (K, n_t, w)`` at ``times (K,)`` [s], with slopes per segment
    ``slopes (K-1, n_t, w)``, linear between the knots and held outside them.
    ``mode`` :data:`MODE_INTERPOLATE`: ``w = 1``, the rest lengths L_t0 [m] themselves
    (``K = 1``: constant rest lengths). :data:`MODE_EQ_3_21`: ``w = dim + 1``, per tendon
    its vector d [m] (``dim`` entries) and its force F_t [N], put into Eq. (3.21) with
    ``EA (n_t,)`` [N] (Section 5.2.2).
    """

    mode: int
    times: np.ndarray
    values: np.ndarray
    slopes: np.ndarray
    EA: np.ndarray


class SparseRows(NamedTuple):
    """One sparse matrix per controller segment, in compressed rows.

    Row r of segment s holds ``data[k]`` in column ``indices[k]`` for k in
    ``indptr[s, r]:indptr[s, r + 1]`` (``indptr (S, n_rows + 1)`` offsets into the shared
    ``indices``, ``data (nnz,)``). The indices are unsigned: numba then indexes without
    the wrap-around test for negative indices, which halves the time of the product.
    """

    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray


class ControllerTable(NamedTuple):
    """An LTI controller in the loop, per segment (see :class:`tenscli.dynamics.LinearController`).

    The controller ``x_c' = A_c x_c + B_c e``, ``u = C_c x_c + D_c e`` is stored in its
    observer split ``A_c = A_o + B_o C_c + B_c C_o`` and evaluated as
    ``x_c' = A_o x_c + B_o v + B_c (C_o x_c + e)``, ``v = C_c x_c``, ``u = v + D_c e``:
    ``M = [A_o, B_o]`` (n_c rows over the columns ``[x_c, v]``) and ``C_o`` (n_y rows)
    are :class:`SparseRows`; ``Bt (S, n_y, n_c)`` is ``B_c`` transposed; ``CCA (S, 2 n_u, n_c)``
    stacks ``C_c`` over ``C_c A_c`` and ``CB`` is ``C_c B_c``, ``D (S, n_u, n_y)``: one pass
    over x_c gives v and the rate ``u' = C_c A_c x_c + C_c B_c e + D_c e'`` (= C_c x_c' + D_c e',
    without x_c'). ``switch_times (S,)`` [s]:
    segment s applies from ``switch_times[s]`` (segment 0 also before it); ``P`` (one
    segment of :class:`SparseRows`, n_t rows over u) maps the controller output to
    rest-length changes [m]; ``n_u`` the number of outputs; ``measure`` what y is:
    :data:`MEASURE_POSITIONS`, with ``outputs (2, n_y)`` the measured coordinates' flat
    indices into p and their positions in q (-1 where fixed), or
    :data:`MEASURE_TENDON_LENGTHS`, with ``outputs[0]`` the measured tendons (0-based);
    ``reference`` r(t) (n_y columns; for tendon lengths the reference tendon vectors,
    n_y * dim columns, whose lengths are r) and ``noise`` n(t) (n_y columns, or none) [m]:
    the controller reads ``e = y + n(t) - r(t)``. Zero sizes: no controller.
    """

    switch_times: np.ndarray
    M: SparseRows
    C_o: SparseRows
    Bt: np.ndarray
    CCA: np.ndarray
    D: np.ndarray
    CB: np.ndarray
    P: SparseRows
    n_u: int
    measure: int
    outputs: np.ndarray
    reference: PiecewiseLinear
    noise: PiecewiseLinear


class Problem(NamedTuple):
    """Everything the compiled right-hand side reads: the model, its input tables and the state offset.

    ``x_ref (2 n_q + n_c,)``: the integrator works on ``z = x - x_ref`` (see
    :func:`tenscli.dynamics.simulate`). ``disturbance`` d(t) (n_t columns, or none) [m]
    is added to the commanded rest lengths: actuator friction (Section 4.2.2).
    """

    model: ModelArrays
    schedule: RestLengthTable
    loads: PiecewiseLinear
    controller: ControllerTable
    x_ref: np.ndarray
    disturbance: PiecewiseLinear


class Workspace(NamedTuple):
    """Scratch arrays of one evaluation, allocated once per integration or batch (:func:`workspace`).

    ``x (n_z,)`` the state; ``nodal (6, n_p)``: p, p', f, p'', w, w'; ``vectors (2, n_e, dim)``:
    t, t'; ``lengths (2, n_e)``: L, L'; ``tendons (5, n_t)``: L_t0, L_t0', F_t, d, d';
    ``multipliers (n_b,)``; ``controller (7, n_y)``: r, r', e = y + n - r, e', C_o x_c + e,
    n, n'; ``feedback (2, n_u)``: u, u'; ``xv (n_c + 2 n_u,)``: x_c, v = C_c x_c and C_c A_c x_c;
    ``xc_dot (n_c,)``.
    """

    x: np.ndarray
    xc_dot: np.ndarray
    nodal: np.ndarray
    vectors: np.ndarray
    lengths: np.ndarray
    tendons: np.ndarray
    multipliers: np.ndarray
    controller: np.ndarray
    feedback: np.ndarray
    xv: np.ndarray


def kernel_array(a, dtype=float) -> np.ndarray:
    """A C-contiguous, writeable copy-if-needed (one numba type for every table)."""
    return np.require(a, dtype=dtype, requirements=["C", "W", "A"])


def piecewise_linear(times, values) -> PiecewiseLinear:
    """The :class:`PiecewiseLinear` table of ``values (K, ...)`` at ``times (K,)`` (trailing axes flattened)."""
    times = kernel_array(np.asarray(times, dtype=float).reshape(-1))
    values = np.asarray(values, dtype=float)
    values = kernel_array(values.reshape(times.size, int(np.prod(values.shape[1:], dtype=int))))
    if times.size == 0:
        raise ValueError("a piecewise-linear table needs at least one knot")
    if np.any(np.diff(times) <= 0):
        raise ValueError("the knot times must increase strictly")
    return PiecewiseLinear(times, values, kernel_array(np.diff(values, axis=0) / np.diff(times)[:, None]))


def rest_length_table(mode: int, times, values, EA) -> RestLengthTable:
    """A :class:`RestLengthTable` from ``values (K, n_t, w)`` at ``times (K,)`` (slopes computed)."""
    times = kernel_array(np.asarray(times, dtype=float).reshape(-1))
    values = kernel_array(np.asarray(values, dtype=float))
    if values.ndim != 3 or values.shape[0] != times.size:
        raise ValueError(f"rest-length table values must have shape ({times.size}, n_t, w), got {values.shape}")
    if np.any(np.diff(times) <= 0):
        raise ValueError("the knot times must increase strictly")
    slopes = np.diff(values, axis=0) / np.diff(times)[:, None, None]
    return RestLengthTable(int(mode), times, values, kernel_array(slopes), kernel_array(EA))


def constant_rest_length_table(values: np.ndarray) -> RestLengthTable:
    """The table of constant rest lengths ``values (n_t,)`` [m]."""
    values = np.asarray(values, dtype=float).reshape(1, -1, 1)
    return rest_length_table(MODE_INTERPOLATE, np.zeros(1), values, np.ones(values.shape[1]))


def no_table(columns: int = 0) -> PiecewiseLinear:
    """A table of ``columns`` zero signals (zero columns: the signal is absent)."""
    return PiecewiseLinear(np.zeros(1), np.zeros((1, columns)), np.zeros((0, columns)))


def sparse_rows(matrices: np.ndarray) -> SparseRows:
    """The :class:`SparseRows` of ``matrices (S, n_rows, n_cols)`` (their nonzero entries)."""
    S, n_rows = matrices.shape[:2]
    indptr = np.zeros((S, n_rows + 1), dtype=np.int64)
    indices, data, offset = [], [], 0
    for s in range(S):
        rows, cols = np.nonzero(matrices[s])
        indptr[s, 1:] = offset + np.cumsum(np.bincount(rows, minlength=n_rows))
        indptr[s, 0] = offset
        indices.append(cols)
        data.append(matrices[s][rows, cols])
        offset += rows.size
    cat = lambda parts, dtype: kernel_array(np.concatenate(parts) if parts else np.zeros(0), dtype)  # noqa: E731
    return SparseRows(kernel_array(indptr, np.uint64), cat(indices, np.uint64), cat(data, float))


def no_controller(n_t: int) -> ControllerTable:
    """The empty controller (zero-size matrices): the rest lengths are the schedule's."""
    empty, none = sparse_rows(np.zeros((1, 0, 0))), np.zeros((1, 0, 0))
    return ControllerTable(np.zeros(1), empty, empty, none, none, none, none, sparse_rows(np.zeros((1, n_t, 0))),
                           0, MEASURE_POSITIONS, np.zeros((2, 0), dtype=np.int64), no_table(), no_table())


# -- time tables -------------------------------------------------------------------------------


@numba.njit(**HOT)
def segment(times, t):
    """``(k, tau, moving)``: the segment k of ``times`` containing t, the time tau [s] into it, and whether t is inside.

    Outside the knots (and for a single knot) ``moving`` is False and k is the knot
    held: 0 before the first, ``K - 1`` from the last on.
    """
    K = times.size
    if K == 1 or t >= times[K - 1]:
        return K - 1, 0.0, False
    if t < times[0]:
        return 0, 0.0, False
    lo, hi = 0, K - 1  # bisect_right: times[lo] <= t < times[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if times[mid] <= t:
            lo = mid
        else:
            hi = mid
    return lo, t - times[lo], True


@numba.njit(**HOT)
def piecewise_linear_into(times, values, slopes, t, out, row):
    """Value and rate of a :class:`PiecewiseLinear` table at time t [s] into ``out[row]`` and ``out[row + 1]``."""
    k, tau, moving = segment(times, t)
    for j in range(values.shape[1]):
        if moving:
            out[row, j] = values[k, j] + tau * slopes[k, j]
            out[row + 1, j] = slopes[k, j]
        else:
            out[row, j] = values[k, j]
            out[row + 1, j] = 0.0


@numba.njit(cache=True)
def piecewise_linear_batch(times, values, slopes, ts):
    """Values and rates of a table at the times ``ts (N,)``: two arrays (N, n)."""
    n = values.shape[1]
    out = np.empty((ts.size, n))
    rate = np.empty((ts.size, n))
    scratch = np.empty((2, n))
    for s in range(ts.size):
        piecewise_linear_into(times, values, slopes, ts[s], scratch, 0)
        for j in range(n):
            out[s, j] = scratch[0, j]
            rate[s, j] = scratch[1, j]
    return out, rate


@numba.njit(**HOT)
def rest_lengths_into(table, t, out):
    """Rest lengths L_t0 [m] into ``out[0]`` and rates [m/s] into ``out[1]`` (n_t each), of a :class:`RestLengthTable` at t [s].

    Mode :data:`MODE_EQ_3_21` (Section 5.2.2): the tendon vectors d (p_ref is linear in t
    on a segment, so is d) and the forces F_t are interpolated and
    ``L_t0 = |d| / (1 + F_t / (E A_t))`` (Eq. 3.21), with the time derivative
    ``L_t0' = (d . d' / |d|) / den - |d| (F_t' / E A_t) / den^2``, ``den = 1 + F_t / (E A_t)``.
    """
    k, tau, moving = segment(table.times, t)
    values, slopes, EA = table.values, table.slopes, table.EA
    n_t = EA.size
    if table.mode == MODE_INTERPOLATE:
        for i in range(n_t):
            if moving:
                out[0, i] = values[k, i, 0] + tau * slopes[k, i, 0]
                out[1, i] = slopes[k, i, 0]
            else:
                out[0, i] = values[k, i, 0]
                out[1, i] = 0.0
        return
    dim = values.shape[2] - 1
    for i in range(n_t):
        dd = 0.0
        d_ddot = 0.0
        for r in range(dim):
            if moving:
                rate = slopes[k, i, r]
                d = values[k, i, r] + tau * rate
            else:
                rate = 0.0
                d = values[k, i, r]
            dd += d * d
            d_ddot += d * rate
        L = np.sqrt(dd)
        if moving:
            F = values[k, i, dim] + tau * slopes[k, i, dim]
            F_dot = slopes[k, i, dim]
        else:
            F = values[k, i, dim]
            F_dot = 0.0
        den = 1.0 + F / EA[i]
        out[0, i] = L / den
        out[1, i] = (d_ddot / L) / den - L * (F_dot / EA[i]) / den**2


@numba.njit(cache=True)
def rest_lengths_batch(table, ts):
    """:func:`rest_lengths_into` at the times ``ts (N,)``: L_t0 and L_t0', each (N, n_t)."""
    n_t = table.EA.size
    L0 = np.empty((ts.size, n_t))
    L0_dot = np.empty((ts.size, n_t))
    scratch = np.empty((2, n_t))
    for s in range(ts.size):
        rest_lengths_into(table, ts[s], scratch)
        for i in range(n_t):
            L0[s, i] = scratch[0, i]
            L0_dot[s, i] = scratch[1, i]
    return L0, L0_dot


@numba.njit(**HOT)
def controller_segment(switch_times, t):
    """Index of the controller segment in force at time t [s] (right-continuous; 0 before the first switch)."""
    s = 0
    for k in range(switch_times.size):
        if switch_times[k] <= t:
            s = k
    return s


# -- scratch space -----------------------------------------------------------------------------------


@numba.njit(cache=True)
def workspace(m, n_z, n_y, n_u):
    """A :class:`Workspace` for the model ``m``, ``n_z`` integrated states, ``n_y`` controller inputs and ``n_u`` outputs."""
    n_p = m.nodal.shape[1]
    n_e = m.elements.shape[0]
    n_c = n_z - 2 * m.free_index.size
    return Workspace(
        np.zeros(n_z), np.zeros(n_c), np.zeros((6, n_p)), np.zeros((2, n_e, m.dim)), np.zeros((2, n_e)),
        np.zeros((5, m.n_t)), np.zeros(m.bars.shape[0]), np.zeros((7, n_y)), np.zeros((2, n_u)), np.zeros(n_c + 2 * n_u),
    )


@numba.njit(cache=True)
def problem_workspace(prob, n_z):
    """A :class:`Workspace` for the :class:`Problem` ``prob`` with ``n_z`` integrated states."""
    return workspace(prob.model, n_z, prob.controller.outputs.shape[1], prob.controller.n_u)


@numba.njit(cache=True)
def model_workspace(m):
    """A :class:`Workspace` for the model alone (states [q, q'], no controller)."""
    n_q = m.free_index.size
    return workspace(m, 2 * n_q, 0 * n_q, 0 * n_q)  # sizes computed, not literal: one compiled version of workspace


@numba.njit(**HOT)
def _load_state(ws, q, qd):
    """``ws.x = [q, q']`` (for the per-sample functions, which take q and q' apart)."""
    n_q = q.size
    for k in range(n_q):
        ws.x[k] = q[k]
        ws.x[n_q + k] = qd[k]


# -- element kinematics and the force law ---------------------------------------------------------


@numba.njit(**HOT)
def element_kinematics_into(m, x, ws):
    """Nodal coordinates and element kinematics at the state ``x = [q, q', ...]`` into the workspace.

    ``p`` and ``p'`` (n_p,) into ``ws.nodal[0:2]``, from q, q' (fixed entries from the
    file, at rest); element vectors ``t = C p`` (Eq. 2.3, ``t = p_end - p_start``, tendons
    first) and rates ``t'`` into ``ws.vectors`` (2, n_e, dim); lengths L and rates
    ``L' = t . t' / L`` into ``ws.lengths`` (2, n_e).
    """
    nodal, vectors, lengths = ws.nodal, ws.vectors, ws.lengths
    free_index, fixed = m.free_index, m.nodal
    n_q = free_index.size
    for k in range(nodal.shape[1]):
        nodal[0, k] = fixed[0, k]
        nodal[1, k] = 0.0
    for k in range(n_q):
        nodal[0, free_index[k]] = x[k]
        nodal[1, free_index[k]] = x[n_q + k]
    dim = m.dim
    elements = m.elements
    for e in range(elements.shape[0]):
        a = elements[e, 0] * dim
        b = elements[e, 1] * dim
        tt = 0.0
        ttd = 0.0
        for r in range(dim):
            d = nodal[0, b + r] - nodal[0, a + r]
            v = nodal[1, b + r] - nodal[1, a + r]
            vectors[0, e, r] = d
            vectors[1, e, r] = v
            tt += d * d
            ttd += d * v
        length = np.sqrt(tt)
        lengths[0, e] = length
        lengths[1, e] = ttd / length


@numba.njit(cache=True)
def element_kinematics_batch(m, Q, QD):
    """:func:`element_kinematics_into` for states ``Q``, ``QD`` (N, n_q): t, t' (N, n_e, dim), L, L' (N, n_e)."""
    n_e = m.elements.shape[0]
    N = Q.shape[0]
    ws = model_workspace(m)
    t = np.empty((N, n_e, m.dim))
    t_dot = np.empty((N, n_e, m.dim))
    L = np.empty((N, n_e))
    L_dot = np.empty((N, n_e))
    for s in range(N):
        _load_state(ws, Q[s], QD[s])
        element_kinematics_into(m, ws.x, ws)
        for e in range(n_e):
            for r in range(m.dim):
                t[s, e, r] = ws.vectors[0, e, r]
                t_dot[s, e, r] = ws.vectors[1, e, r]
            L[s, e] = ws.lengths[0, e]
            L_dot[s, e] = ws.lengths[1, e]
    return t, t_dot, L, L_dot


@numba.njit(**HOT)
def tendon_force(L, L_dot, L0, L0_dot, EA, damping, branch):
    """The tendon force [N] of Eq. (2.15) with the clamp of :meth:`tenscli.dynamics.DynamicModel.tendon_forces`.

    ``branch`` :data:`PHYSICAL` (< 0): the physical law ``max(0, E A e / L0 + d e')`` where
    ``e = L - L0 > 0``, else 0. ``branch`` 1 or 0: that smooth branch,
    ``(E A e / L0 + d e') * branch`` (the integrator's law between transitions).
    """
    law = EA / L0 * (L - L0) + damping * (L_dot - L0_dot)
    if branch < 0.0:
        if L > L0:
            return max(law, 0.0)
        return 0.0
    return law * branch


@numba.njit(**HOT)
def switching_function(L, L_dot, L0, L0_dot, EA, damping):
    """``s = min(k e, k e + d e')`` [N], ``k = E A / L0``: a tendon pulls exactly where s > 0."""
    elastic = EA / L0 * (L - L0)
    return min(elastic, elastic + damping * (L_dot - L0_dot))


@numba.njit(cache=True)
def tendon_law_batch(L, L_dot, L0, L0_dot, tendons, branch):
    """:func:`tendon_force` elementwise on (N, n_t) arrays (``tendons`` (2, n_t): E A and d_damp)."""
    N, n_t = L.shape
    F = np.empty((N, n_t))
    for s in range(N):
        for i in range(n_t):
            F[s, i] = tendon_force(L[s, i], L_dot[s, i], L0[s, i], L0_dot[s, i], tendons[0, i], tendons[1, i], branch[s, i])
    return F


@numba.njit(cache=True)
def switching_batch(L, L_dot, L0, L0_dot, tendons):
    """:func:`switching_function` elementwise on (N, n_t) arrays (``tendons`` (2, n_t): E A and d_damp)."""
    N, n_t = L.shape
    g = np.empty((N, n_t))
    for s in range(N):
        for i in range(n_t):
            g[s, i] = switching_function(L[s, i], L_dot[s, i], L0[s, i], L0_dot[s, i], tendons[0, i], tendons[1, i])
    return g


@numba.njit(cache=True)
def switching_functions_batch(m, Q, QD, L0, L0_dot):
    """:func:`switching_function` of every tendon at states (N, n_q) with rest lengths and rates (N, n_t)."""
    N = Q.shape[0]
    n_t = m.n_t
    ws = model_workspace(m)
    g = np.empty((N, n_t))
    for s in range(N):
        _load_state(ws, Q[s], QD[s])
        element_kinematics_into(m, ws.x, ws)
        for i in range(n_t):
            g[s, i] = switching_function(ws.lengths[0, i], ws.lengths[1, i], L0[s, i], L0_dot[s, i],
                                         m.tendons[0, i], m.tendons[1, i])
    return g


@numba.njit(**HOT)
def tendon_forces_into(m, branch, ws):
    """Tendon forces F_t [N] (:func:`tendon_force`) into ``ws.tendons[2]``, and ``f += -C_t^T F_t`` (Eq. 2.14) on ``ws.nodal[2]``.

    From the element kinematics in ``ws`` and the rest lengths and rates in ``ws.tendons[0:2]``.
    """
    dim = m.dim
    elements, props = m.elements, m.tendons
    vectors, lengths, tendons, nodal = ws.vectors, ws.lengths, ws.tendons, ws.nodal
    for i in range(m.n_t):
        F = tendon_force(lengths[0, i], lengths[1, i], tendons[0, i], tendons[1, i], props[0, i], props[1, i], branch[i])
        tendons[2, i] = F
        a = elements[i, 0] * dim
        b = elements[i, 1] * dim
        scale = F / lengths[0, i]
        for r in range(dim):
            u = scale * vectors[0, i, r]
            nodal[2, a + r] += u
            nodal[2, b + r] -= u


@numba.njit(cache=True)
def tendon_terms_batch(m, Q, QD, L0, L0_dot, branch):
    """Tendon forces F_t (N, n_t) [N] and their generalised force ``-C_t^T F_t`` on q (N, n_q) [N]."""
    N = Q.shape[0]
    ws = model_workspace(m)
    F_t = np.empty((N, m.n_t))
    f_q = np.empty((N, m.free_index.size))
    for s in range(N):
        _load_state(ws, Q[s], QD[s])
        element_kinematics_into(m, ws.x, ws)
        for k in range(ws.nodal.shape[1]):
            ws.nodal[2, k] = 0.0
        for i in range(m.n_t):
            ws.tendons[0, i] = L0[s, i]
            ws.tendons[1, i] = L0_dot[s, i]
        tendon_forces_into(m, branch[s], ws)
        for i in range(m.n_t):
            F_t[s, i] = ws.tendons[2, i]
        for k in range(m.free_index.size):
            f_q[s, k] = ws.nodal[2, m.free_index[k]]
    return F_t, f_q


# -- accelerations -----------------------------------------------------------------------------------


@numba.njit(**HOT)
def accelerations_into(m, x, branch, loads, load_row, out, offset, ws):
    """Solve the KKT system of the bar constraints at the state ``x = [q, q', ...]``; 0, or 1 if a bar's ``G M^-1 G^T`` is 0.

    The rest lengths and rates are ``ws.tendons[0:2]``. The generalised force is
    ``f = -C_t^T F_t + w`` (Eq. 2.14, w = ``loads[load_row]`` (n_p,) [N]) plus the half bar
    weights, with the tendon forces of :func:`tendon_force` (``branch`` per tendon). With
    the bar constraint ``c_b = (|d_b|^2 - L_b^2)/2``, ``G_b = d c_b / dq`` and the
    Baumgarte right-hand side ``gamma_b = -|d_b'|^2 - 2 w_B c_b' - w_B^2 c_b``::

        lam_b = (G_b M^-1 f - gamma_b) / (G_b M^-1 G_b^T),   q'' = M^-1 (f - G^T lam)

    which is the Schur-complement solution of the KKT system: a bar's free coordinates
    belong to no other bar (Class 1), so M is block diagonal per bar and ``G M^-1 G^T``
    diagonal. In p, ``G_b`` is ``-d_b`` at the bar's start node and ``+d_b`` at its end
    node, and ``M^-1`` is the block inverse of ``m.bars`` (zero on fixed entries). Writes
    q'' (n_q,) [m/s^2] into ``out[offset:]``, the multipliers (n_b,) [N/m] into
    ``ws.multipliers`` and F_t (n_t,) [N] into ``ws.tendons[2]``.
    """
    dim = m.dim
    n_t = m.n_t
    element_kinematics_into(m, x, ws)
    nodal, vectors, lengths, multipliers = ws.nodal, ws.vectors, ws.lengths, ws.multipliers
    fixed = m.nodal
    for k in range(nodal.shape[1]):
        nodal[2, k] = fixed[1, k] + loads[load_row, k]  # f: half bar weights + w
        nodal[3, k] = 0.0
    tendon_forces_into(m, branch, ws)
    elements, bars = m.elements, m.bars
    w = m.baumgarte
    status = 0
    for b in range(bars.shape[0]):
        e = n_t + b
        i = elements[e, 0] * dim
        j = elements[e, 1] * dim
        d_dot_sq = 0.0
        for r in range(dim):
            d_dot_sq += vectors[1, e, r] * vectors[1, e, r]
        Lb0 = bars[b, 0]
        L = lengths[0, e]
        constraint = 0.5 * (L * L - Lb0 * Lb0)
        constraint_rate = L * lengths[1, e]
        gamma = -d_dot_sq - (2.0 * w) * constraint_rate - (w * w) * constraint
        numerator = 0.0  # G_b M^-1 f
        schur = 0.0  # G_b M^-1 G_b^T
        for r in range(dim):
            mii, mij, mjj = bars[b, 1 + 3 * r], bars[b, 2 + 3 * r], bars[b, 3 + 3 * r]
            d = vectors[0, e, r]
            fi, fj = nodal[2, i + r], nodal[2, j + r]
            numerator += d * ((mij * fi + mjj * fj) - (mii * fi + mij * fj))
            schur += d * ((mjj - mij) * d - (mij - mii) * d)
        if schur > 0.0:
            lam = (numerator - gamma) / schur
        else:
            status = 1
            lam = 0.0
        multipliers[b] = lam
        for r in range(dim):
            mii, mij, mjj = bars[b, 1 + 3 * r], bars[b, 2 + 3 * r], bars[b, 3 + 3 * r]
            d = vectors[0, e, r]
            fi, fj = nodal[2, i + r], nodal[2, j + r]
            nodal[3, i + r] = (mii * fi + mij * fj) - lam * ((mij - mii) * d)
            nodal[3, j + r] = (mij * fi + mjj * fj) - lam * ((mjj - mij) * d)
    free_index = m.free_index
    for k in range(free_index.size):
        out[offset + k] = nodal[3, free_index[k]]
    return status


@numba.njit(cache=True)
def accelerations(m, q, qd, L0, L0_dot, branch, loads):
    """:func:`accelerations_into` with new arrays, loads w (n_p,): ``(qdd, multipliers, F_t, status)``."""
    ws = model_workspace(m)
    _load_state(ws, q, qd)
    for i in range(m.n_t):
        ws.tendons[0, i] = L0[i]
        ws.tendons[1, i] = L0_dot[i]
    qdd = np.empty(m.free_index.size)
    status = accelerations_into(m, ws.x, branch, loads.reshape((1, loads.size)), 0, qdd, 0, ws)
    return qdd, ws.multipliers.copy(), ws.tendons[2].copy(), status


# -- the closed loop ------------------------------------------------------------------------------------


@numba.njit(**HOT)
def commanded_rest_lengths_into(prob, seg, t, z, ws, state_rates):
    """The state ``x = z + x_ref`` into ``ws.x``, the commanded rest lengths and rates into ``ws.tendons[0:2]``.

    ``L_t0 = L_t0,ff(t) + d(t) + P u`` with ``u = C_c x_c + D_c e`` and
    ``x_c' = A_c x_c + B_c e``, ``e = y + n(t) - r(t)``; y the coordinates
    ``controller.outputs`` of p, d(t) the rest-length disturbance of the problem; the
    rate ``L_t0' = L_t0,ff' + d' + P u'``. ``seg`` is the controller segment. With
    ``state_rates`` x_c' goes into ``ws.xc_dot`` (the right-hand side needs it; the
    switching functions only u and u'). Without a controller (zero sizes) or
    disturbance (zero columns) those terms vanish.
    """
    x, x_ref = ws.x, prob.x_ref
    for k in range(z.size):
        x[k] = z[k] + x_ref[k]
    tendons = ws.tendons
    rest_lengths_into(prob.schedule, t, tendons)
    d = prob.disturbance
    if d.values.shape[1] > 0:
        piecewise_linear_into(d.times, d.values, d.slopes, t, tendons, 3)
        for i in range(tendons.shape[1]):
            tendons[0, i] += tendons[3, i]
            tendons[1, i] += tendons[4, i]
    if prob.controller.outputs.shape[1] > 0:
        _controller_into(prob.model, prob.controller, seg, t, ws, state_rates)


@numba.njit(cache=True, _nrt=False, fastmath={"reassoc", "contract"})
def _dot(a, b):
    """``sum a_j b_j`` of two equal-length vectors, vectorised (reassociated: the same from run to run,
    not bit-equal to a left-to-right sum)."""
    acc = 0.0
    for j in range(a.size):
        acc += a[j] * b[j]
    return acc


@numba.njit(cache=True, _nrt=False, fastmath={"reassoc", "contract"})
def _rows_dot_into(M, x, out):
    """``out = M x`` for ``M (n_rows, n)``, four rows per pass over x (each x_j loaded once for four
    products; reassociated like :func:`_dot`)."""
    n_rows, n = M.shape
    a = 0
    while a + 4 <= n_rows:
        acc0 = 0.0
        acc1 = 0.0
        acc2 = 0.0
        acc3 = 0.0
        for j in range(n):
            xj = x[j]
            acc0 += M[a, j] * xj
            acc1 += M[a + 1, j] * xj
            acc2 += M[a + 2, j] * xj
            acc3 += M[a + 3, j] * xj
        out[a] = acc0
        out[a + 1] = acc1
        out[a + 2] = acc2
        out[a + 3] = acc3
        a += 4
    while a < n_rows:
        out[a] = _dot(M[a], x)
        a += 1


@numba.njit(**HOT)
def _vector_lengths_into(table, dim, t, out):
    """Lengths |d| and rates d . d' / |d| of the linearly interpolated vectors d (``dim`` columns each) into ``out[0:2]``."""
    k, tau, moving = segment(table.times, t)
    values, slopes = table.values, table.slopes
    for j in range(values.shape[1] // dim):
        dd = 0.0
        d_rate = 0.0
        for r in range(dim):
            col = j * dim + r
            rate = slopes[k, col] if moving else 0.0
            d = values[k, col] + tau * rate
            dd += d * d
            d_rate += d * rate
        L = np.sqrt(dd)
        out[0, j] = L
        out[1, j] = d_rate / L


@numba.njit(**HOT)
def _controller_into(m, controller, seg, t, ws, state_rates):
    """The controller terms of :func:`commanded_rest_lengths_into`: ``P u``, ``P u'`` added to ``ws.tendons[0:2]``.

    In the observer split of :class:`ControllerTable`, O(nnz + n_c (2 n_u + n_y)) per call
    instead of n_c^2; u and u' are the same expressions with and without ``state_rates``.
    """
    x, xc_dot, tendons, c, fb, xv = ws.x, ws.xc_dot, ws.tendons, ws.controller, ws.feedback, ws.xv
    n_q = m.free_index.size
    outputs = controller.outputs
    n_y, n_c, n_u = outputs.shape[1], xc_dot.size, controller.n_u
    ref, noise = controller.reference, controller.noise
    if controller.measure == MEASURE_TENDON_LENGTHS:  # c: r, r', e, e', w, n, n'
        _vector_lengths_into(ref, m.dim, t, c)
    else:
        piecewise_linear_into(ref.times, ref.values, ref.slopes, t, c, 0)
    if noise.values.shape[1] > 0:
        piecewise_linear_into(noise.times, noise.values, noise.slopes, t, c, 5)
        for j in range(n_y):
            c[0, j] -= c[5, j]
            c[1, j] -= c[6, j]
    if controller.measure == MEASURE_TENDON_LENGTHS:
        element_kinematics_into(m, x, ws)  # L, L' of every element into ws.lengths
        lengths = ws.lengths
        for j in range(n_y):
            i = outputs[0, j]
            c[2, j] = lengths[0, i] - c[0, j]
            c[3, j] = lengths[1, i] - c[1, j]
    else:
        fixed = m.nodal
        for j in range(n_y):  # y: a free coordinate (its q index in outputs[1]) or a fixed one
            k = outputs[1, j]
            if k >= 0:
                c[2, j] = x[k] - c[0, j]
                c[3, j] = x[n_q + k] - c[1, j]
            else:
                c[2, j] = fixed[0, outputs[0, j]] - c[0, j]
                c[3, j] = -c[1, j]
    for j in range(n_c):
        xv[j] = x[2 * n_q + j]
    xc = xv[:n_c]
    _rows_dot_into(controller.CCA[seg], xc, xv[n_c:])  # v = C_c x_c, then C_c A_c x_c
    D, CB = controller.D[seg], controller.CB[seg]
    for a in range(n_u):  # u = v + D_c e, u' = C_c A_c x_c + C_c B_c e + D_c e'
        fb[0, a] = xv[n_c + a] + _dot(D[a], c[2])
        fb[1, a] = xv[n_c + n_u + a] + _dot(CB[a], c[2]) + _dot(D[a], c[3])
    if state_rates:
        Co = controller.C_o
        ptr, idx, dat = Co.indptr[seg], Co.indices, Co.data
        for r in range(n_y):  # w = C_o x_c + e
            acc = c[2, r]
            for k in range(ptr[r], ptr[r + 1]):
                acc += dat[k] * xv[idx[k]]
            c[4, r] = acc
        M = controller.M
        ptr, idx, dat = M.indptr[seg], M.indices, M.data
        for i in range(n_c):  # x_c' = [A_o, B_o] [x_c, v] + B_c w
            acc = 0.0
            for k in range(ptr[i], ptr[i + 1]):
                acc += dat[k] * xv[idx[k]]
            xc_dot[i] = acc
        Bt = controller.Bt[seg]
        for j in range(n_y):
            w = c[4, j]
            for i in range(n_c):
                xc_dot[i] += Bt[j, i] * w
    P = controller.P
    ptr, idx, dat = P.indptr[0], P.indices, P.data
    for i in range(tendons.shape[1]):  # L_t0 += P u, L_t0' += P u'
        for k in range(ptr[i], ptr[i + 1]):
            tendons[0, i] += dat[k] * fb[0, idx[k]]
            tendons[1, i] += dat[k] * fb[1, idx[k]]


@numba.njit(cache=True)
def commanded_rest_lengths_batch(prob, ts, X):
    """:func:`commanded_rest_lengths_into` at samples: times ``ts (N,)``, states ``X (N, 2 n_q + n_c)`` (x, not z).

    Returns L_t0, L_t0' (N, n_t); the controller segment of each sample by
    :func:`controller_segment`.
    """
    m = prob.model
    n_t = m.n_t
    n_z = X.shape[1]
    ws = problem_workspace(prob, n_z)
    L0 = np.empty((ts.size, n_t))
    L0_dot = np.empty((ts.size, n_t))
    z = np.empty(n_z)
    for s in range(ts.size):
        seg = controller_segment(prob.controller.switch_times, ts[s])
        for k in range(n_z):
            z[k] = X[s, k] - prob.x_ref[k]
        commanded_rest_lengths_into(prob, seg, ts[s], z, ws, False)
        for i in range(n_t):
            L0[s, i] = ws.tendons[0, i]
            L0_dot[s, i] = ws.tendons[1, i]
    return L0, L0_dot


@numba.njit(**HOT)
def closed_loop_rhs(prob, seg, t, z, branch, out, ws):
    """``z' = [q', q'', x_c']`` at time t [s] into ``out``; returns the status of :func:`accelerations_into`.

    ``seg`` is the controller segment, ``branch (n_t,)`` the tendon branches, ``ws`` a :class:`Workspace`.
    """
    m = prob.model
    n_q = m.free_index.size
    commanded_rest_lengths_into(prob, seg, t, z, ws, True)
    x = ws.x
    for k in range(n_q):
        out[k] = x[n_q + k]
    for k in range(ws.xc_dot.size):
        out[2 * n_q + k] = ws.xc_dot[k]
    W = prob.loads
    if W.times.size == 1:  # constant loads: the table's one row
        loads, row = W.values, 0
    else:
        piecewise_linear_into(W.times, W.values, W.slopes, t, ws.nodal, 4)
        loads, row = ws.nodal, 4
    return accelerations_into(m, x, branch, loads, row, out, n_q, ws)


@numba.njit(**HOT)
def switching_at(prob, seg, t, z, sign, margin, out, ws):
    """``g_i = sign_i s_i + margin_i`` (n_t,) at time t and integrator state z (see :class:`tenscli.dynamics._Switches`)."""
    m = prob.model
    commanded_rest_lengths_into(prob, seg, t, z, ws, False)
    element_kinematics_into(m, ws.x, ws)
    lengths, tendons, props = ws.lengths, ws.tendons, m.tendons
    for i in range(m.n_t):
        s = switching_function(lengths[0, i], lengths[1, i], tendons[0, i], tendons[1, i], props[0, i], props[1, i])
        out[i] = sign[i] * s + margin[i]
