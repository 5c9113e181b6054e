"""The ``tenscli`` command line: thin Typer commands over the library.

Each command parses options, calls one library function, writes the artifact
and prints a summary. Errors become one line on stderr and the exit code of
:mod:`tenscli.errors`; nothing heavy is imported before a command runs, so
``tenscli --help`` answers at once.
"""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path
from typing import Optional

import typer

from tenscli import __version__
from tenscli.errors import EXIT_INFEASIBLE, EXIT_LIMIT_VIOLATED, TenscliError

EXIT_CODES_HELP = "Exit codes: 0 ok, 2 bad input, 3 infeasible, 4 a limit violated, 1 internal error."

app = typer.Typer(
    name="tenscli",
    help="Design and control shape changes of Class 1 tensegrity structures.\n\n" + EXIT_CODES_HELP,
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


def _fail(message: str, code: int) -> None:
    typer.echo(f"tenscli: error: {message}", err=True)
    raise typer.Exit(code)


def guarded(command):
    """Map :class:`TenscliError` to one stderr line and its exit code (STYLE.md habit 6)."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except TenscliError as exc:
            _fail(str(exc), exc.exit_code)

    return wrapper


def _warn(lines, quiet: bool) -> None:
    if not quiet:
        for line in lines:
            typer.echo(f"tenscli: warning: {line}", err=True)


@app.command()
@guarded
def statics(
    structure: Path = typer.Argument(..., help="Structure file (YAML).", show_default=False),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the statics artifact (HDF5) here."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No warnings on stderr."),
) -> None:
    """Element forces with and without gravity, limits, rest lengths, manipulability, collisions.

    Example: tenscli statics structures/thesis2d.yaml -o build/statics.h5

    Exit 3 when no equilibrium has every tendon at or above alpha (nothing is
    written); exit 4 when a force limit or a collision is violated (the artifact
    is written).
    """
    from tenscli.artifacts import Provenance, write_artifact
    from tenscli.model.load import load_structure
    from tenscli.model.structure import Structure
    from tenscli.report import format_statics
    from tenscli.statics import analyse_statics, statics_datasets, statics_summary

    loaded = load_structure(structure)
    model = Structure.from_spec(loaded.spec)
    report = analyse_statics(model)
    summary = statics_summary(report)
    summary["input"] = {"path": loaded.path, "sha256": loaded.sha256}
    _warn(report.warnings, quiet)
    typer.echo(json.dumps(summary, indent=2, allow_nan=False) if as_json else format_statics(summary))
    if not report.feasible:
        _fail(report.design.message, EXIT_INFEASIBLE)
    if output is not None:
        provenance = Provenance(loaded.path, loaded.sha256, loaded.spec.model_dump_json())
        write_artifact(output, stage="statics", provenance=provenance, datasets=statics_datasets(report))
    if not report.within_limits:
        _fail(f"{structure}: a limit is violated: {summary['governing']['element'] if summary['governing'] else 'collision'}"
              + (f", collisions {summary['collision']['colliding']}" if summary["collision"].get("colliding") else ""),
              EXIT_LIMIT_VIOLATED)


@app.command()
@guarded
def validate(structure: Path = typer.Argument(..., help="Structure file (YAML).", show_default=False)) -> None:
    """Check a structure file and print one line about it.

    Example: tenscli validate structures/thesis2d.yaml
    """
    from tenscli.model.load import load_structure
    from tenscli.model.structure import Structure

    loaded = load_structure(structure)
    s = Structure.from_spec(loaded.spec)
    typer.echo(f"{structure}: valid {s.dim}-D structure '{s.spec.name}': {s.n_nodes} nodes, {s.n_tendons} tendons, {s.n_bars} bars")


@app.command()
def schema() -> None:
    """Print the JSON Schema of the structure file format (for editor completion).

    Example: tenscli schema > tenscli-structure.schema.json
    """
    from tenscli.model.spec import json_schema

    typer.echo(json.dumps(json_schema(), indent=2))


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
