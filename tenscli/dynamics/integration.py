"""What an integrator of :func:`tenscli.dynamics.simulate` is given: the :class:`Integration` request,
the names of the integrators and the margin of the slack/taut events."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

if TYPE_CHECKING:
    from tenscli.dynamics.inputs import LinearController, NodalLoads, RestLengthSchedule
    from tenscli.dynamics.kernels.tables import PiecewiseLinear
    from tenscli.dynamics.model import DynamicModel

#: The compiled integrator (:mod:`tenscli.dynamics.dop853`), the default of :func:`simulate`.
COMPILED = "DOP853"
#: Prefix of a method run by scipy's ``OdeSolver`` classes, e.g. ``"scipy:DOP853"``, ``"scipy:Radau"``.
SCIPY_PREFIX = "scipy:"
#: Event margin of the switching functions, as a tendon strain (see :class:`tenscli.dynamics.scipy_reference.Switches`).
EVENT_MARGIN_STRAIN = 1e-15


@dataclass(frozen=True)
class Integration:
    """One checked request of :func:`tenscli.dynamics.simulate`, as its integrators read it.

    ``t_samples (n_s,)`` [s] the output times (the first is the start); ``stops`` the
    restart times after it, ending with ``t_end``; ``atol (2 n_q,)`` per state;
    ``scale`` [m] the default position tolerance (a controller's states default to the
    smallest position tolerance, or to it); ``disturbance`` a rest-length table d(t)
    (:func:`~tenscli.dynamics.kernels.tables.no_table` for none). The other fields are
    :func:`~tenscli.dynamics.simulate`'s arguments of the same names (``max_wall_time`` [s]: None, no limit).
    """

    model: DynamicModel
    schedule: RestLengthSchedule
    x0: np.ndarray
    t_samples: np.ndarray
    stops: list[float]
    rtol: float
    atol: np.ndarray
    max_step: float
    subdivisions: int
    max_transitions: int
    step_beta: float
    loads: NodalLoads | None
    controller: LinearController | None
    scale: float
    disturbance: PiecewiseLinear
    progress: Callable[[float], None]
    max_wall_time: float | None = None


def out_of_wall_time(limit: float, t: float, t_end: float) -> str:
    """The message of a run stopped by its wall-time bound ``limit`` [s] at simulated time ``t`` of ``t_end``."""
    return (f"the wall-time limit of {limit:g} s (--max-wall-time) was reached at t = {t:.6g} s of {t_end:g} s; "
            "nothing was written")


def too_many_transitions(max_transitions: int, t: float, tendon: int) -> str:
    """The message of a run stopped after ``max_transitions`` transitions (0-based ``tendon``, the last)."""
    return (f"more than {max_transitions} slack/taut transitions by t = {t:.6g} s "
            f"(last: tendon {tendon + 1}); a tendon is chattering at zero force")
