"""Progress bars: one way to make them for every command (tqdm, loaded when a bar is made)."""

from __future__ import annotations

import sys


def progress_bar(desc: str, unit: str, total: int | None = None, *, enabled: bool = True,
                 position: int | None = None, leave: bool = True):
    """A tqdm bar on stderr, or None when ``enabled`` is false.

    It is silent when stderr is not a terminal (tqdm's ``disable=None``), follows the
    terminal's width, and starts no monitor thread (the build and batch processes fork).
    ``position`` stacks bars (0 on top); ``leave=False`` clears the bar when it closes.
    """
    if not enabled:
        return None
    import tqdm

    tqdm.tqdm.monitor_interval = 0
    extra = {} if position is None else {"position": position}
    return tqdm.tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
                     disable=None, leave=leave, **extra)


__all__ = ["progress_bar"]
