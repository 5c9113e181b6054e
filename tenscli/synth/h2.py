"""H2-optimal output feedback by two Riccati equations (Section 4.2.2, 5.3), and order reduction.

For the augmented plant with D11 = 0, D12 of full column rank and D21 of full row
rank, the H2-optimal controller (for D22 = 0) is the observer-based one

    x_c' = (A + B2 F + L C2) x_c - L y,   u = F x_c,
    F = -(D12^T D12)^-1 (B2^T X + D12^T C1),   L = -(Y C2^T + B1 D21^T)(D21 D21^T)^-1,

with X, Y the stabilising solutions of the control and filter Riccati
equations (SLICOT SB02MD through python-control's ``care``, a Schur method on
the Hamiltonian, after the cross terms are eliminated; faster than scipy's
generalised-eigenvalue solver, same solution to 1e-9). A direct term D22 (a reduced plant's) is shifted out of the loop: the controller above,
designed for ``y - D22 u``, becomes ``x_c' = (A + B2 F + L C2 + L D22 F) x_c - L y``. Its
state is an estimate of the augmented plant's state -- the minimal coordinates
of the linear model and the filter states -- which are the same at every
operating point, so a controller's state keeps its meaning when the simulation
switches to the next point's controller. The tests check it against
python-control's ``h2syn`` (SLICOT SB10HD).

The plant is solved in scaled states ``x = T x_s`` (``T`` diagonal, the same at
every point: see :func:`state_scaling`), since its states span m to m/s and
30 Hz to kHz; the controller is returned in those scaled states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tenscli.errors import InfeasibleError
from tenscli.synth.plant import AugmentedPlant


@dataclass(frozen=True)
class Controller:
    """``x_c' = A x_c + B y``, ``u = C x_c + D y`` (n_c states, n_y inputs, n_u outputs).

    ``observer``: for the observer-based H2 controller, the plant model it runs
    ``(A_o, B_o, C_o)`` = the augmented plant's ``A, B2, C2`` in the scaled states, with
    ``A = A_o + B_o C - B C_o`` (``L = -B``, ``F = C``); sparse, so a simulation evaluates
    the controller through them (:class:`tenscli.dynamics.LinearController`). None for a
    reduced controller.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    observer: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def statespace(self, inputs=None, outputs=None):
        import control

        return control.ss(self.A, self.B, self.C, self.D, inputs=inputs, outputs=outputs)


def state_scaling(P: AugmentedPlant) -> np.ndarray:
    """Diagonal scaling T (n,) of the augmented states: positions 1, rates 1 / w_ref, filters 1.

    ``w_ref`` is the geometric mean of the plant's natural frequencies at this point;
    callers pass the scaling of the first operating point to all points so the
    controller states mean the same everywhere.
    """
    from tenscli.synth.reduction import plant_scaling

    plant = P.state_groups["plant"]
    T = np.ones(P.n)
    T[plant] = plant_scaling(P.A[plant, plant])
    return T


def _care(A, B, Q, R, S):
    """Stabilising X of ``A^T X + X A - (X B + S) R^-1 (B^T X + S^T) + Q = 0``.

    The cross term is eliminated, then SLICOT SB02MT (``G = B R^-1 B^T``) and SB02MD
    (Schur method, stable invariant subspace) solve it: the calls and checks of
    python-control's ``care``, without importing python-control (and scipy.signal
    under it) into every synth worker. Where SB02MD finds no solution, or one whose
    closed loop ``A - G X`` is not stable, scipy's balanced generalised-eigenvalue solver
    gets the original equation.
    """
    from slycot import sb02md, sb02mt

    with np.errstate(all="ignore"):  # an overflow is refused just below, not printed
        Ri_St = np.linalg.solve(R, S.T)
        A_s, Q_s = A - B @ Ri_St, Q - S @ Ri_St
    for name, M in (("Q", Q_s), ("R", R)):
        if not (np.all(np.isfinite(M)) and ((M - M.T) < np.finfo(float).eps).all()):
            raise InfeasibleError(f"the H2 Riccati weight {name} is not symmetric and finite: check the synth file's gains")
    if not np.all(np.isfinite(A_s)):
        raise InfeasibleError("the H2 Riccati matrix A - B R^-1 S^T is not finite: check the synth file's gains")
    n, m = A_s.shape[0], B.shape[1]
    G = sb02mt(n, m, np.array(B), np.array(R))[-1]
    try:
        X = sb02md(n, np.array(A_s), G, np.array(Q_s), "C", sort="S")[0]
        stabilising = bool(np.all(np.linalg.eigvals(A_s - G @ X).real < 0))
    except ArithmeticError:
        stabilising = False
    if not stabilising:
        # SB02MD's Schur method works on the unbalanced Hamiltonian; where its norm dwarfs the real parts of
        # the eigenvalues nearest the axis (a large structure's lightly damped modes beside kHz filters) it
        # can count one on the wrong side, or return a solution that does not stabilise. scipy's solver
        # balances the pencil first.
        import scipy.linalg

        X = scipy.linalg.solve_continuous_are(A, B, Q, R, s=S)
    return 0.5 * (X + X.T)


@dataclass(frozen=True)
class H2Solution:
    """The controller and the Riccati data: ``X``, ``Y``, ``F``, ``L``, and the optimal H2 norm."""

    controller: Controller
    X: np.ndarray
    Y: np.ndarray
    F: np.ndarray
    L: np.ndarray
    norm: float


def h2_controller(P: AugmentedPlant, scaling: np.ndarray, *, label: str = "the operating point") -> H2Solution:
    """The H2-optimal controller (module docstring) in the scaled states ``x_s = x / scaling``.

    Its closed-loop H2 norm follows from the Riccati solutions,
    ``||T_zw||^2 = trace(B1^T X B1) + trace(R1 F Y F^T)`` (Zhou, Doyle and Glover,
    Thm. 14.7, with ``R1 = D12^T D12``); the tests check it against a Lyapunov
    solution of the closed loop and against ``h2syn``.
    """
    Ti = 1.0 / scaling
    A = Ti[:, None] * P.A * scaling[None, :]
    B1, B2 = Ti[:, None] * P.B1, Ti[:, None] * P.B2
    C1, C2 = P.C1 * scaling[None, :], P.C2 * scaling[None, :]
    R1, R2 = P.D12.T @ P.D12, P.D21 @ P.D21.T
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # non-finite weights are refused by _care
            weights_x, weights_y = (C1.T @ C1, R1, C1.T @ P.D12), (B1 @ B1.T, R2, B1 @ P.D21.T)
        X = _care(A, B2, *weights_x)
        Y = _care(A.T, C2.T, *weights_y)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
        raise InfeasibleError(f"{label}: the H2 Riccati equations have no stabilising solution ({' '.join(str(exc).split())}); "
                              "check the weighting filters") from None
    F = -np.linalg.solve(R1, B2.T @ X + P.D12.T @ C1)
    L = -np.linalg.solve(R2, (Y @ C2.T + B1 @ P.D21.T).T).T
    norm = float(np.sqrt(max(np.trace(B1.T @ X @ B1) + np.trace(R1 @ F @ Y @ F.T), 0.0)))
    if np.any(P.D22):  # designed for y - D22 u; with u = F x_c the observer sees C2 + D22 F
        C2 = C2 + P.D22 @ F
    K = Controller(A + B2 @ F + L @ C2, -L, F, np.zeros((F.shape[0], C2.shape[0])), observer=(A, B2, C2))
    return H2Solution(K, X, Y, F, L, norm)


def closed_loop_weighted(P: AugmentedPlant, K: Controller, scaling: np.ndarray):
    """The weighted closed loop w -> z (A_cl, B_cl, C_cl) of the plant (unscaled) with K (scaled states)."""
    Ti = 1.0 / scaling
    # controller in the plant's unscaled coordinates: x_c = scaling * x_s
    Ak, Bk, Ck = scaling[:, None] * K.A * Ti[None, :], scaling[:, None] * K.B, K.C * Ti[None, :]
    if np.any(P.D22):  # y = C2 x + D21 w + D22 u
        Ak = Ak + Bk @ P.D22 @ Ck
    A = np.block([[P.A, P.B2 @ Ck], [Bk @ P.C2, Ak]])
    B = np.vstack([P.B1, Bk @ P.D21])
    C = np.hstack([P.C1, P.D12 @ Ck])
    return A, B, C


def h2_norm(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> float:
    """H2 norm of a strictly proper stable system, ``sqrt(trace(C W_c C^T))`` with the controllability Gramian."""
    import scipy.linalg

    A_b, (s, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    B_b, C_b = B / s[:, None], C * s[None, :]
    W = scipy.linalg.solve_continuous_lyapunov(A_b, -B_b @ B_b.T)
    return float(np.sqrt(max(np.trace(C_b @ W @ C_b.T), 0.0)))


def reduce(K: Controller, how: str, order: int | None = None) -> Controller:
    """Order reduction: ``minimal`` (pole-zero cancellation by a minimal realisation, as the thesis)
    or ``balanced`` truncation (``order`` states, default those above 1e-8 of the largest HSV)."""
    if how == "none":
        return K
    if how == "minimal":
        return _minimal(K)
    import control

    sys = K.statespace()
    hsv = control.hsvd(sys)
    keep = order if order is not None else int(np.sum(hsv > 1e-8 * hsv[0]))
    red = control.balred(sys, keep, method="truncate")
    return Controller(np.asarray(red.A), np.asarray(red.B), np.asarray(red.C), np.asarray(red.D))


def _minimal(K: Controller) -> Controller:
    """A minimal realisation: SLICOT TB01PD (default tolerance) as python-control's ``minreal`` calls it."""
    from slycot import tb01pd

    n, m, p = K.A.shape[0], K.B.shape[1], K.C.shape[0]
    if n == 0:
        return K
    B = np.empty((n, max(m, p)))
    B[:, :m] = K.B
    C = np.empty((max(p, m), n))
    C[:p, :] = K.C
    A, B, C, nr = tb01pd(n, m, p, np.array(K.A, dtype=float), B, C, tol=None)
    return Controller(A[:nr, :nr], B[:nr, :m], C[:p, :nr], np.asarray(K.D, dtype=float))
