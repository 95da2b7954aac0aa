"""FFmpeg's own log, captured while our decoders run (DESIGN.md §6).

FFmpeg's messages (for example MPEG-1's "ac-tex damaged" concealment warnings) never reach the
terminal: while a file is open they are collected through ``av.logging``, so that the readers
can look at them (:mod:`unitsel.media.video` turns the demuxer's reports of a cut-off stream
into an error) and drop the rest. PyAV is imported when the first capture opens.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

LogMessage = tuple[int, str, str]
"""One FFmpeg log message: ``(level, component name, text)``."""


class _LogSink:
    """One process-wide capture of FFmpeg's log while any of our decoders is open.

    ``av.logging.Capture`` is a stack and the log level is global, so overlapping decoders
    (nested generators) share a single capture; each reads the messages logged since it opened.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users = 0
        self._capture = None
        self._previous_level: int | None = None
        self.messages: list[LogMessage] = []

    def open(self) -> int:
        import av.logging

        with self._lock:
            if self._users == 0:
                self._previous_level = av.logging.get_level()
                av.logging.set_level(av.logging.WARNING)
                self._capture = av.logging.Capture(local=False)
                self.messages = self._capture.__enter__()
            self._users += 1
            return len(self.messages)

    def close(self) -> None:
        import av.logging

        with self._lock:
            self._users -= 1
            if self._users == 0 and self._capture is not None:
                self._capture.__exit__(None, None, None)
                self._capture = None
                av.logging.set_level(self._previous_level)

    def since(self, start: int) -> list[LogMessage]:
        return list(self.messages[start:])


_LOG = _LogSink()


@contextmanager
def ffmpeg_log() -> Iterator[Callable[[], list[LogMessage]]]:
    """Capture FFmpeg's log while the block runs (keeping it off the terminal).

    Yields
    ------
    messages : callable
        Returns the :data:`LogMessage` list logged since the block was entered.
    """
    start = _LOG.open()
    try:
        yield lambda: _LOG.since(start)
    finally:
        _LOG.close()


def ffmpeg_message(error: Exception) -> str:
    """FFmpeg's description of ``error`` for a user's sentence: its short text (no errno, no
    file name), with the detail of FFmpeg's log where PyAV kept one."""
    text = getattr(error, "strerror", None) or str(error)
    log = getattr(error, "log", None)
    if log and len(log) > 2 and log[2]:
        text = f"{text}: {str(log[2]).strip()}"
    return text


__all__ = ["LogMessage", "ffmpeg_log", "ffmpeg_message"]
