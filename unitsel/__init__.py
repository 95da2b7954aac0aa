"""unitsel: data-driven unit-selection visual speech synthesis."""

from __future__ import annotations

from unitsel.corpus import Corpus
from unitsel.errors import AlignmentError, TextError, UnitselError
from unitsel.select.confusion import ConfusionTree, ConfusionTrees, default_trees
from unitsel.select.hardness import Hardness
from unitsel.select.lattice import select_units
from unitsel.select.selection import Selection
from unitsel.synthesizer import SynthesisResult, Synthesizer
from unitsel.text import get_language, text_to_utterance
from unitsel.text.durations import DurationModel
from unitsel.text.utterance import TimedUnit, Utterance, Word

__version__ = "0.1.0"

__all__ = [
    "AlignmentError",
    "ConfusionTree",
    "ConfusionTrees",
    "Corpus",
    "DurationModel",
    "Hardness",
    "Selection",
    "SynthesisResult",
    "Synthesizer",
    "TextError",
    "TimedUnit",
    "UnitselError",
    "Utterance",
    "Word",
    "__version__",
    "default_trees",
    "get_language",
    "select_units",
    "text_to_utterance",
]
