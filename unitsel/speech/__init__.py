"""Speech synthesis with espeak-ng: audio plus the timed target units (DESIGN.md §3).

``from unitsel.speech import speak``; see :mod:`unitsel.speech.espeak` for what is spoken and
how its times are found. Importing this package loads no library: libespeak-ng is loaded on the
first synthesis.
"""

from __future__ import annotations

from unitsel.speech.espeak import (
    DEFAULT_WPM,
    MAX_WPM,
    MIN_WPM,
    VOICES,
    Speech,
    SpokenPhoneme,
    speak,
    target_units,
)
from unitsel.speech.timing import enforce_min_durations

__all__ = [
    "DEFAULT_WPM",
    "MAX_WPM",
    "MIN_WPM",
    "VOICES",
    "Speech",
    "SpokenPhoneme",
    "enforce_min_durations",
    "speak",
    "target_units",
]
