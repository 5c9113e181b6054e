"""Faults and reproducibility of every stage (issue 16), through ``python -m tenscli`` in a subprocess.

* SIGKILL at seeded moments of each stage (statics, plan, linearize, synth, simulate): two fractions of the
  stage's measured duration (:data:`SEED`) and the moment its temporary file ``.NAME.h5.tmp-PID`` appears.
  The target is then absent or the same bytes as the complete run's (also when the kill lands while an old
  copy is in place), and the next run of the stage removes every temporary file a dead process left
  (a fake one of a dead pid among them, so the check holds also where no kill landed inside the write).
* SIGKILL of a command with ``--workers 2``: its workers stop with it, silently.
* SIGINT (Ctrl-C) and SIGTERM during statics, plan, linearize and synth (``tests/integration/test_signals.py``
  has simulate and synth with two workers): exit 130 / 143 within a second, one ``tenscli: error:`` line
  naming the command and the signal, no output and no temporary file. The signal is sent once the command has
  used about half its run's CPU time (past its start-up of about 0.9 s, on a loaded machine too). The
  statics of every shipped structure is too short to interrupt reliably (the thesis's 0.6 s, tower30's 0.7 s,
  mostly start-up): it is interrupted on a generated 16 x 16 plate (2 s). The thesis plan (53 points) has only
  1 s of planning after the start-up, its linearization 0.3 s: plan and linearize are interrupted on the
  thesis shape change in 416 steps (4 s and 3 s of CPU); tower30's linearization (one point, 6 s) is not used
  as it spends single calls of about 1.2 s in LAPACK (the Schur forms of its 882-state Lyapunov equations),
  which no signal handler interrupts. Synth runs on the thesis's 53 points (6 s).
* Reproducibility: the same input gives the same bytes (``read_bytes() ==``) for statics and plan run twice,
  linearize and synth with ``--workers 1`` and ``2``, simulate twice (feedforward and with the controller),
  and the in-process API (:mod:`tenscli.api`) saves the command's bytes at every stage.

The faults and the reproducibility run on the thesis structure with a 4-step plan (5 operating points) and a
0.3 s simulation: every stage in 1 to 4 s.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import STRUCTURES, run_cli

THESIS = STRUCTURES / "thesis2d.yaml"
SYNTH = STRUCTURES / "synth" / "thesis2d.yaml"
#: Seed of the kill moments: random.Random(f"{SEED}-{stage}") (a str seed is hashed with SHA-512: the same
#: moments in every run and on every machine).
SEED = 16
#: Kills per stage at fractions of its duration, drawn from this range; one more at the temporary file.
KILLS, FRACTIONS = 2, (0.15, 0.95)
#: A short simulation of the whole 4-step trajectory [s].
SIMULATION = ("--t-traj", "0.2", "--t-end", "0.3")
STAGES = ("statics", "plan", "linearize", "synth", "simulate")


def _popen(args, cwd: Path, stderr=subprocess.DEVNULL) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tenscli", *map(str, args)], cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=stderr, stdin=subprocess.DEVNULL, text=True)


def _timed(*args) -> float:
    """Run ``tenscli ARGS`` to the end (exit 0); its wall time [s]."""
    start = time.monotonic()
    done = run_cli(*args)
    assert done.returncode == 0, (args, done.stderr)
    return time.monotonic() - start


def _temporaries(target: Path) -> list[Path]:
    return sorted(target.parent.glob(f".{target.name}.tmp-*"))


def _dead_pid() -> int:
    """The pid of a process that has ended (reaped)."""
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


@dataclass(frozen=True)
class Stage:
    """A stage's command (``{out}``: the output path) and its reference artifact from a complete run."""

    args: tuple
    reference: Path
    duration: float  # the shorter of the two complete runs [s]

    def command(self, out: Path) -> list:
        return [out if a == "{out}" else a for a in self.args]


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> dict[str, Stage]:
    """The thesis pipeline on a 4-step plan, each stage run twice into ``a/`` and ``b/`` (linearize and synth
    the second time with ``--workers 2``); keyed by stage, ``simulate_feedforward`` besides ``simulate``
    (with the controller)."""
    import yaml

    root = tmp_path_factory.mktemp("small")
    plan_file = root / "plan4.yaml"
    section = yaml.safe_load(THESIS.read_text())["plan"]
    plan_file.write_text(yaml.safe_dump(section | {"steps": 4}, sort_keys=False))
    a, b = root / "a", root / "b"
    a.mkdir(), b.mkdir()
    commands = {
        "statics": ("statics", THESIS, "-o", "{out}", "-q"),
        "plan": ("plan", THESIS, plan_file, "-o", "{out}", "-q"),
        "linearize": ("linearize", a / "plan.h5", "-o", "{out}", "-q", "--workers", "1"),
        "synth": ("synth", a / "linearize.h5", SYNTH, "-o", "{out}", "-q", "--workers", "1"),
        "simulate_feedforward": ("simulate", a / "plan.h5", *SIMULATION, "-o", "{out}", "-q"),
        "simulate": ("simulate", a / "plan.h5", "--controller", a / "synth.h5", *SIMULATION, "-o", "{out}", "-q"),
    }
    stages = {}
    for name, args in commands.items():
        stage = Stage(args, a / f"{name}.h5", 0.0)
        first = _timed(*stage.command(a / f"{name}.h5"))
        again = _timed(*[x if x != "1" else "2" for x in stage.command(b / f"{name}.h5")])  # --workers 2
        stages[name] = Stage(args, a / f"{name}.h5", min(first, again))  # the second is warm (numba's cache)
    return stages


# -- reproducibility ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("stage", ["statics", "plan", "linearize", "synth", "simulate_feedforward", "simulate"])
def test_the_same_input_gives_the_same_bytes(small, stage):
    # linearize and synth: --workers 1 (a/) against --workers 2 (b/); the rest: the same command twice
    a = small[stage].reference
    assert a.read_bytes() == (a.parent.parent / "b" / a.name).read_bytes()


def test_the_python_api_saves_the_command_s_bytes(small, tmp_path):
    from tenscli import api

    s = small
    plan_file = s["plan"].args[2]
    results = {
        "statics": api.statics(api.load(THESIS)),
        "plan": api.plan(api.load(THESIS), plan_file),
        # from the command's upstream files, as the command reads them (an upstream result held in memory would
        # be recorded under another name in the provenance)
        "linearize": api.linearize(s["linearize"].args[1]),
        "synth": api.synth(s["synth"].args[1], SYNTH),
        "simulate_feedforward": api.simulate(s["simulate_feedforward"].args[1], t_traj=0.2, t_end=0.3),
        "simulate": api.simulate(s["simulate"].args[1], controller=s["simulate"].args[3], t_traj=0.2, t_end=0.3),
    }
    different = [stage for stage, result in results.items()
                 if result.save(tmp_path / f"{stage}.h5").read_bytes() != s[stage].reference.read_bytes()]
    assert different == []


# -- SIGKILL -----------------------------------------------------------------------------------------------


def _kill(stage: Stage, out: Path, at) -> bool:
    """Start the stage writing ``out``, SIGKILL it ``at`` seconds after the start, or (``at`` None) as soon as its
    temporary file appears; whether it was still running when killed."""
    proc = _popen(stage.command(out), out.parent)
    start = time.monotonic()
    if at is None:
        tmp = out.with_name(f".{out.name}.tmp-{proc.pid}")
        while proc.poll() is None and not tmp.exists() and time.monotonic() - start < 60:
            time.sleep(0.0005)
    else:
        time.sleep(max(start + at - time.monotonic(), 0.0))
    running = proc.poll() is None
    proc.kill()
    proc.wait(timeout=30)
    return running


@pytest.mark.parametrize("stage", STAGES)
def test_a_kill_leaves_the_target_whole_or_absent_and_the_next_run_cleans_up(small, stage, tmp_path):
    ref = small[stage]
    expected = ref.reference.read_bytes()
    out = tmp_path / ref.reference.name
    rng = random.Random(f"{SEED}-{stage}")
    fractions = sorted(round(rng.uniform(*FRACTIONS), 3) for _ in range(KILLS))
    moments = [f * ref.duration for f in fractions] + [None]
    killed_running = 0
    for k, at in enumerate(moments):
        # the last fractional kill lands while an old copy of the artifact is in place: it must stay whole
        if k == KILLS - 1:
            shutil.copyfile(ref.reference, out)
        else:
            out.unlink(missing_ok=True)
        killed_running += _kill(ref, out, at)
        assert not out.exists() or out.read_bytes() == expected, (stage, at)
        names = {p.name for p in tmp_path.iterdir()} - {out.name}
        assert all(n.startswith(f".{out.name}.tmp-") for n in names), (stage, at, names)
    assert killed_running, f"{stage}: every kill came after the end ({fractions} of {ref.duration:.2f} s)"
    stale = tmp_path / f".{out.name}.tmp-{_dead_pid()}"
    stale.write_bytes(b"partial")  # as a kill inside the write leaves it, also where none of the kills did
    out.unlink(missing_ok=True)
    done = run_cli(*ref.command(out))
    assert done.returncode == 0, done.stderr
    assert _temporaries(out) == [] and out.read_bytes() == expected


def _processes_writing(out: Path) -> list[int]:
    """Pids whose command line names ``out`` (a command and its forked workers)."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if str(out).encode() in cmdline:
            found.append(int(pid))
    return found


def test_a_killed_command_s_workers_stop_with_it(thesis_linear, tmp_path):
    out = tmp_path / "ctrl.h5"
    err = tmp_path / "stderr.txt"
    with open(err, "w") as fh:
        proc = _popen(("synth", thesis_linear, "-o", out, "--workers", "2", "-q"), tmp_path, stderr=fh)
        start = time.monotonic()
        while len(_processes_writing(out)) < 3 and proc.poll() is None and time.monotonic() - start < 60:
            time.sleep(0.05)
        time.sleep(0.1)  # the workers have started on their chunks (27 of the 53 points each: about 2 s)
        assert proc.poll() is None, "synth ended before the kill"
        proc.kill()
        proc.wait(timeout=30)
        time.sleep(0.5)
        lingering = _processes_writing(out)
        for pid in lingering:  # this test's own orphans: not left to load the machine
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert lingering == [], f"workers still running 0.5 s after the command was killed: {lingering}"
    assert "Traceback" not in err.read_text() and not out.exists()


# -- SIGINT and SIGTERM ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def plate(tmp_path_factory) -> Path:
    """A generated 16 x 16 plate of 4-prism modules (1,024 bars): generated in 3 s, a statics of 2 s of CPU."""
    out = tmp_path_factory.mktemp("plate") / "plate.yaml"
    done = run_cli("generate", "plate", "m=16", "n=16", "-o", out)
    assert done.returncode == 0, done.stderr
    return out


@pytest.fixture(scope="module")
def long_plan(tmp_path_factory) -> tuple[Path, Path]:
    """The thesis shape change in 416 steps of 1.25 mm (eight to each of the thesis's): its plan file, and its plan
    artifact (417 operating points: a plan of 4 s of CPU, a linearization of 3 s; the thesis's 53 points take
    2 s and 0.3 s after a start-up of 0.9 s)."""
    import yaml

    root = tmp_path_factory.mktemp("long_plan")
    section = yaml.safe_load(THESIS.read_text())["plan"]
    section["steps"], section["shape"]["step"] = 416, -0.00125
    plan_file = root / "plan416.yaml"
    plan_file.write_text(yaml.safe_dump(section, sort_keys=False))
    out = root / "plan.h5"
    done = run_cli("plan", THESIS, plan_file, "-o", out, "-q")
    assert done.returncode == 0, done.stderr
    return plan_file, out


def _cpu_seconds(pid: int) -> float:
    """User and system CPU time [s] of process ``pid`` so far (``/proc/PID/stat``; 0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _interrupt(args, sig, cpu: float, cwd: Path):
    """Send ``sig`` to ``tenscli ARGS`` once it has used ``cpu`` seconds of CPU (past its start-up, whatever the
    load of the machine): exit code, stderr, seconds from the signal to the exit."""
    proc = _popen(args, cwd, stderr=subprocess.PIPE)
    while proc.poll() is None and _cpu_seconds(proc.pid) < cpu:
        time.sleep(0.01)
    assert proc.poll() is None, "the stage ended before the signal: make it longer"
    sent = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, time.monotonic() - sent


# (stage, its arguments, CPU seconds to the signal: about half of each run's). The pool of --workers 2 is
# tenscli.parallel.map_points for both linearize and synth: test_signals.py interrupts it in synth.
INTERRUPTED = {
    "statics": (lambda get: (get("plate"),), 1.0),
    "plan": (lambda get: (THESIS, get("long_plan")[0]), 2.0),
    "linearize": (lambda get: (get("long_plan")[1], "--workers", "1"), 1.7),
    "synth": (lambda get: (get("thesis_linear"), "--workers", "1"), 2.5),
}


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("stage", INTERRUPTED)
def test_a_signal_stops_the_stage_at_once_with_one_line(request, stage, sig, code, tmp_path):
    arguments, cpu = INTERRUPTED[stage]
    out = tmp_path / f"{stage}.h5"
    rc, err, took = _interrupt((stage, *arguments(request.getfixturevalue), "-o", out, "-q"), sig, cpu, tmp_path)
    assert rc == code and took < 1.0, (rc, took, err)
    assert err.strip().splitlines() == [f"tenscli: error: {stage}: interrupted by {sig.name}; "
                                        "an artifact is written whole or not at all"]
    assert list(tmp_path.iterdir()) == []  # no output, no temporary file
