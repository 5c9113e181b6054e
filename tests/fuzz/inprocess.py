"""Running a tenscli command in-process for the fuzz suites, as the console script runs it.

``run`` answers the exit code and what reached stderr; ``run_recording_warnings`` also turns every
Python warning raised on the way into a stderr line of its own (pytest records warnings instead of
printing them, so without it a leaking ``RuntimeWarning`` would go unseen).
"""

from __future__ import annotations

import contextlib
import io
import sys
import warnings


def run(args: list[str]) -> tuple[int, str]:
    """The command in-process, as the console script runs it (Typer app, standalone mode off)."""
    from tenscli.cli import main

    err = io.StringIO()
    argv = sys.argv
    sys.argv = ["tenscli", *args]
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            main()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        sys.argv = argv
    return code, err.getvalue()


def run_recording_warnings(args: list[str]) -> tuple[int, str]:
    """:func:`run`, with every Python warning appended to stderr as ``Category: message``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code, err = run(args)
    return code, err + "".join(f"{w.category.__name__}: {w.message}\n" for w in caught)
