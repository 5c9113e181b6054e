"""The command line's guard: every error one stderr line and its exit code (STYLE.md habit 6).

:func:`guarded` wraps each command of :mod:`tenscli.cli`: a :class:`~tenscli.errors.TenscliError`
becomes ``tenscli: error: MESSAGE`` and its exit code, an interrupt (Ctrl-C, SIGTERM) the line
saying what was interrupted and 128 + the signal, and an output path that is one of the inputs, or
under a file, is refused before the command runs.
"""

from __future__ import annotations

import functools
from pathlib import Path

import typer

from tenscli import interrupts
from tenscli.errors import Interrupted, TenscliError


def fail(message: str, code: int) -> None:
    """``tenscli: error: MESSAGE`` on stderr and exit ``code``."""
    typer.echo(f"tenscli: error: {message}", err=True)
    raise typer.Exit(code)


def _path_arguments(kwargs: dict):
    """Every path a command was given as input (its arguments and options other than ``output``)."""
    for name, value in kwargs.items():
        if name == "output":
            continue
        for item in value if isinstance(value, list) else (value,):
            if isinstance(item, Path):
                yield item


def guarded(command):
    """Map :class:`TenscliError` to one stderr line and its exit code (STYLE.md habit 6).

    Before the command runs, an output path that is one of its inputs, or under a file, is refused (exit 2).
    """

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        from tenscli.stdio import distinct_output, reachable_output

        try:
            distinct_output(kwargs.get("output"), list(_path_arguments(kwargs)))
            reachable_output(kwargs.get("output"))
            done = command(*args, **kwargs)
            interrupts.check()
            return done
        except TenscliError as exc:
            fail(str(exc), exc.exit_code)
        except BaseException as exc:
            signum = _interrupting_signal(exc)
            if signum is None:
                raise
            import signal

            fail(f"{command.__name__.replace('_', '-')}: interrupted by {signal.Signals(signum).name}; "
                  "an artifact is written whole or not at all", 128 + signum)

    return wrapper


def _interrupting_signal(exc: BaseException) -> int | None:
    """The signal behind ``exc`` (KeyboardInterrupt: SIGINT; :class:`Interrupted`: its own), also where an
    extension module turned it into another error while importing (``ImportError: initialization failed``)."""
    import signal

    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, KeyboardInterrupt):
            return int(signal.SIGINT)
        if isinstance(exc, Interrupted):
            return exc.signum
        exc = exc.__cause__ or exc.__context__
    return None
