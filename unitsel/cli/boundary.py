"""The one error boundary of the ``unitsel`` and ``corpus-tools`` commands.

:func:`run_command` runs a subcommand and turns every failure that comes from the user's input
or environment into one ``PROG COMMAND: error: ...`` line on stderr and exit status 2:

- :class:`~unitsel.errors.UnitselError` (bad text, alignments, media, damaged corpora, sizes
  over their limits, outputs that cannot be written), its message as it is;
- ``OSError`` (a file the command could not read or write, a full disk, a file-size limit, a
  folder without permission), with the file and the system's reason;
- ``MemoryError`` (the machine has not the memory the input asks for);
- a failure to write standard output (``-o`` left out, output piped or redirected).

A line longer than :data:`MAX_LINE` characters is cut in the middle (``…``), so a huge culprit
cannot flood the terminal. Anything else is a bug of unitsel: its traceback is shown, then a
line asking for a report, and the exit status is 1. Ctrl-C exits 130; a reader that closed the
pipe (``| head``) ends the command quietly with status 0.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import sys
import traceback
from collections.abc import Callable

from unitsel.errors import MAX_LINE, MEMORY_MESSAGE, UnitselError, error_text
from unitsel.files import DISK_ERRORS, describe_os_error

EXIT_USER_ERROR = 2
EXIT_BUG = 1
REPORT_URL = "the unitsel issue tracker"

class CommandParser(argparse.ArgumentParser):
    """``argparse`` whose command-line mistakes (an unknown option, a bad value, a missing
    argument) are one line too, ``PROG COMMAND: error: WHAT (see PROG COMMAND --help)``, exit
    status 2, instead of the usage block before it; sub-command parsers are of this class."""

    def error(self, message: str):  # argparse's hook; it must not return
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {error_text(message)} "
                                   f"(see {self.prog} --help)\n")

    def parse_args(self, args=None, namespace=None):  # type: ignore[override]
        """argparse's, but an unknown option after a command is blamed on that command
        (``unitsel say: error: unrecognized arguments: --outptu``), not on the program."""
        argv = list(sys.argv[1:] if args is None else args)
        namespace, extras = self.parse_known_args(argv, namespace)
        if extras:
            self.command_parser(namespace, argv, extras[0]).error(
                f"unrecognized arguments: {' '.join(extras)}")
        return namespace

    def command_parser(self, namespace: argparse.Namespace, argv: list[str], extra: str
                       ) -> argparse.ArgumentParser:
        """The (sub-)command parser whose arguments ``extra`` stood among: the innermost
        command named before it in ``argv``."""
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                name = getattr(namespace, action.dest, None) or ""
                chosen = action.choices.get(name)
                if chosen is None or name not in argv or extra not in argv:
                    return self
                if argv.index(extra) < argv.index(name):
                    return self
                rest = argv[argv.index(name) + 1:]
                return (chosen.command_parser(namespace, rest, extra)
                        if isinstance(chosen, CommandParser) else chosen)
        return self


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so the interpreter's last flush of a stdout that failed (full
    disk, closed pipe) does not print a second error at exit."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _flush_stdout() -> None:
    """Flush stdout; raise ``UnitselError`` naming standard output when that fails."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as error:
        _silence_stdout()
        raise UnitselError(f"cannot write to standard output: "
                           f"{describe_os_error(error)}") from None


def _print_error(prefix: str, message: str) -> None:
    print(f"{prefix}: error: {error_text(message)}", file=sys.stderr)


def run_command(prog: str, args: argparse.Namespace, run: Callable[[argparse.Namespace], int]
                ) -> int:
    """Run ``run(args)`` inside the boundary (module docstring); return the exit status."""
    prefix = f"{prog} {args.command}" if getattr(args, "command", None) else prog
    try:
        status = run(args)
        _flush_stdout()
        return status
    except UnitselError as error:
        _print_error(prefix, str(error))
        return EXIT_USER_ERROR
    except BrokenPipeError:
        _silence_stdout()
        return 0
    except OSError as error:
        if error.filename is None and _stdout_failed(error):
            _silence_stdout()
            _print_error(prefix, f"cannot write to standard output: {describe_os_error(error)}")
        else:
            _print_error(prefix, describe_os_error(error))
        return EXIT_USER_ERROR
    except MemoryError:
        _print_error(prefix, MEMORY_MESSAGE)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return 130
    except Exception:  # a bug: show where, and ask for a report
        traceback.print_exc()
        print(f"{prefix}: this is a bug in unitsel, not a mistake of yours; please report it "
              f"to {REPORT_URL} with the command line and the traceback above", file=sys.stderr)
        return EXIT_BUG


def _stdout_failed(error: OSError) -> bool:
    """Whether an ``OSError`` without a file name came from writing standard output (a
    ``print`` whose buffer could not be written): then flushing it fails again."""
    if error.errno not in DISK_ERRORS and error.errno not in (errno.EIO, errno.EBADF):
        return False
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        return True
    return False


__all__ = [
    "EXIT_BUG", "EXIT_USER_ERROR", "MAX_LINE", "CommandParser", "run_command"]
