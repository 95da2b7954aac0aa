"""Where an export's text goes: ``-`` (stdout), a FIFO, a device, a symlink or a regular file.

:func:`write_output` is the one writer of the exporters (and of ``unitsel units -o``):

- ``-`` writes to standard output (as Rhubarb without ``-o``);
- an existing FIFO or character device (a named pipe, a terminal), or a path under ``/dev/`` or
  ``/proc/`` (``/dev/stdout``, ``/dev/fd/3``, whatever they point to), is opened and written in
  place: it stays what it is, and a reader of the pipe gets the whole text;
- any other symlink is followed: its target is written (as below) and the link stays a link;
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


#: Paths that name open files or devices rather than files of a folder (``/dev/stdout``).
_SPECIAL_FOLDERS = ("/dev/", "/proc/")


def _written_in_place(path: Path) -> bool:
    """An existing FIFO or character device (symlinks followed), or an existing path under
    ``/dev/`` or ``/proc/``: written by opening it, never replaced."""
    try:
        mode = path.stat().st_mode
    except OSError:
        return False
    if stat.S_ISFIFO(mode) or stat.S_ISCHR(mode):
        return True
    return os.path.abspath(path).startswith(_SPECIAL_FOLDERS)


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
    if _written_in_place(given):
        return
    target = _target(given)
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
    try:
        if _written_in_place(given):
            with open(given, "w", encoding="utf-8", newline="\n") as handle:
                handle.write(text)
        else:
            write_atomically(_target(given), lambda tmp: tmp.write_text(text, encoding="utf-8",
                                                                         newline="\n"))
    except OSError as error:
        raise UnitselError(f"{given}: cannot write the {what}: "
                           f"{error.strerror or error}") from None


__all__ = ["STDOUT", "check_output_path", "is_stdout", "write_output"]
