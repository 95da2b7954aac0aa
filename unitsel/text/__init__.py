"""Phonetics: unit inventories, viseme classes and the text front ends (DESIGN.md §3)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from unitsel.text.inventory import (
    ENGLISH,
    MANDARIN,
    SIL,
    Language,
    UnitInfo,
    UnitKind,
    get_language,
)
from unitsel.text.pinyin import Syllable, parse_syllable

if TYPE_CHECKING:
    from unitsel.text.durations import DurationModel
    from unitsel.text.utterance import Utterance


def text_to_utterance(
    text: str,
    lang: str = "zh",
    rate: float = 1.0,
    model: DurationModel | None = None,
) -> Utterance:
    """Timed target units for ``text``, with times from the duration model.

    Parameters
    ----------
    text : str
        Mandarin (Hanzi, numbers, or tone-numbered pinyin) or English text.
    lang : {"zh", "en"}
    rate : float
        Speaking-rate factor (2 = twice as fast).
    model : DurationModel, optional
        Durations to use (a corpus's fitted model); defaults otherwise.

    Raises
    ------
    TextError
        For empty text, nothing pronounceable, or characters the front end cannot read; the
        message names the span and its position.
    """
    from unitsel.text.durations import DurationModel, time_plan

    model = (model or DurationModel(get_language(lang).code)).with_rate(rate)
    if lang == "zh":
        from unitsel.text.mandarin import mandarin_plan as plan_text
    elif lang == "en":
        from unitsel.text.english import english_plan as plan_text
    else:
        get_language(lang)  # raises the clear error
    plan, words = plan_text(text)
    return time_plan(lang, plan, words, model, source=None)


__all__ = [
    "ENGLISH",
    "MANDARIN",
    "SIL",
    "Language",
    "Syllable",
    "UnitInfo",
    "UnitKind",
    "get_language",
    "parse_syllable",
    "text_to_utterance",
]
