"""The parametric baseline: the seed's WB-DVM rendered on the demo speaker (DESIGN.md §7).

``unitsel synth --method dvm`` (and ``unitsel say --method dvm``) use this instead of unit
selection: the dynamic viseme model turns the timed units into mouth parameters per frame and the
demo speaker (the astronaut photo) is warped to them. No corpus is needed. The inputs are read
and checked as for unit selection (:func:`unitsel.synthesis.inputs.read_inputs`), and the result
keeps the same contract (:class:`unitsel.synthesis.result.VideoResult`: ``save``, ``frames``,
``cues``, ``summary``, ``notes``, ``timings``).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from unitsel.export.cues import cues_from_utterance
from unitsel.export.track import MouthTrack
from unitsel.face.canonical import MEAN_SHAPE
from unitsel.media.audio import AudioTrack
from unitsel.parametric.demo_speaker import DemoSpeaker
from unitsel.parametric.dvm import DynamicVisemeModel, ParameterTrack
from unitsel.parametric.mouth_geometry import MouthGeometry
from unitsel.synthesis.inputs import read_inputs
from unitsel.synthesis.result import VideoResult
from unitsel.text.utterance import Utterance

DEMO_FPS = 25.0
"""The demo speaker's frame rate unless another is asked for."""


@dataclass
class ParametricResult(VideoResult):
    """One utterance synthesised by the DVM on the demo speaker, rendered on demand.

    The contract of :class:`unitsel.synthesis.result.VideoResult`, and:

    Attributes
    ----------
    track : ParameterTrack
        The DVM's mouth parameters per frame.
    speaker : DemoSpeaker
        Renders them.
    """

    track: ParameterTrack
    speaker: DemoSpeaker = field(repr=False)

    def frames(self) -> Iterator[np.ndarray]:
        """The RGB frames of the demo speaker, rendered one at a time."""
        return self.speaker.render(self.track)

    def describe(self) -> str:
        """The number of units and the method (the start of :meth:`summary`)."""
        return f"{len(self.utterance)} units, parametric (WB-DVM on the demo speaker)"


class ParametricSynthesizer:
    """Text or an alignment → the demo speaker moved by the WB-DVM.

    Parameters
    ----------
    lang : {"zh", "en"}
    fps : float
        Output frame rate (the demo speaker's 25 by default).
    seed : int
        Seeds the demo speaker's head motion and blinks.
    """

    def __init__(self, lang: str = "zh", *, fps: float | None = None, seed: int = 0):
        self.lang = lang
        self.fps = float(fps or DEMO_FPS)
        self.model = DynamicVisemeModel(lang)
        self.speaker = DemoSpeaker(seed=seed)
        self._mouth = MouthGeometry.from_rest(MEAN_SHAPE)

    def synthesize(
        self,
        text: str | None = None,
        alignment: str | Path | None = None,
        audio: str | Path | AudioTrack | None = None,
        lang: str | None = None,
        utterance: Utterance | None = None,
        *,
        no_audio: bool = False,
        fit_audio: bool = False,
        rate: float = 1.0,
    ) -> ParametricResult:
        """The same inputs, checks and errors as
        :meth:`unitsel.synthesizer.Synthesizer.synthesize` (text is timed by the language's
        default duration model when it is not spoken)."""
        clock = time.perf_counter()
        lang = lang or self.lang
        inputs = read_inputs(text=text, alignment=alignment, audio=audio, utterance=utterance,
                             lang=lang, fps=self.fps, no_audio=no_audio, fit_audio=fit_audio,
                             rate=rate)
        utterance, n_frames = inputs.utterance, inputs.n_frames
        model = self.model if lang == self.lang else DynamicVisemeModel(lang)
        track = model.track(utterance, self.fps, n_frames)
        mouth = np.stack([self._mouth.landmarks(p)[48:68] for p in track.values])
        cues = MouthTrack(language=lang, fps=self.fps, cues=cues_from_utterance(utterance),
                          mouth=mouth.astype(np.float32), lips=track.lips().astype(np.float32))
        result = ParametricResult(utterance=utterance, cues=cues, fps=track.fps,
                                  n_frames=track.n_frames, audio=inputs.audio, track=track,
                                  speaker=self.speaker, notes=inputs.notes)
        result.timings["synthesize"] = time.perf_counter() - clock
        return result


__all__ = ["DEMO_FPS", "ParametricResult", "ParametricSynthesizer"]
