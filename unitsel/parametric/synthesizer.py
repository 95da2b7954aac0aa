"""The parametric baseline: the seed's WB-DVM rendered on the demo speaker (DESIGN.md §7).

``unitsel synth --method dvm`` (and ``unitsel say --method dvm``) use this instead of unit
selection: the dynamic viseme model turns the timed units into mouth parameters per frame and the
demo speaker (the astronaut photo) is warped to them. No corpus is needed. The result has the
same surface as :class:`unitsel.synthesizer.SynthesisResult` where the CLI needs it (``save``,
``frames``, ``cues``, ``summary``, ``notes``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from unitsel.errors import UnitselError
from unitsel.export.cues import cues_from_utterance
from unitsel.export.track import MouthTrack
from unitsel.face.canonical import MEAN_SHAPE
from unitsel.media.encode import AudioTrack, EncodeStats, encode_video, write_frames
from unitsel.parametric.demo_speaker import DemoSpeaker
from unitsel.parametric.dvm import DynamicVisemeModel, ParameterTrack
from unitsel.parametric.mouth_geometry import MouthGeometry
from unitsel.render.timewarp import output_frame_count
from unitsel.synthesizer import _check_audio, target_utterance
from unitsel.text.utterance import Utterance

DEMO_FPS = 25.0


@dataclass
class ParametricResult:
    """One utterance synthesised by the DVM on the demo speaker, rendered on demand."""

    utterance: Utterance
    track: ParameterTrack
    cues: MouthTrack
    audio: AudioTrack | None
    speaker: DemoSpeaker = field(repr=False)
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def fps(self) -> float:
        return self.track.fps

    @property
    def n_frames(self) -> int:
        return self.track.n_frames

    @property
    def duration(self) -> float:
        return self.n_frames / self.fps

    def frames(self) -> Iterator[np.ndarray]:
        """The RGB frames of the demo speaker, rendered one at a time."""
        return self.speaker.render(self.track)

    def save(self, path: str | Path | None = None, *, frames_dir: str | Path | None = None,
             progress: Callable[[int], None] | None = None) -> EncodeStats:
        """Write an H.264 mp4 (AAC audio when there is sound) or PNG frames (atomically)."""
        if (path is None) == (frames_dir is None):
            raise UnitselError("give either an output file (.mp4) or frames_dir")
        clock = time.perf_counter()
        if frames_dir is not None:
            stats = write_frames(self.frames(), frames_dir, self.fps, self.audio,
                                 on_frame=progress)
        else:
            stats = encode_video(self.frames(), path, self.fps, self.audio, on_frame=progress)
        self.timings["save"] = time.perf_counter() - clock
        return stats

    def summary(self) -> str:
        line = (f"{len(self.utterance)} units, parametric (WB-DVM on the demo speaker); "
                f"{self.n_frames} frames ({self.duration:.2f} s at {self.fps:g} fps)")
        if "save" in self.timings:
            seconds = self.timings.get("synthesize", 0.0) + self.timings["save"]
            speed = self.duration / max(seconds, 1e-9)
            line += f"; {seconds:.2f} s to make, {speed:.1f}x real time"
        return line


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
        """The same inputs as :meth:`unitsel.synthesizer.Synthesizer.synthesize`."""
        clock = time.perf_counter()
        lang = lang or self.lang
        if sum(x is not None for x in (text, alignment, utterance)) != 1:
            raise UnitselError("give exactly one of text, alignment or utterance")
        audio_track = (audio if isinstance(audio, AudioTrack) or audio is None
                       else AudioTrack.from_file(audio))
        if alignment is not None:
            from unitsel.alignment import read_alignment

            alignment = read_alignment(alignment, lang)
        utterance, audio_track, what = target_utterance(
            text=text, alignment=alignment, utterance=utterance, audio=audio_track, lang=lang,
            no_audio=no_audio, rate=rate)
        if not len(utterance):
            raise UnitselError("the utterance has no units: nothing to say")
        n_frames = output_frame_count(utterance.end, self.fps)
        notes = [] if audio_track is None else _check_audio(audio_track, n_frames / self.fps,
                                                            what, fit_audio)
        model = self.model if lang == self.lang else DynamicVisemeModel(lang)
        track = model.track(utterance, self.fps, n_frames)
        mouth = np.stack([self._mouth.landmarks(p)[48:68] for p in track.values])
        cues = MouthTrack(language=lang, fps=self.fps, cues=cues_from_utterance(utterance),
                          mouth=mouth.astype(np.float32), lips=track.lips().astype(np.float32))
        result = ParametricResult(utterance, track, cues, audio_track, self.speaker, notes)
        result.timings["synthesize"] = time.perf_counter() - clock
        return result


__all__ = ["DEMO_FPS", "ParametricResult", "ParametricSynthesizer"]
