"""What a synthesis is asked to say: its inputs read and checked once for every synthesiser
(DESIGN.md §5, §10).

Both :class:`unitsel.synthesizer.Synthesizer` (unit selection) and
:class:`unitsel.parametric.synthesizer.ParametricSynthesizer` (the DVM) take the same inputs and
read them through :func:`read_inputs`, so they accept and refuse the same things with the same
messages.

Where the target units come from (:func:`target_utterance`)
    - ``utterance=``: ready timed units;
    - ``alignment=FILE`` (TextGrid, HTK .lab, JSON, GRID .align), usually with ``audio=FILE``,
      read by :func:`read_checked_alignment` (an empty or inconsistent alignment is an error);
    - ``text=``: with ``no_audio=True`` (or when :mod:`unitsel.speech` is unavailable) the
      duration model gives the times and the video is silent; otherwise espeak-ng speaks the
      text (:func:`unitsel.speech.speak`) and its timings and audio are used. Text with
      an audio file needs an alignment of that audio (``corpus-tools align``).

Audio and alignment lengths (:func:`check_audio_length`)
    The video lasts ``round(end * fps)`` frames, ``end`` being the last unit's end. Audio within
    :data:`AUDIO_TOLERANCE` seconds (or :data:`AUDIO_TOLERANCE_SHARE` of the length, whichever
    is larger) of that is cut or padded to it silently — rounding and trailing silence. A larger
    difference means the audio and the alignment probably do not belong together: an error that
    says by how much, unless ``fit_audio=True`` asks for the padding or cutting anyway.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from unitsel.corpus.clips import output_frame_count
from unitsel.errors import UnitselError
from unitsel.media.audio import AudioTrack
from unitsel.text.utterance import MAX_UTTERANCE_SECONDS, Utterance

if TYPE_CHECKING:
    from unitsel.text.durations import DurationModel

#: Highest output frame rate accepted.
MAX_FPS = 240.0
#: Most frames one synthesis may have (three hours at 60 fps).
MAX_OUTPUT_FRAMES = int(MAX_UTTERANCE_SECONDS * 60)

AUDIO_TOLERANCE = 0.25
"""Audio may differ from the alignment's length by this many seconds ..."""
AUDIO_TOLERANCE_SHARE = 0.05
"""... or by this share of it, whichever is larger, before it is an error."""


@dataclass
class SynthesisInputs:
    """The checked inputs of one synthesis (:func:`read_inputs`).

    Attributes
    ----------
    utterance : Utterance
        The timed target units (at least one).
    audio : AudioTrack or None
        The sound to mux (cut or padded to the video when saved).
    n_frames : int
        Length of the video in frames (:func:`unitsel.render.timewarp.output_frame_count`).
    notes : list of str
        Things the user should hear about (audio fitted to the video).
    """

    utterance: Utterance
    audio: AudioTrack | None
    n_frames: int
    notes: list[str] = field(default_factory=list)


def read_inputs(
    *,
    text: str | None,
    alignment: str | Path | None,
    audio: str | Path | AudioTrack | None,
    utterance: Utterance | None,
    lang: str,
    fps: float,
    no_audio: bool = False,
    fit_audio: bool = False,
    rate: float = 1.0,
    duration_model: Callable[[str], DurationModel | None] | None = None,
) -> SynthesisInputs:
    """The timed units, sound and length of a synthesis, every input checked (module docstring).

    Parameters
    ----------
    text, alignment, utterance
        Exactly one of them: a sentence, a file of timed units, or ready timed units.
    audio : path or AudioTrack, optional
        The sound to mux.
    lang : str
        Language of the input.
    fps : float
        Output frame rate (sets the length in frames).
    no_audio, fit_audio, rate
        As for :meth:`unitsel.synthesizer.Synthesizer.synthesize`.
    duration_model : callable, optional
        ``duration_model(lang)``: the duration model that times text in ``lang`` (None, or no
        callable: the language's default).

    Raises
    ------
    UnitselError
        For missing or conflicting inputs, unreadable audio or alignments, an empty utterance
        and audio whose length does not match (the message says which).
    """
    check_given(text=text, alignment=alignment, utterance=utterance)
    missing = [f"{path}: no such {what} file" for path, what in
               ((alignment, "alignment"), (audio, "audio"))
               if isinstance(path, (str, Path)) and not Path(path).exists()]
    if len(missing) > 1:  # both named at once (one alone: its reader's own message)
        raise UnitselError("; ".join(missing))
    audio_track = open_audio(audio)
    if alignment is not None:
        alignment = read_checked_alignment(alignment, lang)
    utterance, audio_track, what = target_utterance(
        text=text, alignment=alignment, utterance=utterance, audio=audio_track, lang=lang,
        no_audio=no_audio, rate=rate,
        model=None if duration_model is None else duration_model(lang))
    if not len(utterance):
        raise UnitselError("the utterance has no units: nothing to say")
    check_size(utterance, fps, what)
    n_frames = output_frame_count(utterance.end, fps)
    notes = ([] if audio_track is None
             else check_audio_length(audio_track, n_frames / fps, what, fit_audio))
    if alignment is not None and audio is None and not no_audio:
        notes.append("no audio was given with the alignment: the video is silent")
    return SynthesisInputs(utterance, audio_track, n_frames, notes)


def check_size(utterance: Utterance, fps: float, what: str) -> None:
    """Raise before anything is allocated when the video would be absurdly long: more than
    :data:`~unitsel.text.utterance.MAX_UTTERANCE_SECONDS`, or more than
    :data:`MAX_OUTPUT_FRAMES` frames at ``fps`` (the message names the last unit)."""
    end = float(utterance.end)
    last = utterance.units[-1]
    if not end <= MAX_UTTERANCE_SECONDS:
        raise UnitselError(
            f"{what} ends at {end:g} s (its last unit {last.label!r} from {last.start:g} s), "
            f"beyond the limit of {MAX_UTTERANCE_SECONDS / 3600:g} hours for one synthesis; "
            "check the times (or the speaking rate)")
    if not 0 < fps <= MAX_FPS:
        raise UnitselError(f"the frame rate must be in (0, {MAX_FPS:g}] frames per second, "
                           f"got {fps:g}")
    if end * fps > MAX_OUTPUT_FRAMES:
        raise UnitselError(f"{what} lasts {end:g} s: {end * fps:.0f} frames at {fps:g} fps, "
                           f"beyond the limit of {MAX_OUTPUT_FRAMES} frames for one synthesis")


def check_given(*, text: str | None, alignment: str | Path | Utterance | None,
                utterance: Utterance | None) -> None:
    """Raise unless exactly one of ``text``, ``alignment`` and ``utterance`` is given."""
    given = [name for name, value in (("text", text), ("alignment", alignment),
                                      ("utterance", utterance)) if value is not None]
    if len(given) > 1:
        raise UnitselError("give one of text, alignment or utterance, not "
                           f"{' and '.join(given)}")
    if not given:
        raise UnitselError("nothing to say: give a text, an alignment file or an utterance")


def open_audio(audio: str | Path | AudioTrack | None) -> AudioTrack | None:
    """``audio`` as an :class:`~unitsel.media.audio.AudioTrack` (read from a file path)."""
    if audio is None or isinstance(audio, AudioTrack):
        return audio
    return AudioTrack.from_file(audio)


def read_checked_alignment(path: str | Path, lang: str, *, speaker: str | None = None,
                           tier: str | None = None) -> Utterance:
    """The timed units of an alignment file, refused when empty or inconsistent (``speaker``
    and ``tier`` as for :func:`unitsel.alignment.read_alignment`).

    Raises
    ------
    unitsel.errors.AlignmentError
        When the file has no units or :meth:`Utterance.validate` fails (naming the file).
    """
    from unitsel.alignment import read_alignment
    from unitsel.errors import AlignmentError

    chosen = {k: v for k, v in (("speaker", speaker), ("tier", tier)) if v is not None}
    utterance = read_alignment(path, lang, **chosen)
    if not len(utterance):
        raise AlignmentError("the alignment has no units", path=str(path))
    try:
        utterance.validate()
    except ValueError as error:
        raise AlignmentError(str(error), path=str(path)) from None
    return utterance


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


def check_audio_length(audio: AudioTrack, duration: float, what: str, fit: bool) -> list[str]:
    """Raise when the audio's length is far from the video's (module docstring).

    Parameters
    ----------
    audio : AudioTrack
    duration : float
        Length of the video in seconds.
    what : str
        What the times come from, for the message (:func:`target_utterance`).
    fit : bool
        Cut or pad instead of raising.

    Returns
    -------
    list of str
        A note when the audio is fitted to the video; empty when it is close enough.
    """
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
            f"{'trim' if longer else 'pad'} it to {duration:.2f} s with --fit-audio "
            "(fit_audio=True)")
    return [f"audio {audio.source} is {how} than the video: "
            f"{'trimmed' if longer else 'padded with silence'} to {duration:.2f} s"]


def _speak(text: str, lang: str, rate: float, model) -> tuple[Utterance, AudioTrack] | None:
    """espeak-ng's timed units and audio for ``text`` (None when :mod:`unitsel.speech`
    is not installed)."""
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
    "MAX_FPS",
    "MAX_OUTPUT_FRAMES",
    "SynthesisInputs",
    "check_audio_length",
    "check_given",
    "check_size",
    "open_audio",
    "read_checked_alignment",
    "read_inputs",
    "target_utterance",
]
