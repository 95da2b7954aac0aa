"""Where an export's text goes: ``-`` (stdout), a FIFO, a device, a symlink or a regular file.

:func:`write_output` is the one writer of the exporters' text (and of ``unitsel units -o``),
over :mod:`unitsel.files` (which says where an output really goes):

- ``-`` writes to standard output (as Rhubarb without ``-o``), every byte accounted for;
- an existing FIFO or character device (a named pipe, a terminal), or a path under ``/dev/`` or
  ``/proc/`` (``/dev/stdout``, ``/dev/fd/3``), is opened and written in place;
- any other symlink is followed: its target is written (as below) and the link stays a link;
- a regular file, or a new one, is written atomically: through a temporary file next to it,
  renamed over it when complete, so readers never see half a file.

:func:`check_output_path` makes the same checks without writing, so that a command can refuse a
bad path before it starts any work.
"""

from __future__ import annotations

import os
from pathlib import Path

from unitsel.errors import UnitselError
from unitsel.files import check_output_file, describe_os_error, write_atomically, write_stdout

#: The path that means standard output.
STDOUT = "-"


def is_stdout(path: str | os.PathLike) -> bool:
    """Whether ``path`` is ``-`` (standard output)."""
    return os.fspath(path) == STDOUT


def check_output_path(path: str | os.PathLike, what: str = "file") -> None:
    """Raise ``UnitselError`` unless ``path`` can be written by :func:`write_output` (nothing
    is written; :func:`unitsel.files.check_output_file`)."""
    if not is_stdout(path):
        check_output_file(path, what)


def write_output(path: str | os.PathLike, text: str, what: str = "file") -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` as the module docstring says.

    Raises
    ------
    UnitselError
        When the folder does not exist, ``path`` is a folder, or the write fails.
    """
    if is_stdout(path):
        write_stdout(text)
        return
    check_output_file(path, what)
    try:
        write_atomically(Path(path), lambda target: target.write_text(
            text, encoding="utf-8", newline="\n"))
    except OSError as error:
        raise UnitselError(f"{path}: cannot write the {what}: {describe_os_error(error)}"
                           ) from None


__all__ = ["STDOUT", "check_output_path", "is_stdout", "write_output"]
