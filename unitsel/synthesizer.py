"""The synthesis API: target units → selected clips → rendered video (DESIGN.md §5, §10).

::

    from unitsel import Corpus, Synthesizer
    result = Synthesizer(Corpus.open("CORPUS")).synthesize(text="你好")
    result.save("out.mp4"); result.selection.explain(); result.cues

Where the target units come from (:meth:`Synthesizer.synthesize`)
    - ``utterance=``: ready timed units;
    - ``alignment=FILE`` (TextGrid, HTK .lab, JSON, GRID .align), usually with ``audio=FILE``;
    - ``text=``: with ``no_audio=True`` (or when :mod:`unitsel.speech.espeak` is unavailable) the
      corpus's duration model gives the times and the video is silent; otherwise espeak-ng
      speaks the text (:func:`unitsel.speech.espeak.speak`) and its timings and audio are used.
      Text with an audio file needs an alignment of that audio (``corpus-tools align``).

Audio and alignment lengths
    The video lasts ``round(end * fps)`` frames, ``end`` being the last unit's end. Audio within
    :data:`AUDIO_TOLERANCE` seconds (or :data:`AUDIO_TOLERANCE_SHARE` of the length, whichever
    is larger) of that is cut or padded to it silently — rounding and trailing silence. A larger
    difference means the audio and the alignment probably do not belong together: an error that
    says by how much, unless ``fit_audio=True`` asks for the padding or cutting anyway.

Rendering (per output frame, on the fly)
    :func:`unitsel.render.timewarp.time_warp` says which corpus frames, and with what weights, make
    the
    frame; one frame is used as it is, several (a join) are morphed to their weighted in-between
    shape and cross-dissolved (:func:`unitsel.render.morph.morph_layers`); the patch is composited
    onto
    the background frame (:mod:`unitsel.render.background`, :mod:`unitsel.render.composite`) and
    streamed to
    the encoder (:mod:`unitsel.media.encode`). Nothing but the per-frame plan (a few numbers a
    frame)
    is held in memory.

Mouth track (``result.cues``)
    A :class:`unitsel.export.track.MouthTrack`: one cue per target unit
    (:func:`unitsel.export.cues.cues_from_utterance`: ``sil`` cues fill any gap), and per
    output frame the mouth landmarks 48–67 and the lip measures of the shape the frame shows
    (canonical units) — what the cue exporters (``unitsel.export``) write.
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
from unitsel.face.canonical import LOWER_FACE, PatchGeometry, lip_measurements
from unitsel.media.audio import AudioTrack
from unitsel.media.encode import EncodeStats, encode_video, render_ahead, write_frames
from unitsel.render.background import (
    BACKGROUND_SECONDS,
    BackgroundStretch,
    BackgroundTrack,
    choose_background_stretch,
    corpus_background,
    file_background,
)
from unitsel.render.composite import BLENDS, CompositeLayers, Compositor
from unitsel.render.morph import MorphMesh, blend_shapes, morph_layers
from unitsel.render.timewarp import ClipTimes, TimeWarp, output_frame_count, time_warp
from unitsel.select.costs import DEFAULT_ALPHA, DEFAULT_BACKOFF_WEIGHT, CostWeights
from unitsel.select.lattice import corpus_fps, select_units
from unitsel.select.selection import Selection
from unitsel.text.utterance import Utterance

AUDIO_TOLERANCE = 0.25
"""Audio may differ from the alignment's length by this many seconds ..."""
AUDIO_TOLERANCE_SHARE = 0.05
"""... or by this share of it, whichever is larger, before it is an error."""


# --- the result ----------------------------------------------------------------------------------


class FrameRenderer:
    """Renders output frame ``k`` of one synthesis (module docstring)."""

    def __init__(self, corpus, warp: TimeWarp, background: BackgroundTrack, mesh: MorphMesh,
                 compositor: Compositor):
        self.corpus = corpus
        self.warp = warp
        self.background = background
        self.mesh = mesh
        self.compositor = compositor

    def patch(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The canonical patch output frame ``k`` shows (morphed at joins) and its landmarks."""
        rows = self.warp.rows[k]
        used = rows >= 0
        rows = rows[used]
        corpus = self.corpus
        if len(rows) == 1:
            return corpus.patches[rows[0]], corpus.landmarks[rows[0]]
        return morph_layers(self.mesh, corpus.patches[rows], corpus.landmarks[rows],
                            self.warp.weights[k][used])

    def layers(self, k: int) -> CompositeLayers:
        """Output frame ``k`` with its blend weights."""
        patch, shape = self.patch(k)
        bg = self.background.frame(k)
        return self.compositor.composite(bg.image, bg.to_canonical, patch, shape, bg.patch,
                                         bg.landmarks)

    def frame(self, k: int) -> np.ndarray:
        """Output frame ``k`` (RGB, uint8)."""
        return self.layers(k).image


@dataclass
class SynthesisResult:
    """One synthesised utterance, rendered on demand.

    Attributes
    ----------
    utterance : Utterance
        The timed target units.
    selection : Selection
        The chosen clips (``selection.explain()`` prints them).
    cues : MouthTrack
        Cues and the per-frame mouth shape, for the cue exporters.
    fps : float
    n_frames : int
    audio : AudioTrack or None
        The sound muxed by :meth:`save` (cut or padded to the video).
    background : BackgroundTrack
    warp : TimeWarp
        Which corpus frames make each output frame.
    notes : list of str
        Things the user should hear about (audio fitted, background frames without a face).
    timings : dict
        Wall-clock seconds: ``synthesize`` (front end, selection, plan), then ``save``.
    """

    utterance: Utterance
    selection: Selection
    cues: MouthTrack
    fps: float
    n_frames: int
    audio: AudioTrack | None
    background: BackgroundTrack
    warp: TimeWarp
    renderer: FrameRenderer = field(repr=False)
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Length of the video in seconds (``n_frames / fps``)."""
        return self.n_frames / self.fps

    @property
    def join_frames(self) -> np.ndarray:
        """First output frame after every join (where two clips are morphed)."""
        return self.warp.join_frames

    def frames(self) -> Iterator[np.ndarray]:
        """The RGB frames, rendered one at a time."""
        for k in range(self.n_frames):
            yield self.renderer.frame(k)

    def layers(self) -> Iterator[CompositeLayers]:
        """Every frame with its blend weights (``alpha``, ``box``) and colour correction."""
        for k in range(self.n_frames):
            yield self.renderer.layers(k)

    def background_frames(self) -> Iterator[np.ndarray]:
        """The background frames the video is composited onto (RGB, read-only)."""
        for k in range(self.n_frames):
            yield self.background.frame(k).image

    def save(self, path: str | Path | None = None, *, frames_dir: str | Path | None = None,
             progress: Callable[[int], None] | None = None) -> EncodeStats:
        """Render and write the video: an H.264 mp4 with AAC audio at ``path``, or PNG frames
        (and ``audio.wav``) into ``frames_dir``. Written atomically (:mod:`unitsel.media.encode`).

        Parameters
        ----------
        progress : callable, optional
            Called with the number of frames written so far, after each frame.
        """
        if (path is None) == (frames_dir is None):
            raise UnitselError("give either an output file (.mp4) or frames_dir, not "
                               f"{'both' if path is not None else 'neither'}")
        clock = time.perf_counter()
        frames = render_ahead(self.frames())  # rendering beside the encoder, on another core
        try:
            if frames_dir is not None:
                stats = write_frames(frames, frames_dir, self.fps, self.audio,
                                     on_frame=progress)
            else:
                stats = encode_video(frames, path, self.fps, self.audio, on_frame=progress)
        finally:
            frames.close()
        self.timings["save"] = time.perf_counter() - clock
        return stats

    def summary(self) -> str:
        """One line: units, joins, backoffs, frames, and the real-time factor when saved."""
        s = self.selection
        line = (f"{len(s)} units, {s.n_joins} joins, {len(s.backoffs)} backoffs; "
                f"{self.n_frames} frames ({self.duration:.2f} s at {self.fps:g} fps)")
        if "save" in self.timings:
            seconds = self.timings.get("synthesize", 0.0) + self.timings["save"]
            line += (f"; {seconds:.2f} s to make, "
                     f"{self.duration / max(seconds, 1e-9):.1f}x real time")
        return line


# --- the synthesiser -----------------------------------------------------------------------------


class Synthesizer:
    """Make a corpus's speaker say new sentences (module docstring).

    Parameters
    ----------
    corpus : unitsel.corpus.Corpus or path
    fps : float, optional
        Output frame rate; default the corpus's.
    morph_frames : int
        Frames on each side of a join over which the mouth is morphed (0: hard cuts).
    blend : {"feather", "poisson"}
        How the lower face is blended into the background (:mod:`unitsel.render.composite`).
    background : path, optional
        A photo or video of the speaker to composite onto; default the corpus stretch that
        needs the least correction (:func:`unitsel.render.background.choose_background_stretch`).
    alpha, gamma, backoff_weight, prune_to
        The selection's weights (:func:`unitsel.select.lattice.select_units`).
    colour_match : bool
        Match the patch's colour and brightness to the background around the mask.
    background_seconds : float
        Length of the default background stretch.
    geometry : PatchGeometry
        The corpus's patch geometry (read from the corpus; rarely given).
    """

    def __init__(
        self,
        corpus,
        *,
        fps: float | None = None,
        morph_frames: int = 2,
        blend: str = "feather",
        background: str | Path | None = None,
        alpha: float = DEFAULT_ALPHA,
        gamma: float = 0.0,
        backoff_weight: float = DEFAULT_BACKOFF_WEIGHT,
        prune_to: int | None = None,
        colour_match: bool = True,
        background_seconds: float = BACKGROUND_SECONDS,
        geometry: PatchGeometry | None = None,
    ):
        if isinstance(corpus, (str, Path)):
            from unitsel.corpus import Corpus

            corpus = Corpus.open(corpus)
        self.corpus = corpus
        self.fps = float(fps) if fps is not None else corpus_fps(corpus)
        if not (self.fps > 0 and np.isfinite(self.fps)):
            raise UnitselError(f"fps must be a positive number, got {fps!r}")
        if morph_frames < 0:
            raise UnitselError(f"morph_frames must be 0 or more, got {morph_frames}")
        if blend not in BLENDS:
            raise UnitselError(f"blend={blend!r}: use one of {', '.join(BLENDS)}")
        if not background_seconds > 0:
            raise UnitselError(f"background_seconds must be positive, got {background_seconds}")
        try:
            CostWeights(alpha, gamma, backoff_weight)
        except ValueError as error:
            raise UnitselError(str(error)) from None
        if prune_to is not None and prune_to < 1:
            raise UnitselError(f"prune_to must be at least 1 (or None), got {prune_to}")
        self.morph_frames = morph_frames
        self.blend = blend
        self.background = None if background is None else Path(background)
        self.alpha, self.gamma, self.backoff_weight = alpha, gamma, backoff_weight
        self.prune_to = prune_to
        self.background_seconds = float(background_seconds)
        self.geometry = geometry or self._corpus_geometry(corpus)
        self.mesh = MorphMesh.build(self.geometry)
        self.compositor = Compositor(self.geometry, blend, colour_match)
        self._background: BackgroundTrack | None = None
        self._stretch: BackgroundStretch | None = None

    @staticmethod
    def _corpus_geometry(corpus) -> PatchGeometry:
        stored = getattr(corpus, "patch_geometry", None) or {}
        try:
            geometry = PatchGeometry.from_dict(stored) if stored else LOWER_FACE
        except (KeyError, TypeError, ValueError):
            geometry = LOWER_FACE
        if geometry.shape != tuple(corpus.patch_shape):
            raise UnitselError(f"{corpus.path}: patches of {corpus.patch_shape} do not match "
                               f"their stored geometry {geometry.shape}; rebuild the corpus")
        return geometry

    # --- the background (expensive: chosen or tracked once per synthesiser) ---

    @property
    def background_stretch(self) -> BackgroundStretch | None:
        """The corpus stretch used as the default background (None with a background file)."""
        if self.background is None and self._stretch is None:
            self._stretch = choose_background_stretch(self.corpus, self.background_seconds)
        return self._stretch

    def background_track(self) -> BackgroundTrack:
        """The background for this synthesiser's frame rate (tracked or chosen once)."""
        if self._background is None:
            if self.background is None:
                self._background = corpus_background(self.corpus, self.fps,
                                                      self.background_stretch)
            else:
                self._background = file_background(self.background, self.fps, self.geometry)
        return self._background

    def close(self) -> None:
        """Close the background's decoder."""
        if self._background is not None:
            self._background.close()

    # --- synthesis ---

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
    ) -> SynthesisResult:
        """Select clips for an utterance and plan its frames (rendering happens on demand).

        Parameters
        ----------
        text : str, optional
            A sentence in the corpus's language.
        alignment : path, optional
            Timed units (TextGrid, .lab, .json, GRID .align).
        audio : path or AudioTrack, optional
            The sound to mux (a wav, mp3, flac, or a video's audio).
        lang : {"zh", "en"}, optional
            Language of the input; default the corpus's.
        utterance : Utterance, optional
            Ready timed units (instead of text or alignment).
        no_audio : bool
            With ``text``: times from the duration model and no sound, even when espeak-ng is
            available.
        fit_audio : bool
            Cut or pad audio that is much longer or shorter than the units (else an error).
        rate : float
            Speaking-rate factor for ``text`` (2 = twice as fast).

        Raises
        ------
        UnitselError
            For missing or conflicting inputs, unreadable audio, audio whose length does not
            match, selection failures and background problems (the message says which).
        """
        clock = time.perf_counter()
        lang = lang or self.corpus.language
        notes: list[str] = []
        given = [name for name, value in (("text", text), ("alignment", alignment),
                                          ("utterance", utterance)) if value is not None]
        if len(given) > 1:
            raise UnitselError("give one of text, alignment or utterance, not "
                               f"{' and '.join(given)}")
        if not given:
            raise UnitselError("nothing to say: give a text, an alignment file or an utterance")
        audio_track = self._audio(audio)
        if alignment is not None:
            alignment = self._read_alignment(alignment, lang)
        utterance, audio_track, what = target_utterance(
            text=text, alignment=alignment, utterance=utterance, audio=audio_track, lang=lang,
            no_audio=no_audio, rate=rate, model=self._duration_model(lang))
        if not len(utterance):
            raise UnitselError("the utterance has no units: nothing to say")

        n_frames = output_frame_count(utterance.end, self.fps)
        if audio_track is not None:
            notes.extend(_check_audio(audio_track, n_frames / self.fps, what, fit_audio))
        selection = select_units(self.corpus, utterance, alpha=self.alpha, gamma=self.gamma,
                                 backoff_weight=self.backoff_weight, prune_to=self.prune_to)
        result = self.render(utterance, selection, audio_track)
        result.notes[:0] = notes
        result.timings["synthesize"] = time.perf_counter() - clock
        return result

    def render(self, utterance: Utterance, selection: Selection,
               audio: AudioTrack | None = None) -> SynthesisResult:
        """The result of a selection made elsewhere (baselines, sweeps over one lattice): the
        time-warp, mouth track, background and frame renderer :meth:`synthesize` uses after
        its search, so the frames are exactly what it would render for that selection.

        ``audio`` is muxed as given (cut or padded to the video; no length check).
        """
        n_frames = output_frame_count(utterance.end, self.fps)
        warp = self._time_warp(utterance, selection, n_frames)
        background = self.background_track()
        if background.fps != self.fps:
            background = background.with_fps(self.fps)
        cues = self._mouth_track(utterance, warp)
        renderer = FrameRenderer(self.corpus, warp, background, self.mesh, self.compositor)
        return SynthesisResult(utterance=utterance, selection=selection, cues=cues,
                               fps=self.fps, n_frames=n_frames, audio=audio,
                               background=background, warp=warp, renderer=renderer,
                               notes=list(background.notes), timings={})

    # --- steps ---

    def _duration_model(self, lang: str):
        return self.corpus.duration_model if lang == self.corpus.language else None

    @staticmethod
    def _audio(audio) -> AudioTrack | None:
        if audio is None or isinstance(audio, AudioTrack):
            return audio
        return AudioTrack.from_file(audio)

    @staticmethod
    def _read_alignment(path: str | Path, lang: str) -> Utterance:
        from unitsel.alignment import read_alignment
        from unitsel.errors import AlignmentError

        utterance = read_alignment(path, lang)
        if not len(utterance):
            raise AlignmentError("the alignment has no units", path=str(path))
        try:
            utterance.validate()
        except ValueError as error:
            raise AlignmentError(str(error), path=str(path)) from None
        return utterance

    def _time_warp(self, utterance: Utterance, selection: Selection, n_frames: int) -> TimeWarp:
        return time_warp(
            starts=np.array([u.start for u in utterance.units]),
            ends=np.array([u.end for u in utterance.units]),
            clips=ClipTimes.from_corpus(self.corpus, selection.clips),
            run_of_unit=np.array([u.run for u in selection.units]),
            n_frames=n_frames, fps=self.fps, morph_frames=self.morph_frames)

    def _mouth_track(self, utterance: Utterance, warp: TimeWarp) -> MouthTrack:
        landmarks = self.corpus.landmarks
        shapes = np.empty((warp.n_frames, 68, 2))
        for k in range(warp.n_frames):
            used = warp.rows[k] >= 0
            rows = warp.rows[k][used]
            shapes[k] = (landmarks[rows[0]] if len(rows) == 1 else
                         blend_shapes(landmarks[rows], warp.weights[k][used]))
        return MouthTrack(language=utterance.language, fps=self.fps,
                          cues=cues_from_utterance(utterance),
                          mouth=shapes[:, 48:68].astype(np.float32),
                          lips=lip_measurements(shapes))


def target_utterance(
    *,
    text: str | None,
    alignment: Utterance | None,
    utterance: Utterance | None,
    audio: AudioTrack | None,
    lang: str,
    no_audio: bool = False,
    rate: float = 1.0,
    model=None,
) -> tuple[Utterance, AudioTrack | None, str]:
    """The timed target units of a synthesis and the sound that goes with them.

    Text is spoken by espeak-ng (its timings and audio) unless ``no_audio``, or espeak-ng is
    not installed, when the duration model times it. Returns ``(utterance, audio, what)`` with
    ``what`` naming the source of the times for error messages.
    """
    if alignment is not None:
        return alignment, audio, f"the alignment {alignment.source or ''}".rstrip()
    if text is None:
        return utterance, audio, "the units"
    if audio is not None:
        raise UnitselError(
            "text with an audio file needs the audio's alignment: make one with "
            "`corpus-tools align AUDIO TRANSCRIPT -o OUT.TextGrid` and give it as the "
            "alignment (or leave the audio out to have the text spoken)")
    if not rate > 0:
        raise UnitselError(f"rate must be a positive number, got {rate}")
    spoken = None if no_audio else _speak(text, lang, rate, model)
    if spoken is not None:
        return spoken[0], spoken[1], "the spoken text"
    from unitsel.text import text_to_utterance

    return text_to_utterance(text, lang, rate=rate, model=model), None, "the units"


def _check_audio(audio: AudioTrack, duration: float, what: str, fit: bool) -> list[str]:
    """Raise when the audio's length is far from the video's (module docstring)."""
    difference = audio.duration - duration
    tolerance = max(AUDIO_TOLERANCE, AUDIO_TOLERANCE_SHARE * duration)
    if abs(difference) <= tolerance:
        return []
    longer = difference > 0
    how = f"{abs(difference):.2f} s {'longer' if longer else 'shorter'}"
    if not fit:
        raise UnitselError(
            f"the audio {audio.source} lasts {audio.duration:.2f} s but {what} ends at "
            f"{duration:.2f} s: the audio is {how}; check that they belong together, or "
            f"{'trim' if longer else 'pad'} it to the video with --fit-audio (fit_audio=True)")
    return [f"audio {audio.source} is {how} than the video: "
            f"{'trimmed' if longer else 'padded with silence'} to {duration:.2f} s"]


def _speak(text: str, lang: str, rate: float, model) -> tuple[Utterance, AudioTrack] | None:
    """espeak-ng's timed units and audio for ``text`` (None when :mod:`unitsel.speech.espeak` is not
    installed)."""
    try:
        from unitsel.speech import speak
    except ImportError:
        return None
    try:
        speech = speak(text, lang, rate=rate, model=model)
    except OSError as error:  # the espeak-ng library or its data could not be loaded
        raise UnitselError(f"espeak-ng could not speak the text ({error}); synthesise without "
                           "audio (--no-audio, no_audio=True)") from None
    except ValueError as error:
        if isinstance(error, UnitselError):
            raise
        raise UnitselError(str(error)) from None
    return speech.utterance, AudioTrack.from_samples(speech.samples, speech.sample_rate)


__all__ = [
    "AUDIO_TOLERANCE",
    "AUDIO_TOLERANCE_SHARE",
    "FrameRenderer",
    "SynthesisResult",
    "Synthesizer",
    "target_utterance",
]
