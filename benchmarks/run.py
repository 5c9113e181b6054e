"""tenscli benchmarks: wall times against stated targets, printed in one run.

Run with ``make bench``. Nothing is asserted: the figures are for the README
and the developers' notes. Each figure is the median of several runs after a
warm-up, on whatever machine runs it (the machine line says which).

Figures:
* ``tenscli --help`` start-up (target: under 0.3 s; heavy imports are lazy);
* statics of thesis2d and of the larger 3-D structure, per call (library,
  warm) and per ``tenscli statics`` process (cold, includes imports).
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
    from tenscli.model.load import load_structure
    from tenscli.model.structure import Structure
    from tenscli.statics import analyse_statics

    print(f"machine: {machine()}")
    print(f"{'benchmark':<44} {'median':>10} {'target':>10} {'ratio':>7}")

    def row(name: str, seconds: float, target: float | None = None) -> None:
        ratio = f"{seconds / target:7.2f}" if target else f"{'':>7}"
        tgt = f"{target:9.3f}s" if target else f"{'-':>10}"
        print(f"{name:<44} {seconds:9.4f}s {tgt} {ratio}")

    process("--help")  # warm the file cache
    row("tenscli --help (process)", timed(lambda: process("--help"), 10), 0.3)
    for name in ("thesis2d", "tower3d"):
        path = STRUCTURES / f"{name}.yaml"
        if not path.exists():
            continue
        structure = Structure.from_spec(load_structure(path).spec)
        analyse_statics(structure)  # warm-up: cvxpy import and first compile
        row(f"statics {name}: analyse_statics (warm)", timed(lambda: analyse_statics(structure), 10))
        row(f"statics {name}: tenscli statics (process)", timed(lambda: process("statics", str(path), "-q"), 3))
    print("ratio = median / target; below 1 meets the target.")


if __name__ == "__main__":
    main()
