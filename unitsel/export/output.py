"""Where an export's text goes: ``-`` (stdout), a FIFO, a device, a symlink or a regular file.

:func:`write_output` is the one writer of the exporters (and of ``unitsel units -o``):

- ``-`` writes to standard output (as Rhubarb without ``-o``);
- an existing FIFO or character device (``/dev/stdout``, a named pipe) is opened and written in
  place: it stays what it is, and a reader of the pipe gets the whole text;
- a symlink is followed: its target is written (as below) and the link stays a link;
- a regular file, or a new one, is written atomically: through a temporary file next to it,
  renamed over it when complete, so readers never see half a file.

:func:`check_output_path` makes the same checks without writing, so that a command can refuse a
bad path before it starts any work.
"""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

from unitsel.errors import UnitselError
from unitsel.files import write_atomically

#: The path that means standard output.
STDOUT = "-"


def is_stdout(path: str | os.PathLike) -> bool:
    """Whether ``path`` is ``-`` (standard output)."""
    return os.fspath(path) == STDOUT


def _written_in_place(path: Path) -> bool:
    """An existing FIFO, character device or socket: written by opening it, never replaced."""
    try:
        mode = path.stat().st_mode
    except OSError:
        return False
    return stat.S_ISFIFO(mode) or stat.S_ISCHR(mode) or stat.S_ISSOCK(mode)


def _target(path: Path) -> Path:
    """``path`` with symlinks followed (a dangling link gives the file it points to)."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def check_output_path(path: str | os.PathLike, what: str = "file") -> None:
    """Raise unless ``path`` can be written by :func:`write_output` (nothing is written).

    Raises
    ------
    UnitselError
        When ``path`` is a folder or its folder does not exist.
    """
    if is_stdout(path):
        return
    given = Path(path)
    target = _target(given)
    if _written_in_place(target):
        return
    if target.is_dir():
        raise UnitselError(f"{given}: this is a folder; give a file name for the {what}")
    folder = target.parent
    if not folder.is_dir():
        raise UnitselError(f"{given}: the folder {folder} does not exist; create it first")


def write_output(path: str | os.PathLike, text: str, what: str = "file") -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` as the module docstring says.

    Raises
    ------
    UnitselError
        When the folder does not exist, ``path`` is a folder, or the write fails.
    """
    if is_stdout(path):
        stream = sys.stdout
        stream.write(text)
        stream.flush()
        return
    check_output_path(path, what)
    given = Path(path)
    target = _target(given)
    try:
        if _written_in_place(target):
            with open(target, "w", encoding="utf-8", newline="\n") as handle:
                handle.write(text)
        else:
            write_atomically(target, lambda tmp: tmp.write_text(text, encoding="utf-8",
                                                                 newline="\n"))
    except OSError as error:
        raise UnitselError(f"{given}: cannot write the {what}: "
                           f"{error.strerror or error}") from None


__all__ = ["STDOUT", "check_output_path", "is_stdout", "write_output"]
