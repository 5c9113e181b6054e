"""The ``tenscli`` command line: thin Typer commands over the library.

Each command parses options, calls one library function, writes the artifact
and prints a summary. Errors become one line on stderr and the exit code of
:mod:`tenscli.errors`; nothing heavy is imported before a command runs, so
``tenscli --help`` answers at once.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from tenscli import __version__
from tenscli.errors import EXIT_LIMIT_VIOLATED, StructureError
from tenscli.guard import fail as _fail, guarded
from tenscli.progress import step_progress

EXIT_CODES_HELP = ("Exit codes: 0 ok, 2 bad input, 3 infeasible, 4 a limit violated, 5 a simulation failed, "
                   "130 interrupted (Ctrl-C), 143 terminated (SIGTERM), 1 internal error.")

EXAMPLES_HELP = """The pipeline on the thesis example (make example runs it, into build/thesis2d/):

\b
  tenscli statics structures/thesis2d.yaml -o statics.h5
  tenscli plan statics.h5 -o plan.h5
  tenscli linearize plan.h5 -o lin.h5 --workers 2
  tenscli synth lin.h5 -o ctrl.h5 --workers 2
  tenscli simulate plan.h5 --controller ctrl.h5 -o sim.h5
  tenscli plot sim.h5 -o figures"""

app = typer.Typer(
    name="tenscli",
    help="Design and control shape changes of Class 1 tensegrity structures.\n\n" + EXAMPLES_HELP + "\n\n" + EXIT_CODES_HELP,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"tenscli {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
) -> None:
    """Design and control shape changes of Class 1 tensegrity structures."""


def _warn(lines, quiet: bool) -> None:
    if not quiet:
        for line in lines:
            typer.echo(f"tenscli: warning: {line}", err=True)


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def statics(
    structure: Path = typer.Argument(..., help="Structure file (YAML); - reads stdin.", show_default=False),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the statics artifact (HDF5) here."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No warnings on stderr."),
) -> None:
    """Element forces with and without gravity, limits, rest lengths, manipulability, collisions.

    Example: tenscli statics structures/thesis2d.yaml -o build/statics.h5

    Example: cat structures/thesis2d.yaml | tenscli statics - --json

    Exit 3 when no equilibrium has every tendon at or above alpha (nothing is
    written); exit 4 when a force limit or a collision is violated (the artifact
    is written).
    """
    from tenscli import api
    from tenscli.report import colliding_pairs, format_statics

    try:
        result = api.statics(api.load(structure))
    except api.StaticsInfeasibleError as exc:
        _warn(exc.report.warnings, quiet)
        typer.echo(json.dumps(exc.summary, indent=2, allow_nan=False) if as_json else format_statics(exc.summary))
        raise
    report, summary = result.value, result.summary
    _warn(report.warnings, quiet)
    typer.echo(json.dumps(summary, indent=2, allow_nan=False) if as_json else format_statics(summary))
    if output is not None:
        result.save(output)
    if not report.within_limits:
        colliding = summary["collision"].get("colliding") or []
        _fail(f"{summary['input']['path']}: a limit is violated: {summary['governing']['element'] if summary['governing'] else 'collision'}"
              + (f"; {len(colliding)} colliding element pair(s) (elements numbered tendons first): "
                 f"{colliding_pairs(colliding)}" if colliding else ""),
              EXIT_LIMIT_VIOLATED)


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def plan(
    structure: Path = typer.Argument(..., help="Structure file (YAML), or a statics artifact; - reads stdin.",
                                     show_default=False),
    plan_file: Optional[Path] = typer.Argument(None, help="Plan file (YAML; - reads stdin); default: the structure's plan section."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the plan artifact (HDF5) here."),
    whole_trajectory: Optional[bool] = typer.Option(
        None, "--whole-trajectory/--step-by-step", help="Also optimise all steps jointly (default: as the plan says)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress or warnings on stderr."),
) -> None:
    """Reference trajectory of a shape change (Section 3.4.4): p_ref, F_ref, L_t0,ref per step.

    Example: tenscli plan structures/thesis2d.yaml -o build/plan.h5

    Exit 3 when a step is infeasible: the message names the step and the
    constraints; the feasible prefix is still written, marked complete = 0.
    """
    from tenscli import api
    from tenscli.plan.points import PlanInfeasibleError
    from tenscli.report import format_plan
    from tenscli.stdio import single_stdin

    def show(result) -> None:
        typer.echo(json.dumps(result.summary, indent=2) if as_json else format_plan(result.summary))
        if output is not None:
            result.save(output)

    single_stdin(structure, plan_file)
    try:
        result = api.plan(api.load(structure), plan_file, whole_trajectory=whole_trajectory, progress=step_progress(quiet))
    except PlanInfeasibleError as exc:
        if exc.result is not None:
            show(exc.result)
        raise
    show(result)


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def simulate(
    plan_artifact: Path = typer.Argument(..., help="Plan artifact (HDF5) from tenscli plan; - reads stdin.", show_default=False),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the simulation artifact (HDF5) here."),
    controller: Optional[Path] = typer.Option(None, "--controller", help="Controller artifact (HDF5) from tenscli synth: feedback in the loop (Fig. 5.17)."),
    t_traj: float = typer.Option(1.0, "--t-traj", min=1e-6, help="Trajectory time T_traj [s] (thesis: 1 s)."),
    t_end: float = typer.Option(1.5, "--t-end", min=1e-6, help="Simulated time [s] (thesis: 1.5 s)."),
    timing: str = typer.Option("linear", "--timing", help="linear: constant pace, abrupt stop at T_traj (the thesis); "
                                                         "smooth: minimum-jerk time law, starts and stops at rest (Section 5.3.3)."),
    scheduling: str = typer.Option("switch", "--scheduling", help="With --controller: switch to the nearest point's "
                                   "controller half way between points (the thesis), or interpolate the controllers linearly."),
    feedforward: str = typer.Option("eq_3_21", "--feedforward",
                                    help="eq_3_21: rest lengths from interpolated p_ref and F_t,ref (Eq. 3.21); "
                                         "interpolate: interpolate L_t0,ref directly."),
    perturb: list[str] = typer.Option([], "--perturb", help="Initial displacement NODEDIR=METRES, e.g. 5y=1e-4 (repeatable); projected onto the bar lengths."),
    disturbance: list[str] = typer.Option([], "--disturbance", help="Force pulse NODEDIR=NEWTON@T0:T1, e.g. 11y=-20@0.5:0.51 (repeatable; 0.1 ms ramps)."),
    noise: Optional[str] = typer.Option(None, "--noise", help="Measurement noise on what the controller measures (p_cont or L_t), RMS[@BANDWIDTH]: metres RMS, white up to BANDWIDTH Hz (default 1000); needs --controller."),
    friction: Optional[str] = typer.Option(None, "--friction", help="Actuator friction on the rest lengths, RMS[@CORNER]: metres RMS, low-pass below CORNER Hz (default 10)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of --noise and --friction (same seed, same run)."),
    sample_rate: float = typer.Option(10_000.0, "--sample-rate", min=1.0, help="Output samples per second [Hz]."),
    rtol: float = typer.Option(1e-10, "--rtol", help="Relative tolerance of the integrator (1e-14 .. 1e-2)."),
    atol: Optional[float] = typer.Option(None, "--atol", help="Absolute tolerance on positions [m], on velocities times the "
                                         "highest natural frequency (default: 1e-12 x the longest bar)."),
    max_wall_time: Optional[float] = typer.Option(None, "--max-wall-time", min=1e-3, help="Stop with exit 5, naming the "
                                                  "simulated time reached, after this many seconds of integration."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress or warnings on stderr."),
) -> None:
    """Nonlinear simulation of a planned shape change: feedforward (Section 5.2.2), with --controller feedback (5.3.3).

    Example: tenscli simulate build/plan.h5 -o build/sim.h5 --t-traj 1 --t-end 1.5

    Example: tenscli simulate build/plan.h5 --controller build/ctrl.h5 --timing smooth -o build/sim_fb.h5

    Example: tenscli simulate build/plan.h5 --controller build/ctrl.h5 --noise 1e-7 --friction 1e-6@5 --seed 7 -o sim.h5
    """
    from tenscli import api
    from tenscli.artifacts import read_artifact
    from tenscli.cli_syntax import parse_disturbances, parse_nodal_values, parse_signal_option
    from tenscli.report import format_simulation
    from tenscli.stdio import single_stdin

    single_stdin(plan_artifact, controller)
    plan = read_artifact(plan_artifact, "plan")
    structure = plan.structure()
    show = step_progress(quiet)
    if show is not None:
        from tenscli.dynamics import dop853
        from tenscli.dynamics.kernels.cache import is_cached

        if not is_cached(dop853.integrate):
            sys.stderr.write("compiling the simulation kernels: this first run only, about a minute "
                             "(later runs load them from numba's cache)\n")
    n_ms = round(t_end * 1e3) if t_end * 1e3 < 1e12 else 0  # the display ends (n/n, a newline) at t_end only; absurd
    # durations are refused by the stage before any step
    progress = None if show is None else lambda t: show("simulated time [ms]", n_ms if t >= t_end else min(round(t * 1e3), n_ms - 1), n_ms)
    result = api.simulate(
        plan, controller=controller, t_traj=t_traj, t_end=t_end, feedforward=feedforward, timing=timing,
        sample_rate=sample_rate, seed=seed, progress=progress, rtol=rtol, atol=atol,
        perturbation=parse_nodal_values(structure, perturb, "--perturb") if perturb else None,
        pulses=parse_disturbances(structure, disturbance),
        noise=None if noise is None else parse_signal_option(noise, "--noise", 1000.0),
        friction=None if friction is None else parse_signal_option(friction, "--friction", 10.0),
        options=api.SimulateOptions(perturb, disturbance, noise, friction), scheduling=scheduling,
        max_wall_time=max_wall_time,
    )
    typer.echo(json.dumps(result.summary, indent=2) if as_json else format_simulation(result.summary))
    if output is not None:
        result.save(output)


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def linearize(
    artifact: Path = typer.Argument(..., help="Plan artifact (all operating points) or statics artifact (one); - reads stdin.",
                                    show_default=False),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the linear-model artifact (HDF5) here."),
    inputs: Optional[str] = typer.Option(None, "--inputs", help="Active tendons, 1-based, comma-separated (default: all)."),
    outputs: str = typer.Option("positions,tendon_lengths,tendon_forces", "--outputs",
                                help="Output groups, comma-separated: coordinates, positions, controlled, "
                                     "tendon_lengths, tendon_forces (Eq. 4.5-4.7)."),
    workers: int = typer.Option(1, "--workers", "-j", min=1, help="Processes for the operating points (same results for any N)."),
    modes: Optional[str] = typer.Option(None, "--modes", metavar="N|all",
                                        help="The lowest N modes by sparse shift-invert, or all by a dense eigen-analysis "
                                             "(default: all up to 2,000 states, else the lowest 50)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="tcp://HOST:PORT",
                                            help="Run the operating points on this Dask cluster instead (same results)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress on stderr."),
) -> None:
    """Exact minimal-order linear models at every operating point (Section 4.2.1).

    Example: tenscli linearize build/plan.h5 -o build/lin.h5 --workers 2
    """
    from tenscli import api
    from tenscli.cli_syntax import parse_modes, parse_tendons
    from tenscli.report import format_linear

    show = step_progress(quiet)
    result = api.linearize(artifact, inputs=parse_tendons(inputs, "--inputs"), workers=workers, scheduler=scheduler,
                           modes=parse_modes(modes),
                           outputs=[o.strip() for o in outputs.split(",") if o.strip()],
                           progress=(lambda k, n: show("operating point", k, n)) if show else None)
    typer.echo(json.dumps(result.summary, indent=2) if as_json else format_linear(result.summary))
    if output is not None:
        result.save(output)


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def plot(
    artifacts: list[Path] = typer.Argument(..., help="Artifact (HDF5; - reads stdin); several simulate artifacts: overlaid.",
                                           show_default=False),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Directory for the figures; default "
                                          "<artifact>_figures/ beside the (first) artifact (stdin: ./stdin_figures/)."),
    fmt: str = typer.Option("png", "--format", help="png, svg or pdf (animations are always GIF)."),
    animation: bool = typer.Option(True, "--animation/--no-animation", help="Also write the GIF animations."),
    as_json: bool = typer.Option(False, "--json", help="Print what was written as JSON on stdout."),
) -> None:
    """Figures of an artifact, one file each, named after what they show (thesis Ch. 5); prints the files.

    Example: tenscli plot build/plan.h5 -o build/figures

    Two or more simulate artifacts (a feedforward and a feedback run) give the
    comparison figures instead: errors, elongations and control effort side by side.
    """
    from tenscli.errors import StructureError
    from tenscli.plot import FORMATS, plot_summary, write_figures
    from tenscli.stdio import no_stdout, single_stdin

    if fmt not in FORMATS:
        raise StructureError(f"--format: expected one of {', '.join(FORMATS)}, got '{fmt}'")
    single_stdin(*artifacts)
    no_stdout(output, "the figures", "give a directory")
    result = write_figures(artifacts, output, fmt, animations=animation)
    if as_json:
        typer.echo(json.dumps(plot_summary(result), indent=2))
    else:
        for figure in result.figures:
            typer.echo(str(figure.path))


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def info(
    artifact: Path = typer.Argument(..., help="Artifact (HDF5); - reads stdin.", show_default=False),
    as_json: bool = typer.Option(False, "--json", help="Print it as JSON on stdout."),
) -> None:
    """Stage, structure, provenance, datasets with shapes and units, and the headline numbers of an artifact.

    Example: tenscli info build/plan.h5
    """
    from tenscli.info import artifact_info, format_info

    described = artifact_info(artifact)
    typer.echo(json.dumps(described, indent=2, allow_nan=False) if as_json else format_info(described))


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def synth(
    linear_artifact: Path = typer.Argument(..., help="Linear-model artifact (HDF5) from tenscli linearize; - reads stdin.",
                                           show_default=False),
    synth_file: Optional[Path] = typer.Argument(None, help="Synth file (YAML; - reads stdin): configuration and weighting "
                                                           "filters; default: the built-in thesis2d tuning."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the controller artifact (HDF5) here."),
    workers: int = typer.Option(1, "--workers", "-j", min=1, help="Processes for the operating points (same results for any N)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="tcp://HOST:PORT",
                                            help="Run the operating points on this Dask cluster instead (same results)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress on stderr."),
) -> None:
    """H2 controllers with weighting filters at every operating point, and closed-loop analysis (Sections 4.2.2, 5.3).

    Example: tenscli synth build/lin.h5 structures/synth/thesis2d.yaml -o build/ctrl.h5 --workers 2
    """
    from tenscli import api
    from tenscli.report import format_synth
    from tenscli.stdio import single_stdin

    single_stdin(linear_artifact, synth_file)
    show = step_progress(quiet)
    result = api.synth(linear_artifact, synth_file, workers=workers, scheduler=scheduler,
                       progress=(lambda k, n: show("operating point", k, n)) if show else None)
    typer.echo(json.dumps(result.summary, indent=2) if as_json else format_synth(result.summary))
    if output is not None:
        result.save(output)


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def validate(
    structure: Path = typer.Argument(..., help="Structure file (YAML); - reads stdin.", show_default=False),
    as_json: bool = typer.Option(False, "--json", help="Print the verdict and a structure summary as JSON on stdout."),
) -> None:
    """Check a structure file (with its plan section) and print one line about it.

    Example: tenscli validate structures/thesis2d.yaml

    Example: cat structures/thesis2d.yaml | tenscli validate - --json

    An invalid file is exit 2 with one line on stderr (and nothing on stdout).
    """
    from tenscli.model.load import load_structure
    from tenscli.model.structure import Structure, structure_summary

    loaded = load_structure(structure)
    s = Structure.from_spec(loaded.spec)
    if as_json:
        plan = loaded.spec.plan
        typer.echo(json.dumps({"valid": True, "input": {"path": loaded.path, "sha256": loaded.sha256},
                               "structure": structure_summary(s),
                               "plan": None if plan is None else {"steps": plan.steps}}, indent=2))
    else:
        typer.echo(f"{loaded.path}: valid {s.dim}-D structure '{s.spec.name}': {s.n_nodes} nodes, {s.n_tendons} tendons, "
                   f"{s.n_bars} bars")


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def generate(
    family: str = typer.Argument(..., help="Family: prism, tower, octahedron, sphere or plate (parameters: README).",
                                 show_default=False),
    parameters: list[str] = typer.Argument(None, help="NAME=VALUE pairs, e.g. n=12 radius=0.5 (see the README).",
                                           show_default=False),
    output: Path = typer.Option(..., "-o", "--output", help="Write the structure file (YAML) here; - writes it to stdout.",
                                show_default=False),
    as_json: bool = typer.Option(False, "--json", help="Print a summary as JSON on stdout (not with -o -)."),
) -> None:
    """A structure file of a classic family: geometry, analytic self-stress, steel sections sized by its statics.

    Example: tenscli generate prism n=12 radius=0.5 height=0.8 -o prism12.yaml

    Bad parameters are exit 2 naming the parameter; a shape without a feasible
    equilibrium is exit 3. The file passes tenscli validate and tenscli statics.
    """
    from tenscli.generate.document import structure_yaml
    from tenscli.artifacts import write_text
    from tenscli.generate.stage import generate as make, parse_assignments

    from tenscli.stdio import is_stdio, json_not_stdout

    json_not_stdout(as_json, output, "the structure")
    values = parse_assignments(parameters or [])
    command = " ".join(["tenscli generate", family, *(parameters or [])])
    doc = make(family, values, command)
    write_text(output, structure_yaml(doc), "the structure file")
    if as_json:
        typer.echo(json.dumps({"output": str(output), "name": doc.name, "family": family, "header": list(doc.header),
                               "nodes": int(doc.nodes.shape[0]), "tendons": len(doc.tendons), "bars": len(doc.bars)},
                              indent=2))
    elif not is_stdio(output):
        typer.echo(f"{output}: {doc.name}: {doc.nodes.shape[0]} nodes, {len(doc.tendons)} tendons, {len(doc.bars)} bars")


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def formfind(
    spec_file: Path = typer.Argument(..., help="Structure file with a formfind section (YAML); - reads stdin.",
                                     show_default=False),
    output: Path = typer.Option(..., "-o", "--output", help="Write the structure file found (YAML) here; - to stdout.",
                                show_default=False),
    as_json: bool = typer.Option(False, "--json", help="Print the checks as JSON on stdout (not with -o -)."),
) -> None:
    """The shape of a structure by form-finding (force density method or target shape), checked.

    Example: tenscli formfind tower_spec.yaml -o tower.yaml

    A compressed tendon, a mechanism the prestress does not stabilise or colliding
    elements in the shape found are exit 3 naming them; nothing is written then.
    """
    from tenscli.artifacts import write_text
    from tenscli.formfind.stage import run_formfind
    from tenscli.generate.document import structure_yaml
    from tenscli.model.load import load_structure
    from tenscli.model.structure import Structure
    from tenscli.stdio import is_stdio, json_not_stdout

    json_not_stdout(as_json, output, "the structure")
    loaded = load_structure(spec_file)
    result = run_formfind(Structure.from_spec(loaded.spec), loaded.path, loaded.sha256)
    write_text(output, structure_yaml(result.document), "the structure file")
    c = result.checks
    summary = {"output": str(output), "input": {"path": loaded.path, "sha256": loaded.sha256},
               "states_of_self_stress": c.states_of_self_stress, "mechanisms": c.mechanisms,
               "rigid_body_freedoms": c.rigid_body_freedoms, "prestress_stable": c.stable,
               "equilibrium_residual [1]": c.equilibrium_residual, "projection [1]": c.projection}
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    else:
        typer.echo(f"{output}: {loaded.spec.name}: {c.states_of_self_stress} state(s) of self-stress, {c.mechanisms} "
                   f"mechanism(s) ({'stabilised by prestress' if c.stable else 'stability not checked' if c.stable is None else 'unstable'}), "
                   f"equilibrium residual {c.equilibrium_residual:.1e}", err=is_stdio(output))


@app.command(epilog=EXIT_CODES_HELP)
def schema(
    plan_file: bool = typer.Option(False, "--plan", help="The schema of a separate plan file instead."),
    sweep_file: bool = typer.Option(False, "--sweep", help="The schema of a sweep file instead."),
) -> None:
    """Print the JSON Schema of the structure file format (for editor completion).

    Example: tenscli schema > tenscli-structure.schema.json
    """
    from tenscli.model.spec import json_schema

    if plan_file and sweep_file:
        raise StructureError("schema: give --plan or --sweep, not both")
    typer.echo(json.dumps(json_schema(plan=plan_file, sweep=sweep_file), indent=2))


@app.command(epilog=EXIT_CODES_HELP)
@guarded
def sweep(
    sweep_file: Path = typer.Argument(..., help="Sweep file (YAML): base structure, stages, parameters, metrics.",
                                      show_default=False),
    output: Path = typer.Option(..., "-o", "--output", help="Directory of the sweep: cache/ of artifacts, "
                                                            "results.csv and results.parquet."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="tcp://HOST:PORT",
                                            help="A running Dask scheduler (default: a local cluster)."),
    scheduler_file: Optional[Path] = typer.Option(None, "--scheduler-file", help="A Dask scheduler file."),
    workers: Optional[int] = typer.Option(None, "--workers", "-j", min=1,
                                          help="Worker processes of the local cluster (default: the cores)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress on stderr."),
) -> None:
    """Run the pipeline once per case of a sweep file, on Dask distributed, into one table.

    Example: tenscli sweep structures/sweeps/thesis_ttraj.yaml -o build/sweep

    Cases share the stages whose inputs agree (a cache under DIR/cache); a re-run computes only
    what is not done. A failing case is recorded in the table and the sweep goes on (exit 0).
    """
    from tenscli.progress import sweep_progress
    from tenscli.report import format_sweep
    from tenscli.sweep import read_sweep, run_sweep, write_table

    if scheduler is not None and scheduler_file is not None:
        raise StructureError("sweep: give --scheduler or --scheduler-file, not both")
    spec = read_sweep(sweep_file)
    output.mkdir(parents=True, exist_ok=True)
    run = run_sweep(spec, output, scheduler=scheduler, scheduler_file=None if scheduler_file is None else str(scheduler_file),
                    workers=workers, progress=sweep_progress(quiet))
    summary = write_table(run, output)
    _warn(summary["warnings"], quiet)
    typer.echo(json.dumps(summary, indent=2, allow_nan=False) if as_json else format_sweep(summary))


def main() -> None:
    """Console-script entry point. A usage error (an unknown command or option, a missing argument, an
    option value of the wrong type) is one line on stderr and exit 2, like every other bad input; help
    asked for, or a bare ``tenscli``, prints the help as usual."""
    usage_error = typer.BadParameter.__bases__[0]  # click's UsageError, the vendored or the installed one
    try:
        code = app(standalone_mode=False, prog_name="tenscli")
    except usage_error as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":  # a bare `tenscli` (or a group without its command)
            exc.show()
            sys.exit(exc.exit_code)
        ctx = getattr(exc, "ctx", None)
        path = ctx.command_path if ctx is not None else "tenscli"
        command = path.split(" ", 1)[1] + ": " if " " in path else ""
        message = " ".join(exc.format_message().split())
        typer.echo(f"tenscli: error: {command}{message} (see {path} --help)", err=True)
        sys.exit(exc.exit_code)
    except typer.Abort:
        typer.echo("tenscli: error: aborted", err=True)
        sys.exit(1)
    sys.exit(code if isinstance(code, int) else 0)


# The commands that move structures and results to and from other tools (registered on ``app`` when imported).
__import__("tenscli.cli_interop")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
