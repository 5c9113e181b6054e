"""The Python API: one call per stage, chaining in memory, each result saved and loaded as the CLI's artifact.

::

    import tenscli
    s = tenscli.load("structures/thesis2d.yaml")
    st = tenscli.statics(s)
    plan = tenscli.plan(s)
    lin = tenscli.linearize(plan)
    ctrl = tenscli.synth(lin, "structures/synth/thesis2d.yaml")
    run = tenscli.simulate(plan, controller=ctrl)
    figures = run.plot()

A stage result holds the artifact the command would write, built in memory
(:attr:`StageResult.artifact`, its bytes :attr:`StageResult.image`), the
library object it was computed from (:attr:`StageResult.value`: a
:class:`~tenscli.statics.StaticsReport`, a plan result, a
:class:`~tenscli.linearize.Linearization`, a synth result, a
:class:`~tenscli.simulate.FeedforwardRun`) and the summary that ``--json``
prints. ``save(path)`` writes the same bytes as the command; ``load(path)``
reads any artifact back (``value`` is then None: the next stage reads the
artifact only). The commands of :mod:`tenscli.cli` are these calls plus
options, output and exit codes.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

from tenscli.errors import InfeasibleError, StructureError

if TYPE_CHECKING:
    import numpy as np

    from tenscli.artifacts import Artifact, Dataset, Provenance
    from tenscli.model.spec import StructureSpec
    from tenscli.model.structure import Structure

DEFAULT_OUTPUTS = ("positions", "tendon_lengths", "tendon_forces")


@dataclass(frozen=True)
class StructureInput:
    """A validated structure and where it came from: what the first stages start from (:func:`load`)."""

    spec: StructureSpec
    path: str
    sha256: str
    #: The upstream entries of an artifact it was read from (a statics artifact given to ``plan``).
    upstream: tuple[dict[str, str], ...] = ()
    #: ``path`` as an absolute path ("" for stdin and memory).
    absolute: str = ""

    @property
    def structure(self) -> Structure:
        """The numeric :class:`~tenscli.model.structure.Structure` (0-based arrays)."""
        from tenscli.model.structure import Structure

        return Structure.from_spec(self.spec)


class StageResult:
    """One stage's artifact, in memory, with the object it was computed from and its summary.

    The artifact's bytes are built when first asked for (:attr:`image`, :attr:`artifact`,
    :meth:`save`), so a result that is only printed costs no HDF5 file.
    """

    STAGE: str | None = None

    def __init__(self, image: bytes | Callable[[], bytes], name: str, value: Any = None, summary: dict | None = None,
                 artifact: Artifact | None = None):
        self._image, self.name, self.value, self.summary = image, name, value, summary
        self._artifact = artifact

    @cached_property
    def image(self) -> bytes:
        """The artifact file's bytes (:func:`tenscli.artifacts.hdf5_image`)."""
        return self._image if isinstance(self._image, bytes) else self._image()

    @property
    def artifact(self) -> Artifact:
        """The artifact, read from :attr:`image` as the next stage would read the file."""
        from tenscli.artifacts import artifact_from_image

        if self._artifact is None:
            self._artifact = artifact_from_image(self.image, self.name, self.STAGE)
        return self._artifact

    @property
    def stage(self) -> str:
        return self.artifact.stage

    @property
    def data(self) -> dict[str, np.ndarray]:
        """Every dataset by its path in the artifact (units in ``artifact.units``)."""
        return self.artifact.data

    def save(self, path: str | Path) -> Path:
        """Write the artifact to ``path`` atomically: the bytes the command would write; returns the path."""
        from tenscli.artifacts import atomic_path, write_bytes
        from tenscli.stdio import no_stdout

        no_stdout(path, "an HDF5 artifact")
        with atomic_path(path, "artifact") as tmp:
            write_bytes(tmp, self.image)
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> StageResult:
        """Read an artifact of this stage (any stage from :class:`StageResult`)."""
        from tenscli.artifacts import artifact_from_image
        from tenscli.errors import ArtifactError

        try:
            image = Path(path).read_bytes()
        except OSError as exc:
            raise ArtifactError(f"{path}: cannot read the artifact ({exc.strerror})") from None
        art = artifact_from_image(image, str(path), cls.STAGE)  # StageResult.STAGE is None: any stage
        return (RESULTS.get(art.stage, cls) if cls is StageResult else cls)(image, str(path), artifact=art)

    def plot(self, *, animations: bool = False) -> dict:
        """The stage's figures by name (:func:`tenscli.plot.make_figures`): matplotlib Figures, and Animations."""
        from tenscli.plot import make_figures

        return make_figures(self.artifact, animations=animations)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.artifact.path}: {len(self.artifact.data)} datasets, {len(self.image)} bytes>"


class StaticsResult(StageResult):
    STAGE = "statics"


class PlanResult(StageResult):
    STAGE = "plan"


class LinearResult(StageResult):
    STAGE = "linearize"

    def statespaces(self) -> list:
        """python-control ``StateSpace`` objects with named states, inputs and outputs, one per operating point."""
        from tenscli.linearize import linear_statespaces

        return linear_statespaces(self.data)


class SynthResult(StageResult):
    STAGE = "synth"


class SimulationResult(StageResult):
    STAGE = "simulate"


RESULTS: dict[str, type[StageResult]] = {r.STAGE: r for r in (StaticsResult, PlanResult, LinearResult, SynthResult,
                                                               SimulationResult)}


def _result(kind: type[StageResult], name: str, *, provenance: Provenance, datasets: dict[str, Dataset],
            attrs: dict | None = None, value=None, summary: dict | None = None) -> StageResult:
    from tenscli.artifacts import hdf5_image

    return kind(lambda: hdf5_image(stage=kind.STAGE, provenance=provenance, datasets=datasets, attrs=attrs), name,
                value, summary)


class StaticsInfeasibleError(InfeasibleError):
    """No equilibrium with every tendon at or above alpha; ``report`` and ``summary`` say what was found."""

    def __init__(self, message: str, report, summary: dict):
        super().__init__(message)
        self.report, self.summary = report, summary


def _memory_name(stage: str) -> str:
    return f"<{stage} in memory>"


# -- the stages ------------------------------------------------------------------------------------


def load(path: str | Path) -> StructureInput:
    """A structure file, validated (Section 2.2 rules; ``-`` reads stdin); or the structure of a statics artifact."""
    from tenscli.artifacts import absolute_path, read_artifact
    from tenscli.model.load import load_structure
    from tenscli.stdio import open_input

    source = open_input(path, "structure file")
    try:
        with open(source.file, "rb") as fh:
            is_hdf5 = fh.read(8) == b"\x89HDF\r\n\x1a\n"
    except OSError:
        is_hdf5 = False
    if is_hdf5:
        art = read_artifact(source, "statics")
        return _from_statics(art)
    loaded = load_structure(source)
    return StructureInput(loaded.spec, loaded.path, loaded.sha256, absolute=absolute_path(loaded.path))


def _from_statics(art: Artifact) -> StructureInput:
    return StructureInput(art.structure_spec(), art.attrs["input_path"], art.attrs["input_sha256"],
                          (art.provenance_entry(),), str(art.attrs.get("input_path_absolute", "")))


def _structure_input(structure) -> StructureInput:
    """A :class:`StructureInput` from one, a path, a statics result, or a bare Structure (hashed by its JSON)."""
    from tenscli.model.structure import Structure

    if isinstance(structure, StructureInput):
        return structure
    if isinstance(structure, StaticsResult):
        return _from_statics(structure.artifact)
    if isinstance(structure, Structure):
        text = structure.spec.model_dump_json()
        return StructureInput(structure.spec, "<structure in memory>", hashlib.sha256(text.encode()).hexdigest())
    return load(structure)


def statics(structure) -> StaticsResult:
    """Element forces with and without gravity, limits, rest lengths, manipulability, collisions (``tenscli statics``).

    ``structure``: :func:`load`'s result, a path or a Structure. A result with a limit
    violated has ``value.within_limits`` False (the command's exit 4). Raises
    :class:`StaticsInfeasibleError` when no equilibrium has every tendon at or above
    alpha; it carries the ``report`` and its ``summary``.
    """
    from tenscli.artifacts import Provenance
    from tenscli.statics import analyse_statics, statics_datasets, statics_summary

    source = _structure_input(structure)
    try:
        report = analyse_statics(source.structure)
    except StructureError as exc:  # a structure the statics cannot take: named with its file
        raise StructureError(f"{source.path}: {exc}") from None
    summary = statics_summary(report)
    summary["input"] = {"path": source.path, "sha256": source.sha256}
    if not report.feasible:
        raise StaticsInfeasibleError(report.design.message, report, summary)
    provenance = Provenance(source.path, source.sha256, source.spec.model_dump_json(), (), source.absolute)
    return _result(StaticsResult, _memory_name("statics"), provenance=provenance, datasets=statics_datasets(report),
                   value=report, summary=summary)


def plan(structure, plan_file=None, *, whole_trajectory: bool | None = None,
         progress: Callable[[str, int, int], None] | None = None) -> PlanResult:
    """The reference trajectory of a shape change (``tenscli plan``, Section 3.4.4).

    ``plan_file``: a separate plan file or a validated :class:`~tenscli.plan.spec.PlanSpec` (default: the
    structure's plan section).
    Raises :class:`~tenscli.plan.points.PlanInfeasibleError` naming the step and the
    constraints; its ``result`` attribute is the partial plan (None if no step was
    feasible), marked ``complete = 0``.
    """
    from tenscli.artifacts import Provenance, absolute_path
    from tenscli.model.load import load_plan
    from tenscli.plan.points import PlanInfeasibleError
    from tenscli.plan.spec import PlanSpec
    from tenscli.plan.stage import plan_attrs, plan_datasets, plan_summary, run_plan

    source = _structure_input(structure)
    if isinstance(plan_file, PlanSpec):  # a validated plan in memory (a sweep's case)
        _check_plan_in_memory(plan_file, source)
        text = plan_file.model_dump_json()
        plan_spec, plan_source = plan_file, {"path": "<plan in memory>", "absolute": "",
                                             "sha256": hashlib.sha256(text.encode()).hexdigest()}
    elif plan_file is not None:
        loaded = load_plan(plan_file, source.spec)
        plan_spec, plan_source = loaded.plan, {"path": loaded.path, "absolute": absolute_path(loaded.path),
                                               "sha256": loaded.sha256}
    elif source.spec.plan is not None:
        plan_spec, plan_source = source.spec.plan, {"path": source.path, "absolute": source.absolute,
                                                    "sha256": source.sha256, "section": "plan"}
    else:
        raise StructureError(f"{source.path}: no plan: give a plan file or a 'plan' section in the structure file")
    provenance = Provenance(source.path, source.sha256, source.spec.model_dump_json(),
                            source.upstream + ({"stage": "plan-input", **plan_source},), source.absolute)

    def finished(result) -> PlanResult:
        summary = plan_summary(result)
        summary["input"] = {"path": source.path, "sha256": source.sha256, "plan": plan_source}
        return _result(PlanResult, _memory_name("plan"), provenance=provenance, datasets=plan_datasets(result),
                       attrs=plan_attrs(result), value=result, summary=summary)

    try:
        return finished(run_plan(source.structure, plan_spec, whole_trajectory, progress))
    except PlanInfeasibleError as exc:
        exc.result = None if exc.partial is None else finished(exc.partial)
        raise


def _check_plan_in_memory(plan_spec, source: StructureInput) -> None:
    """A plan given as a PlanSpec checked against the structure as a plan file is (one StructureError)."""
    from tenscli.model.structure import TopologyProblem
    from tenscli.plan.check import check_plan

    try:
        check_plan(plan_spec, source.structure)
    except TopologyProblem as exc:
        raise StructureError(f"{source.path}: plan: {'.'.join(map(str, exc.loc))}: {exc.message}") from None


def _artifact(result, stage: str | None = None) -> Artifact:
    """The artifact of a stage result, or read from a path."""
    from tenscli.artifacts import read_artifact
    from tenscli.errors import ArtifactError

    from tenscli.artifacts import Artifact

    art = result.artifact if isinstance(result, StageResult) else result if isinstance(result, Artifact) else None
    if art is None:
        return read_artifact(result, stage)
    if stage is not None and art.stage != stage:
        raise ArtifactError(f"{art.path}: a '{art.stage}' artifact, but a '{stage}' artifact is needed here")
    return art


def linearize(source, *, inputs: Sequence[int] | None = None, outputs: Sequence[str] = DEFAULT_OUTPUTS,
              workers: int = 1, modes: int | str | None = None,
              progress: Callable[[int, int], None] | None = None, scheduler: str | None = None) -> LinearResult:
    """Exact minimal-order linear models at every operating point of a plan, or at a statics shape (Section 4.2.1).

    ``source``: a plan or statics result, or an artifact's path; ``inputs``: the active
    tendons, 0-based (default all); ``outputs``: the output groups (Eq. 4.5-4.7);
    ``modes``: ``"all"``, the count of lowest modes, or None (all up to
    :data:`tenscli.linearize.DENSE_STATES` states, else the lowest
    :data:`tenscli.linearize.DEFAULT_MODES`); ``scheduler``: run the points on that Dask cluster
    (:func:`tenscli.parallel.map_points`) instead of ``workers`` processes.
    """
    from tenscli.artifacts import Provenance
    from tenscli.linearize import linear_datasets, linear_summary, linearize_points, operating_points

    art = _artifact(source)
    points = operating_points(art)
    lin = linearize_points(art.structure(), points, inputs=None if inputs is None else list(inputs),
                           outputs=list(outputs), workers=workers, modes=modes, progress=progress,
                           scheduler=scheduler)
    provenance = Provenance.downstream_of(art, (art.provenance_entry(),))
    return _result(LinearResult, _memory_name("linearize"), provenance=provenance, datasets=linear_datasets(lin),
                   attrs={"source_stage": points.source_stage, "outputs": ",".join(outputs),
                          "storage": "dense" if lin.dense else "sparse"}, value=lin,
                   summary=linear_summary(lin))


def synth(linear, synth_file=None, *, workers: int = 1,
          progress: Callable[[int, int], None] | None = None, scheduler: str | None = None) -> SynthResult:
    """H2 controllers with weighting filters at every operating point (``tenscli synth``, Sections 4.2.2, 5.3).

    ``linear``: a linear result or a linearize artifact's path; ``synth_file``: the
    configuration and filters, a file or a validated :class:`~tenscli.synth.spec.SynthSpec`
    (default: the built-in thesis2d tuning).
    """
    from tenscli.artifacts import Provenance, absolute_path
    from tenscli.model.load import load_synth
    from tenscli.stdio import display_name
    from tenscli.synth.spec import SynthSpec
    from tenscli.synth.stage import linear_plants, run_synth, synth_datasets, synth_summary

    art = _artifact(linear, "linearize")
    if isinstance(synth_file, SynthSpec):  # in memory: recorded in the artifact's synth attribute only
        spec, digest, synth_file = synth_file, None, None
    else:
        spec, digest = load_synth(synth_file) if synth_file is not None else (SynthSpec(), None)
    structure = art.structure()
    result = run_synth(linear_plants(art, structure), spec, workers=workers, progress=progress, scheduler=scheduler)
    upstream = (art.provenance_entry(),) + (
        ({"stage": "synth-input", "path": display_name(synth_file), "absolute": absolute_path(display_name(synth_file)),
          "sha256": digest},) if synth_file is not None else ())
    provenance = Provenance.downstream_of(art, upstream)
    attrs = {"synth": spec.model_dump_json(), "configuration": spec.configuration, "measurement": spec.measurement}
    return _result(SynthResult, _memory_name("synth"), provenance=provenance, datasets=synth_datasets(result, structure),
                   attrs=attrs, value=result, summary=synth_summary(result))


@dataclass(frozen=True)
class SimulateOptions:
    """The options of :func:`simulate` as the artifact records them (CLI syntax for the signals)."""

    perturb: list[str] = field(default_factory=list)
    disturbance: list[str] = field(default_factory=list)
    noise: str | None = None
    friction: str | None = None


def simulate(plan, *, controller=None, t_traj: float = 1.0, t_end: float = 1.5, feedforward: str = "eq_3_21",
             timing: str = "linear", sample_rate: float = 10_000.0, perturbation: np.ndarray | None = None,
             pulses: Sequence = (), noise: tuple[float, float] | None = None, friction: tuple[float, float] | None = None,
             seed: int = 0, progress: Callable[[float], None] | None = None,
             options: SimulateOptions | None = None, rtol: float | None = None,
             atol: float | None = None, scheduling: str = "switch",
             max_wall_time: float | None = None) -> SimulationResult:
    """A nonlinear run of a plan: feedforward (Section 5.2.2), with ``controller`` feedback (5.3.3).

    ``plan``: a plan result or artifact path; ``controller``: a synth result or path.
    The other arguments are :func:`tenscli.simulate.simulate_plan`'s; ``options``: how
    the signals were written on the command line, recorded in the artifact.
    """
    import json

    from tenscli.simulate import feedforward_datasets, feedforward_summary, simulate_plan

    plan_art = _artifact(plan, "plan")
    ctrl_art = None if controller is None else _artifact(controller, "synth")
    stage = simulate_plan(plan_art, controller=ctrl_art, t_traj=t_traj, t_end=t_end, feedforward=feedforward,
                          timing=timing, sample_rate=sample_rate, perturbation=perturbation, pulses=pulses, noise=noise,
                          friction=friction, seed=seed, progress=progress, rtol=rtol, atol=atol,
                          scheduling=scheduling, max_wall_time=max_wall_time)
    o = options or SimulateOptions()
    attrs = {"feedforward": feedforward, "t_traj_s": t_traj, "t_end_s": t_end, "sample_rate_hz": sample_rate,
             "timing": timing, "feedback": int(controller is not None), "perturb": json.dumps(o.perturb),
             "disturbance": json.dumps(o.disturbance), "noise": o.noise or "", "friction": o.friction or "", "seed": seed,
             "rtol": stage.run.simulation.rtol}
    if atol is not None:
        attrs["atol_m"] = float(atol)
    if scheduling != "switch":
        attrs["scheduling"] = scheduling
    return _result(SimulationResult, _memory_name("simulate"), provenance=stage.provenance,
                   datasets=feedforward_datasets(stage.run), attrs=attrs, value=stage.run,
                   summary=feedforward_summary(stage.run))
