"""tenscli benchmarks: wall times against stated targets, printed in one run.

Run with ``make bench``. Nothing is asserted: the figures are for the README
and the developers' notes. Each figure is the median of several runs after a
warm-up (the count is printed), on whatever machine runs it (the machine line
says which).

Figures and targets (from the issues):
* ``tenscli --help`` start-up: under 0.3 s (heavy imports are lazy);
* statics of thesis2d and of the larger 3-D structure (library call, warm;
  and a ``tenscli statics`` process, cold);
* the 53-point thesis plan step by step: under 5 s; the same plan with the
  whole-trajectory optimisation; the 3-D tower bending plan, with time per step.
* BLAS threads: the thesis plan with two BLAS threads against one, as a ratio
  (why stages run single-threaded, see tenscli/blas.py).
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STRUCTURES = ROOT / "structures"


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {cpu}, Python {platform.python_version()}"


def timed(fn, repeat: int) -> float:
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def process(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "tenscli", *args], check=True, capture_output=True)


def main() -> None:
    from threadpoolctl import threadpool_limits

    from tenscli.model.load import load_plan, load_structure
    from tenscli.model.structure import Structure
    from tenscli.plan.problem import PlanContext
    from tenscli.plan.solve import plan_steps
    from tenscli.plan.stage import run_plan
    from tenscli.statics import analyse_statics

    print(f"machine: {machine()}")
    print(f"{'benchmark':<52} {'runs':>4} {'median':>10} {'target':>9} {'ratio':>6}")

    def row(name: str, runs: int, seconds: float, target: float | None = None, note: str = "") -> None:
        ratio = f"{seconds / target:6.2f}" if target else f"{'':>6}"
        tgt = f"{target:8.2f}s" if target else f"{'-':>9}"
        print(f"{name:<52} {runs:>4} {seconds:9.4f}s {tgt} {ratio}  {note}")

    process("--help")  # warm the file cache
    row("tenscli --help (process)", 10, timed(lambda: process("--help"), 10), 0.3)
    for name in ("thesis2d", "tower3d"):
        path = STRUCTURES / f"{name}.yaml"
        structure = Structure.from_spec(load_structure(path).spec)
        analyse_statics(structure)  # warm-up
        row(f"statics {name}: analyse_statics (warm)", 10, timed(lambda: analyse_statics(structure), 10))
        row(f"statics {name}: tenscli statics (process)", 3, timed(lambda: process("statics", str(path), "-q"), 3))

    thesis = Structure.from_spec(load_structure(STRUCTURES / "thesis2d.yaml").spec)
    steps = timed(lambda: run_plan(thesis, thesis.spec.plan, whole_trajectory=False), 3)
    row("plan thesis2d, 53 points, step by step", 3, steps, 5.0, f"{steps / 52 * 1e3:.0f} ms/step")
    row("plan thesis2d, 53 points, + whole trajectory", 1, timed(lambda: run_plan(thesis, thesis.spec.plan, whole_trajectory=True), 1))

    def threaded(n):
        with threadpool_limits(limits=n, user_api="blas"):
            return plan_steps(PlanContext(thesis, thesis.spec.plan))

    one, two = timed(lambda: threaded(1), 1), timed(lambda: threaded(2), 1)
    row("plan thesis2d, step by step, 2 BLAS threads", 1, two, None, f"{two / one:.1f} x the 1-thread time")

    tower = load_structure(STRUCTURES / "tower3d.yaml").spec
    bend = load_plan(STRUCTURES / "plans" / "tower3d_bend.yaml", tower).plan
    tower_s = Structure.from_spec(tower)
    t = timed(lambda: run_plan(tower_s, bend), 1)
    row("plan tower3d bend, 25 points, step by step", 1, t, None, f"{t / bend.steps * 1e3:.0f} ms/step")
    linearize_figures(thesis, run_plan(thesis, thesis.spec.plan, whole_trajectory=False), row)
    print("ratio = median / target; below 1 meets the target.")


def linearize_figures(thesis, plan_result, row) -> None:
    """Linearising all 53 thesis operating points (library call, warm) with 1 and 2 worker processes; target 2 s."""
    import numpy as np

    from tenscli.linearize import OperatingPoints, linearize_points

    pts = plan_result.points
    points = OperatingPoints(np.array([p.P for p in pts]), np.array([p.statics.tendon_forces for p in pts]),
                             np.array([p.rest_lengths for p in pts]), "plan")
    for workers in (1, 2):
        t = timed(lambda: linearize_points(thesis, points, workers=workers), 3)
        row(f"linearize thesis2d, 53 points, {workers} worker(s)", 3, t, 2.0, f"{t / 53 * 1e3:.1f} ms/point")


if __name__ == "__main__":
    main()
