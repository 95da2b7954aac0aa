"""Writing outputs safely: where an output really goes, temporary files next to the target with
normal permissions, and the tidying of temporaries that a killed process left behind.

Outputs
    A regular file is written to a temporary file beside it and renamed over it when complete
    (:func:`write_atomically`). A symlink is followed: the file it points to is replaced
    (atomically, beside the target) and the link stays. A FIFO, a character device (a
    terminal, ``/dev/null``), a socket, anything under ``/dev/`` or ``/proc/`` and ``-``
    (standard output) are written directly, streamed, never renamed over
    (:func:`output_target`).

Temporary names
    ``.NAME.PID-XXXX.part`` (a file) or ``.NAME.PID-XXXX.SUFFIX`` (a folder): the PID of the
    writing process is in the name, so the next run beside the same output removes the
    temporaries of processes that no longer run (:func:`remove_stale_temporaries`), as
    ``unitsel.corpus.writer.recover_interrupted`` does for corpora. A temporary whose PID is
    alive is kept unless it is older than :data:`STALE_AGE` (the PID was reused); one without
    a PID in its name (written by an older unitsel) is removed after :data:`STALE_AGE`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import stat
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from unitsel.errors import UnitselError

T = TypeVar("T")

#: Seconds after which a temporary file of a live PID (or of no PID) counts as left behind.
STALE_AGE = 24 * 3600.0

_STALE_PID = re.compile(r"^(\d+)-")

#: What the errors of a full disk or a size limit mean, said plainly.
DISK_ERRORS = {errno.ENOSPC: "the disk is full", errno.EFBIG: "the file-size limit is reached"}
if hasattr(errno, "EDQUOT"):
    DISK_ERRORS[errno.EDQUOT] = "the disk quota is exceeded"


def describe_os_error(error: OSError) -> str:
    """``FILE: reason`` of an ``OSError`` (the disk-full and size-limit cases said plainly)."""
    reason = DISK_ERRORS.get(error.errno) or error.strerror or str(error)
    if error.errno in DISK_ERRORS and error.strerror:
        reason = f"{reason} ({error.strerror})"
    names = [str(n) for n in (error.filename, error.filename2) if n is not None]
    return f"{' -> '.join(names)}: {reason}" if names else reason


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` runs on this machine (a zombie counts as dead)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie has exited; its parent has not reaped it yet
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in ("Z", "X")


#: Seconds between a worker's looks at its parent (:func:`watch_parent`).
PARENT_POLL = 0.25


def watch_parent(parent: int, poll: float = PARENT_POLL) -> None:
    """Exit this (worker) process as soon as ``parent`` is gone, even after ``kill -9``: a
    daemon thread polls every ``poll`` seconds whether this process's parent changed (it was
    handed to init) or ``parent`` — the parent itself, or the process that started the fork
    server this one was forked from — no longer runs. Portable to every POSIX system (no
    ``prctl``)."""
    import threading

    first = os.getppid()

    def watch() -> None:
        while os.getppid() == first and (first == parent or pid_alive(parent)):
            time.sleep(poll)
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def is_stream(path: str | os.PathLike) -> bool:
    """Whether ``path`` is written in place, streamed: ``-``, anything under ``/dev/`` or
    ``/proc/``, or an existing FIFO, character device or socket (symlinks followed)."""
    text = os.fspath(path)
    if text == "-" or text.startswith(("/dev/", "/proc/")):
        return True
    try:
        mode = os.stat(text).st_mode
    except OSError:
        return False
    return stat.S_ISFIFO(mode) or stat.S_ISCHR(mode) or stat.S_ISSOCK(mode)


def output_target(path: str | os.PathLike) -> tuple[Path, bool]:
    """``(where, streamed)``: the file an output at ``path`` really writes.

    ``-`` is standard output (``/dev/stdout``); streams (:func:`is_stream`) are written in
    place (``streamed = True``); a symlink gives the file it points to (which need not exist
    yet), replaced atomically beside itself; anything else is ``path`` itself.
    """
    if os.fspath(path) == "-":
        return Path("/dev/stdout"), True
    path = Path(path)
    if is_stream(path):
        return path, True
    if path.is_symlink():
        return Path(os.path.realpath(path)), False
    return path, False


def check_output_file(path: str | os.PathLike, what: str = "output") -> Path:
    """Raise ``UnitselError`` unless a file can be written at ``path``; return the target
    (:func:`output_target`). Checked before any work, so a mistake costs nothing."""
    target, streamed = output_target(path)
    if streamed:
        return target
    if target.is_dir():
        raise UnitselError(f"{path} is a folder; give a file name for the {what}")
    folder = target.parent
    if not folder.exists():
        raise UnitselError(f"{path}: the folder {folder} does not exist; create it or write "
                           f"the {what} elsewhere")
    if not folder.is_dir():
        raise UnitselError(f"{path}: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UnitselError(f"{path}: the folder {folder} is not writable")
    remove_stale_temporaries(target)
    return target


def write_stdout(text: str) -> None:
    """Write ``text`` to standard output and flush, every byte accounted for: a short write
    (full disk, file-size limit) raises ``UnitselError`` saying so, where one large
    ``sys.stdout.write`` can lose the rest of the text silently."""
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # replaced by a test harness or an IDE
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    data = memoryview(text.encode(sys.stdout.encoding or "utf-8", errors="replace"))
    try:
        while data:
            written = os.write(fd, data)
            data = data[written:]
    except BrokenPipeError:
        raise
    except OSError as error:
        raise UnitselError(f"cannot write to standard output: {describe_os_error(error)}"
                           ) from None


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Remove the temporaries (``.NAME.*.part`` files, ``.NAME.*.part`` / ``.NAME.*.old``
    folders) that a process no longer running left next to ``path``; return what was removed.
    Never raises."""
    path = Path(path)
    removed: list[Path] = []
    prefix = f".{path.name}."
    try:
        candidates = [p for p in path.parent.iterdir() if p.name.startswith(prefix)
                      and p.name.endswith((".part", ".old"))]
    except OSError:
        return removed
    now = time.time()
    for candidate in candidates:
        middle = candidate.name[len(prefix):]
        match = _STALE_PID.match(middle)
        try:
            age = now - candidate.lstat().st_mtime
        except OSError:
            continue
        if match is not None:
            pid = int(match.group(1))
            if pid == os.getpid() or (pid_alive(pid) and age < STALE_AGE):
                continue
        elif age < STALE_AGE:
            continue
        with contextlib.suppress(OSError):
            if candidate.is_dir() and not candidate.is_symlink():
                shutil.rmtree(candidate)
            else:
                candidate.unlink()
            removed.append(candidate)
    return removed


def temporary_file(path: Path) -> Path:
    """An empty temporary file next to ``path`` (``.NAME.PID-XXXX.part``) whose permissions
    are what a plain ``open`` would give (``mkstemp`` makes them private), so the rename into
    place leaves an ordinary file. Stale temporaries of dead processes are removed first.
    Raises ``OSError`` when the folder is not writable."""
    path = Path(path)
    remove_stale_temporaries(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}-", suffix=".part",
                                dir=path.parent)
    os.close(fd)
    os.chmod(name, 0o666 & ~_umask())
    return Path(name)


def temporary_folder(path: Path, suffix: str = ".part") -> Path:
    """An empty temporary folder next to ``path`` with ordinary permissions (like
    :func:`temporary_file`)."""
    path = Path(path)
    remove_stale_temporaries(path)
    name = tempfile.mkdtemp(prefix=f".{path.name}.{os.getpid()}-", suffix=suffix,
                            dir=path.parent)
    os.chmod(name, 0o777 & ~_umask())
    return Path(name)


def write_atomically(path: Path, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` with a :func:`temporary_file` next to the target of ``path``
    (:func:`output_target`: a symlink's target), then rename it over the target: readers never
    see half a file, and on any error the temporary file is removed and the target is left as
    it was. A stream (FIFO, device, ``-``) is written directly: ``write(path)``. Raises
    ``OSError`` as the writing or renaming does."""
    target, streamed = output_target(path)
    if streamed:
        if target == Path("/dev/stdout"):
            sys.stdout.flush()
        write(target)
        return
    tmp = temporary_file(target)
    try:
        write(tmp)
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def cached(path: Path, load: Callable[[Path], T], build: Callable[[], T],
           save: Callable[[T, Path], None]) -> T:
    """A value kept in a file of the user cache: ``load(path)``, or, when that fails with
    ``OSError`` or ``ValueError`` (missing, damaged, of another version), ``build()``, saved
    with ``save(value, tmp)`` (:func:`write_atomically`) for the next process. A cache that
    cannot be written is left out: the built value is returned all the same."""
    try:
        return load(path)
    except (OSError, ValueError):
        pass
    value = build()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(path, lambda tmp: save(value, tmp))
    except OSError:
        pass
    return value


def map_file(path: Path):
    """A read-only memory map (:class:`mmap.mmap`) of the whole file ``path`` (``ValueError``
    when it is empty)."""
    import mmap

    with open(path, "rb") as stream:
        return mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ)


def package_version(name: str) -> str:
    """The installed version of the distribution ``name`` (``"?"`` when unknown): part of the
    key of what the user cache keeps for it."""
    import importlib.metadata

    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "?"


def user_cache_dir() -> Path:
    """The user cache folder of unitsel (the demo corpus, the pronunciation table):
    ``$UNITSEL_CACHE_DIR``, else ``$XDG_CACHE_HOME/unitsel``, else ``~/.cache/unitsel``."""
    if os.environ.get("UNITSEL_CACHE_DIR"):
        return Path(os.environ["UNITSEL_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "unitsel"
