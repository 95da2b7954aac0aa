"""Writing outputs safely: temporary files next to the target, with normal permissions."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def temporary_file(path: Path) -> Path:
    """An empty temporary file next to ``path`` (``.NAME.XXXX.part``) whose permissions are what
    a plain ``open`` would give (``mkstemp`` makes them private), so the rename into place
    leaves an ordinary file. Raises ``OSError`` when the folder is not writable."""
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(fd)
    os.chmod(name, 0o666 & ~_umask())
    return Path(name)


def temporary_folder(path: Path, suffix: str = ".part") -> Path:
    """An empty temporary folder next to ``path`` with ordinary permissions (like
    :func:`temporary_file`)."""
    name = tempfile.mkdtemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.chmod(name, 0o777 & ~_umask())
    return Path(name)


def write_atomically(path: Path, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` with a :func:`temporary_file` next to ``path``, then rename it over
    ``path``: readers never see half a file, and on any error the temporary file is removed and
    ``path`` is left as it was. Raises ``OSError`` as the writing or renaming does."""
    tmp = temporary_file(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def user_cache_dir() -> Path:
    """The user cache folder of unitsel (the demo corpus, the pronunciation table):
    ``$UNITSEL_CACHE_DIR``, else ``$XDG_CACHE_HOME/unitsel``, else ``~/.cache/unitsel``."""
    if os.environ.get("UNITSEL_CACHE_DIR"):
        return Path(os.environ["UNITSEL_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "unitsel"
