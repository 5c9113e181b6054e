"""Running a tenscli command in-process for the fuzz suites, as the console script runs it.

``run`` answers the exit code and what reached stderr; ``run_recording_warnings`` also turns every
Python warning raised on the way into a stderr line of its own (pytest records warnings instead of
printing them, so without it a leaking ``RuntimeWarning`` would go unseen).
"""

from __future__ import annotations

import contextlib
import faulthandler
import io
import sys
import warnings


#: A case still running after this many seconds is a hang: the test process dumps every thread's stack and
#: exits (the per-case bound of the fuzz tests can only be checked after a case returns).
HANG_BOUND = 120.0


def run(args: list[str]) -> tuple[int, str]:
    """The command in-process, as the console script runs it (Typer app, standalone mode off), under the
    :data:`HANG_BOUND` watchdog."""
    from tenscli.cli import main

    err = io.StringIO()
    argv = sys.argv
    sys.argv = ["tenscli", *args]
    faulthandler.dump_traceback_later(HANG_BOUND, exit=True, file=sys.__stderr__)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            main()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        faulthandler.cancel_dump_traceback_later()
        sys.argv = argv
    return code, err.getvalue()


def run_recording_warnings(args: list[str]) -> tuple[int, str]:
    """:func:`run`, with every Python warning appended to stderr as ``Category: message``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code, err = run(args)
    return code, err + "".join(f"{w.category.__name__}: {w.message}\n" for w in caught)
