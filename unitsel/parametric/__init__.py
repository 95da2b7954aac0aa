"""The parametric baseline: the WB-DVM and the demo speaker it moves (DESIGN.md §7).

- :mod:`unitsel.parametric.dvm`: the weight-blending dynamic viseme model, timed units → mouth
  parameters per frame;
- :mod:`unitsel.parametric.mouth_geometry`: 68 landmarks from the parameters, on a face's own
  mouth proportions;
- :mod:`unitsel.parametric.photo`: the demo speaker's photo, framed, tracked once and meshed;
- :mod:`unitsel.parametric.mouth_paint`: its tinted lips and painted inner mouth;
- :mod:`unitsel.parametric.demo_speaker`: the demo speaker, rendered with head motion and blinks;
- :mod:`unitsel.parametric.synthesizer`: text or an alignment → a video of it (``--method dvm``).

The names below are loaded on first use: ``import unitsel.parametric`` imports none of these
modules.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from unitsel.lazy import attach

_HOMES = {
    "ENGLISH_PHONEME_TARGETS": "dvm",
    "ENGLISH_TARGETS": "dvm",
    "MANDARIN_TARGETS": "dvm",
    "NEUTRAL": "dvm",
    "PARAMETERS": "dvm",
    "Dominance": "dvm",
    "DynamicVisemeModel": "dvm",
    "ParameterTrack": "dvm",
    "VisemeTarget": "dvm",
    "MouthGeometry": "mouth_geometry",
    "ground_truth_lips": "mouth_geometry",
    "FRAME_SIZE": "photo",
    "PreparedFace": "photo",
    "prepared_face": "photo",
    "paint_mouth": "mouth_paint",
    "smooth_closed_curve": "mouth_paint",
    "tint_lips": "mouth_paint",
    "DemoSpeaker": "demo_speaker",
    "Motion": "demo_speaker",
    "contact_sheet": "demo_speaker",
    "DEMO_FPS": "synthesizer",
    "ParametricResult": "synthesizer",
    "ParametricSynthesizer": "synthesizer",
}

if TYPE_CHECKING:
    from unitsel.parametric.demo_speaker import DemoSpeaker, Motion, contact_sheet
    from unitsel.parametric.dvm import (
        ENGLISH_PHONEME_TARGETS,
        ENGLISH_TARGETS,
        MANDARIN_TARGETS,
        NEUTRAL,
        PARAMETERS,
        Dominance,
        DynamicVisemeModel,
        ParameterTrack,
        VisemeTarget,
    )
    from unitsel.parametric.mouth_geometry import MouthGeometry, ground_truth_lips
    from unitsel.parametric.mouth_paint import paint_mouth, smooth_closed_curve, tint_lips
    from unitsel.parametric.photo import FRAME_SIZE, PreparedFace, prepared_face
    from unitsel.parametric.synthesizer import DEMO_FPS, ParametricResult, ParametricSynthesizer


__getattr__, __dir__ = attach(__name__, _HOMES)


__all__ = [
    "DEMO_FPS",
    "ENGLISH_PHONEME_TARGETS",
    "ENGLISH_TARGETS",
    "FRAME_SIZE",
    "MANDARIN_TARGETS",
    "NEUTRAL",
    "PARAMETERS",
    "DemoSpeaker",
    "Dominance",
    "DynamicVisemeModel",
    "Motion",
    "MouthGeometry",
    "ParameterTrack",
    "ParametricResult",
    "ParametricSynthesizer",
    "PreparedFace",
    "VisemeTarget",
    "contact_sheet",
    "ground_truth_lips",
    "paint_mouth",
    "prepared_face",
    "smooth_closed_curve",
    "tint_lips",
]
