"""What both synthesisers share: the inputs they read and the result they return (DESIGN.md §10).

- :mod:`unitsel.synthesis.inputs`: text, an alignment or ready units (with audio) → checked timed
  units, sound and length (:func:`~unitsel.synthesis.inputs.read_inputs`);
- :mod:`unitsel.synthesis.result`: :class:`~unitsel.synthesis.result.VideoResult`, the result
  contract (``save``, ``summary``, ``frames``, ``cues``, ...).

Unit selection (:mod:`unitsel.synthesizer`) and the parametric baseline
(:mod:`unitsel.parametric.synthesizer`) both build on it; it uses only the rooms below them
(text, alignment, speech, media, render), so it sits between ``render`` and ``parametric``.
The names below are loaded on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from unitsel.lazy import attach

_HOMES = {
    "AUDIO_TOLERANCE": "inputs",
    "AUDIO_TOLERANCE_SHARE": "inputs",
    "SynthesisInputs": "inputs",
    "check_audio_length": "inputs",
    "check_given": "inputs",
    "open_audio": "inputs",
    "read_checked_alignment": "inputs",
    "read_inputs": "inputs",
    "target_utterance": "inputs",
    "VideoResult": "result",
}

if TYPE_CHECKING:
    from unitsel.synthesis.inputs import (
        AUDIO_TOLERANCE,
        AUDIO_TOLERANCE_SHARE,
        SynthesisInputs,
        check_audio_length,
        check_given,
        open_audio,
        read_checked_alignment,
        read_inputs,
        target_utterance,
    )
    from unitsel.synthesis.result import VideoResult


__getattr__, __dir__ = attach(__name__, _HOMES)


__all__ = [
    "AUDIO_TOLERANCE",
    "AUDIO_TOLERANCE_SHARE",
    "SynthesisInputs",
    "VideoResult",
    "check_audio_length",
    "check_given",
    "open_audio",
    "read_checked_alignment",
    "read_inputs",
    "target_utterance",
]
