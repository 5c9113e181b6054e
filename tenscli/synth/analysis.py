"""Closed-loop analysis per operating point (Section 5.3.2, Fig. 5.18, B.1-B.3).

The loop of Fig. 5.17 around the linear model: plant ``G`` (rest lengths -> p_cont) and
controller ``K``. For the one_dof controller ``u = K (p_ref - p)``; for two_dof the
feedback part is the block of K on the measurement, ``u = K_m p + ...``. Reported:
closed-loop poles with natural frequencies and damping ratios, the H2 norm of the
weighted loop, and on a frequency grid the output sensitivity ``S = (I + G K)^-1``,
``T = I - S``, the process sensitivity ``P S = S G`` (input disturbance -> output),
the singular values of T, and the open-loop and controller magnitudes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tenscli.linearize import Modes
from tenscli.synth.h2 import Controller


@dataclass(frozen=True)
class FrequencyResponses:
    """Magnitudes on ``frequencies`` (n_f,) [Hz]: S, T (n_f, n_r, n_r), PS (n_f, n_r, n_u),
    singular values of T (n_f, n_r), plant G and controller K (n_f, n_r, n_u) / (n_f, n_u, n_r)."""

    frequencies: np.ndarray
    S: np.ndarray
    T: np.ndarray
    PS: np.ndarray
    T_singular_values: np.ndarray
    G: np.ndarray
    K: np.ndarray


def feedback_part(K: Controller, measurement: slice) -> Controller:
    """The controller from the measurement alone, as ``u = K_fb (-m)`` (negative feedback).

    one_dof: K acts on ``r - m``; two_dof: on ``[r_f; r2_f; m]``, so its measurement
    block enters with the opposite sign.
    """
    B, D = K.B[:, measurement], K.D[:, measurement]
    return Controller(K.A, B, K.C, D)


def closed_loop(A, B, C_m, K: Controller, sign: float = -1.0) -> np.ndarray:
    """A of the loop plant (A, B, C_m) with ``u = sign * K(m)`` (sign -1: ``u = K(r - m)`` at r = 0)."""
    Dk = sign * K.D
    return np.block([[A + B @ Dk @ C_m, B @ K.C], [sign * K.B @ C_m, K.A]])


def min_damping_below(md: Modes, f_max: float) -> float:
    """The smallest damping ratio of the modes below ``f_max`` [Hz] (1 if there are none)."""
    low = md.frequencies < f_max
    return float(md.damping_ratios[low].min()) if np.any(low) else 1.0


def _response(A, B, C, D, s):
    """C (sI - A)^-1 B + D at the complex frequencies s (n_f,), via one Hessenberg reduction."""
    import scipy.linalg

    H, Q = scipy.linalg.hessenberg(A, calc_q=True)
    Bh, Ch = Q.T @ B, C @ Q
    out = np.empty((s.size, C.shape[0], B.shape[1]), dtype=complex)
    eye = np.eye(A.shape[0])
    for i, si in enumerate(s):
        out[i] = Ch @ np.linalg.solve(si * eye - H, Bh) + D
    return out


def frequency_responses(A, B, C_m, K: Controller, frequencies: np.ndarray, sign: float = -1.0) -> FrequencyResponses:
    """S, T, PS, singular values of T, |G| and |K| on a grid [Hz] (Fig. 5.18, B.1, B.2)."""
    s = 2j * np.pi * frequencies
    G = _response(A, B, C_m, np.zeros((C_m.shape[0], B.shape[1])), s)
    Kf = -sign * _response(K.A, K.B, K.C, K.D, s)  # u = Kf (r - m)
    n_r = C_m.shape[0]
    eye = np.eye(n_r)
    S = np.linalg.inv(eye + G @ Kf)
    T = eye - S
    PS = S @ G
    sv = np.linalg.svd(T, compute_uv=False)
    return FrequencyResponses(frequencies, np.abs(S), np.abs(T), np.abs(PS), sv, np.abs(G), np.abs(Kf))
