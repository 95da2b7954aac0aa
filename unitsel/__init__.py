"""unitsel: data-driven unit-selection visual speech synthesis.

The public names below are loaded on first use (PEP 562), so ``import unitsel`` stays cheap and a
command pays only for the stages it runs (DESIGN.md §11). The stages live in subpackages:
``text`` → ``alignment`` → ``speech`` → ``media`` → ``face`` → ``corpus`` → ``select`` →
``render`` → ``parametric`` → ``export`` → ``cli`` (README, "Where things are").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from unitsel.lazy import attach

__version__ = "0.1.0"

#: public name → the module that defines it
_PUBLIC = {
    "AlignmentError": "unitsel.errors",
    "TextError": "unitsel.errors",
    "UnitselError": "unitsel.errors",
    "Corpus": "unitsel.corpus",
    "ConfusionTree": "unitsel.select.confusion",
    "ConfusionTrees": "unitsel.select.confusion",
    "Hardness": "unitsel.select.hardness",
    "default_trees": "unitsel.select.confusion",
    "Selection": "unitsel.select.selection",
    "select_units": "unitsel.select.lattice",
    "SynthesisResult": "unitsel.synthesizer",
    "Synthesizer": "unitsel.synthesizer",
    "get_language": "unitsel.text",
    "text_to_utterance": "unitsel.text",
    "DurationModel": "unitsel.text.durations",
    "TimedUnit": "unitsel.text.utterance",
    "Utterance": "unitsel.text.utterance",
    "Word": "unitsel.text.utterance",
}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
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


__getattr__, __dir__ = attach(__name__, _PUBLIC)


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
