"""``-`` for standard input and output: the one place that reads stdin (issue 7).

A path argument ``-`` names standard input. :func:`open_input` turns any path
argument into an :class:`Input`: a file as it is, or for ``-`` the bytes read
from stdin, spooled into a temporary file (removed when the process exits). So
everything downstream -- the YAML loaders (:mod:`tenscli.model.load`), h5py
reading an artifact (:func:`tenscli.artifacts.read_artifact`), the SHA-256 of
the provenance -- reads a file as usual, and the hash is that of the bytes read.
Messages and provenance name it :data:`STDIN_NAME` (``<stdin>``) instead of a path.

Standard input is read once; a command with two path arguments refuses ``-``
for both (:func:`single_stdin`). Only ``export-mjcf -o -`` writes to stdout (XML
text); artifacts are binary files that a summary on stdout would corrupt, so
``-o -`` is refused for them (:func:`no_stdout`) rather than creating a file ``-``.
"""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple

from tenscli.errors import StructureError

STDIO = "-"
STDIN_NAME = "<stdin>"
STDOUT_NAME = "<stdout>"


class Input(NamedTuple):
    """A command's input: ``name`` for messages and provenance (the path as given, or ``<stdin>``),
    ``file`` where its bytes are on disk (the file itself, or stdin spooled into a temporary file)."""

    name: str
    file: Path


def is_stdio(path) -> bool:
    """Whether a path argument is ``-`` (standard input or output)."""
    return path is not None and not isinstance(path, Input) and str(path) == STDIO


def display_name(path) -> str:
    """How messages and provenance name a path argument: ``<stdin>`` for ``-``."""
    if isinstance(path, Input):
        return path.name
    return STDIN_NAME if is_stdio(path) else str(path)


def open_input(path, what: str = "input") -> Input:
    """The :class:`Input` of a path argument; ``-`` reads standard input to its end (``what`` names it in errors).

    An :class:`Input` is returned unchanged, so a caller that has looked at the
    bytes already (e.g. to tell YAML from HDF5) passes it on without reading stdin again.
    """
    if isinstance(path, Input):
        return path
    if not is_stdio(path):
        return Input(str(path), Path(path))
    stream = getattr(sys.stdin, "buffer", sys.stdin)
    if stream is None:
        raise StructureError(f"{STDIN_NAME}: cannot read {what}: there is no standard input")
    fd, name = tempfile.mkstemp(prefix="tenscli-stdin-")
    spooled = Path(name)
    atexit.register(spooled.unlink, missing_ok=True)
    try:
        with os.fdopen(fd, "wb") as out:
            shutil.copyfileobj(stream, out)
    except (OSError, ValueError) as exc:  # ValueError: a closed stdin
        raise StructureError(f"{STDIN_NAME}: cannot read {what}: {getattr(exc, 'strerror', None) or exc}") from None
    return Input(STDIN_NAME, spooled)


def single_stdin(*paths) -> None:
    """Refuse ``-`` for more than one of a command's path arguments: stdin can be read only once."""
    if sum(is_stdio(p) for p in paths) > 1:
        raise StructureError(f"{STDIN_NAME}: '-' is given for more than one input, but standard input can be read only once")


def no_stdout(path, what: str, remedy: str = "give a file name") -> None:
    """Refuse ``-o -`` for an output that cannot go to standard output (``what`` names it)."""
    if is_stdio(path):
        raise StructureError(f"-o -: {what} cannot go to standard output; {remedy}")


def json_not_stdout(as_json: bool, output, what: str) -> None:
    """Refuse ``--json`` together with ``-o -``: the summary and the file would both go to stdout."""
    if as_json and is_stdio(output):
        raise StructureError(f"--json with -o -: both would go to stdout; write {what} to a file")


def distinct_output(output, inputs) -> None:
    """Refuse an output path that is one of the command's input files (it would be overwritten).

    Compared as files (:func:`os.path.samefile`), so a symbolic or hard link to the input is caught too;
    an output that does not exist yet cannot be an input.
    """
    if output is None or is_stdio(output):
        return
    for source in inputs:
        if source is None or is_stdio(source):
            continue
        try:
            same = os.path.samefile(output, source)
        except (OSError, ValueError):
            same = False
        if same:
            raise StructureError(f"-o {output}: this is the input file {source}, which would be overwritten; "
                                 "give another output path")


def reachable_output(output) -> None:
    """Refuse, before any work, an output path under a file (``-o notes.txt/out.h5``).

    A missing directory is left to the command (plot and export create theirs); whether a
    directory can be written is learnt when writing (:func:`tenscli.artifacts.atomic_path`).
    """
    if output is None or is_stdio(output):
        return
    for ancestor in Path(output).parents:
        if ancestor.exists():
            if not ancestor.is_dir():
                raise StructureError(f"-o {output}: {ancestor} is a file, not a directory; nothing was computed")
            return


def write_stdout(text: str) -> None:
    """Write ``text`` to standard output as UTF-8 bytes (the same bytes as a file written with ``-o FILE``).

    A reader that closes the pipe early (``| head``) is not an error: the rest is dropped.
    """
    stream = getattr(sys.stdout, "buffer", None)
    try:
        if stream is None:
            sys.stdout.write(text)
        else:
            stream.write(text.encode("utf-8"))
        sys.stdout.flush()
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so that the interpreter's last flush does not fail again
        os.close(devnull)
