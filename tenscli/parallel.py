"""Independent operating points through one executor (``--workers N``, processes).

Used by ``linearize`` and ``synth``: each worker process builds its per-run state
once (``initializer(*initargs)``), then maps ``function`` over the tasks in order.
Results are returned in task order and do not depend on the number of workers
(every task is computed the same way in any process).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable, Sequence


def map_points(function: Callable[[Any], Any], tasks: Sequence[Any], *, workers: int,
               initializer: Callable[..., None], initargs: tuple,
               progress: Callable[[int, int], None] | None = None) -> list:
    """``[function(t) for t in tasks]`` in ``workers`` processes (1: in this process), with progress (done, total)."""
    results = []
    if workers <= 1 or len(tasks) <= 1:
        initializer(*initargs)
        iterator = map(function, tasks)
        pool = None
    else:
        pool = ProcessPoolExecutor(max_workers=workers, initializer=initializer, initargs=initargs)
        iterator = pool.map(function, tasks, chunksize=-(-len(tasks) // workers))
    try:
        for result in iterator:
            results.append(result)
            if progress:
                progress(len(results), len(tasks))
    finally:
        if pool is not None:
            pool.shutdown()
    return results
