"""User-facing errors.

Every mistake in a user's input raises a subclass of :class:`UnitselError` whose message names
the file, line, word or frame at fault and says what to do. The CLIs print the message and exit
with status 2; they never show a traceback for these.
"""

from __future__ import annotations

#: Longest culprit (a word, a label, a span of text) quoted whole in a message.
MAX_QUOTED = 60
#: Longest line of an error message shown whole (the commands' ``error:`` line, the studio page).
#: A message quotes its culprits through :func:`quote`, cut at :data:`MAX_QUOTED`; this cap
#: only keeps a culprit that was not from flooding a terminal, so it leaves room for a long
#: message's advice (a wrong-language alignment's hint makes 430 characters).
MAX_LINE = 1000
#: What a user is told when the machine has not the memory their input asks for.
MEMORY_MESSAGE = ("not enough memory for this input (is a duration, size or count in it far "
                  "larger than intended?)")


def shorten(text: str, limit: int = MAX_QUOTED) -> str:
    """``text``, cut in the middle with ``…`` when longer than ``limit`` characters (with the
    original length), so a huge culprit cannot make a huge message."""
    text = str(text)
    if len(text) <= limit:
        return text
    keep = max(limit - 24, 8)
    head, tail = keep * 2 // 3, keep // 3
    return f"{text[:head]}…{text[-tail:]} ({len(text)} characters)"


def error_text(message: str) -> str:
    """An error message as shown to a user: every line cut to :data:`MAX_LINE` (:func:`shorten`),
    so a huge culprit cannot flood a terminal or a page."""
    lines = str(message).splitlines() or [""]
    return "\n".join(shorten(line, MAX_LINE) for line in lines)


def quote(text: str, limit: int = MAX_QUOTED) -> str:
    """``repr(text)``, or for a long text the :func:`shorten` of it in quotes."""
    text = str(text)
    return repr(text) if len(text) <= limit else f"'{shorten(text, limit)}'"


class UnitselError(Exception):
    """Base class of the errors a user can cause and fix."""


class TextError(UnitselError, ValueError):
    """Text the front end cannot read.

    Parameters
    ----------
    message : str
        What is wrong and what to do.
    span : str, optional
        The offending part of the text.
    position : int, optional
        Its character offset in the input text.
    """

    def __init__(self, message: str, span: str | None = None, position: int | None = None):
        if span is not None and position is not None:
            message = f"{message} (at character {position}: {quote(span)})"
        elif span is not None:
            message = f"{message} ({quote(span)})"
        super().__init__(message)
        self.span = span
        self.position = position


class PronunciationError(TextError):
    """Words that no dictionary or rule can pronounce; ``words`` lists them."""

    def __init__(self, message: str, words: list[str]):
        super().__init__(message)
        self.words = list(words)


class AlignmentError(UnitselError, ValueError):
    """A malformed or inconsistent alignment file.

    The message names the file, and where known the tier and the interval (1-based) at fault.
    """

    def __init__(
        self,
        message: str,
        path: str | None = None,
        tier: str | None = None,
        interval: int | None = None,
    ):
        where = []
        if path is not None:
            where.append(str(path))
        if tier is not None:
            where.append(f"tier {tier!r}")
        if interval is not None:
            where.append(f"interval {interval}")
        super().__init__(f"{': '.join([', '.join(where), message]) if where else message}")
        self.path = path
        self.tier = tier
        self.interval = interval
