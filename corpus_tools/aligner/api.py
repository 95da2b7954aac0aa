"""The aligner's API: recordings + transcripts → timed units, both stages (DESIGN.md §8).

:func:`align` (one recording), :func:`align_many` (several recordings of one speaker, sharing
the speaker adaptation), :func:`align_audio` (decoded audio), and the naive baseline of the
evaluation (:func:`even_alignment`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from corpus_tools.aligner.chunks import LONG_RECORDING_SECONDS, align_in_chunks
from corpus_tools.aligner.dtw import check_fits, dtw_align
from corpus_tools.aligner.features import (
    SAMPLE_RATE,
    Audio,
    analysis_samples,
    hmm_features,
    load_audio,
    voiced_span,
)
from corpus_tools.aligner.hmm import adapt_alignments
from corpus_tools.aligner.sphinx import POOR_FIT, sphinx_available, sphinx_score
from corpus_tools.aligner.transcript import LetterNames, read_transcript, retime, tidy_bounds
from unitsel.errors import PronunciationError, TextError, UnitselError
from unitsel.speech import target_units
from unitsel.text.utterance import Utterance


def _with_source(error: TextError, source: str | None) -> TextError:
    """The front end's error with the transcript file named first."""
    if source is None:
        return error
    if isinstance(error, PronunciationError):
        return PronunciationError(f"{source}: {error}", error.words)
    return TextError(f"{source}: {error}")


def align_audio(
    audios: Sequence[Audio],
    texts: Sequence[str],
    lang: str,
    *,
    letter_names: LetterNames | None = None,
    adapt: bool = True,
    transcript_sources: Sequence[str | None] | None = None,
    progress: Callable[[int, int], None] | None = None,
    failed: Callable[[int, UnitselError], None] | None = None,
    first_pass: str = "auto",
    notes: Callable[[int, str], None] | None = None,
) -> list[Utterance | None]:
    """Align decoded recordings of one speaker to their texts (both stages).

    Parameters
    ----------
    audios : sequence of Audio
    texts : sequence of str
        One transcript per recording.
    lang : {"zh", "en"}
    letter_names : mapping, optional
        See :func:`~corpus_tools.aligner.dtw.dtw_align`.
    adapt : bool
        Run stage 2 (speaker adaptation over all the recordings) on the recordings that the
        DTW aligned (an alignment of PocketSphinx's is kept as it is: adapting it lowered the
        share of GRID word boundaries within 40 ms from 85 % to 81 %).
    transcript_sources : sequence of str or None, optional
        Where each text came from, for error messages.
    progress : callable, optional
        Called as ``progress(done, total)`` after each recording's stage 1.
    first_pass : {"auto", "sphinx", "dtw"}
        Stage 1: PocketSphinx (:func:`~corpus_tools.aligner.sphinx.sphinx_align`; "auto"
        for English when the ``pocketsphinx`` package is installed), falling back to the DTW
        against espeak-ng (:func:`~corpus_tools.aligner.dtw.dtw_align`) where it finds no
        alignment; or the DTW alone.
    failed : callable, optional
        Called as ``failed(index, error)`` for a recording that cannot be aligned; the others
        are aligned (and adapted) without it, and its entry is None. Without it, the first
        such error is raised.
    notes : callable, optional
        Called as ``notes(index, message)`` for an English recording whose transcript
        probably is not what is said: PocketSphinx finds no alignment of it (the DTW's is
        used), or its words score below :data:`~corpus_tools.aligner.sphinx.POOR_FIT` a frame.
        The alignment is returned all the same.

    Raises
    ------
    TextError, PronunciationError, AlignmentError
        As :func:`align`; the message names the file at fault.
    """
    if len(audios) != len(texts):
        raise ValueError(f"{len(audios)} recordings but {len(texts)} transcripts")
    sources = list(transcript_sources or [None] * len(texts))
    use_sphinx = first_pass == "sphinx" or (
        first_pass == "auto" and lang == "en" and sphinx_available())
    if first_pass == "sphinx" and (lang != "en" or not sphinx_available()):
        raise ValueError("first_pass='sphinx' needs English and the pocketsphinx package")
    first, kept, by_dtw = [], [], []
    for n, (audio, text, source) in enumerate(zip(audios, texts, sources, strict=True)):
        try:
            aligned = rough = fit = None  # fit: PocketSphinx's, of a recording in one piece
            if use_sphinx and audio.duration > LONG_RECORDING_SECONDS:
                rough = dtw_align(audio, text, lang, letter_names=letter_names)
                aligned = align_in_chunks(audio, rough)
            elif use_sphinx:
                check_fits(audio, text, lang, letter_names=letter_names)
                aligned, _, fit = sphinx_score(audio, target_units(text, lang,
                                                                   letter_names=letter_names))
            if aligned is None:
                if use_sphinx and notes is not None:
                    notes(n, "PocketSphinx finds no alignment of the transcript to the speech, so "
                          "the DTW's (less exact) is used: check that the transcript is what is "
                          "said, in the language given")
                aligned = rough or dtw_align(audio, text, lang, letter_names=letter_names)
                by_dtw.append(len(first))
            elif fit is not None and fit < POOR_FIT and notes is not None:
                notes(n, f"the transcript fits the speech poorly (its words score {fit:.0f} a "
                      f"frame, what is said above {POOR_FIT:.0f}): check that it is what is "
                      "said, in the language given")
            first.append(aligned)
            kept.append(n)
        except UnitselError as error:
            if isinstance(error, TextError):
                error = _with_source(error, source)
            if failed is None:
                raise error from None
            failed(n, error)
        if progress is not None:
            progress(n + 1, len(audios))
    if adapt and by_dtw:  # PocketSphinx's alignments train the models, as they are better
        features = [hmm_features(analysis_samples(audios[n]), SAMPLE_RATE) for n in kept]
        adapted = adapt_alignments(first, features)
        for k in by_dtw:
            first[k] = adapted[k]
    out: list[Utterance | None] = [None] * len(audios)
    for n, utterance in zip(kept, first, strict=True):
        out[n] = utterance
    return out


def align_many(
    pairs: Sequence[tuple[str | Path, str | Path]],
    lang: str,
    *,
    letter_names: LetterNames | None = None,
    adapt: bool = True,
    progress: Callable[[int, int], None] | None = None,
    failed: Callable[[int, UnitselError], None] | None = None,
    first_pass: str = "auto",
    notes: Callable[[int, str], None] | None = None,
) -> list[Utterance | None]:
    """Align several recordings of one speaker, each to its transcript; the speaker adaptation
    (stage 2) shares its unit models across all of them, which is worth more the more speech
    they hold (a corpus's recordings together, rather than one by one).

    Parameters
    ----------
    pairs : sequence of (media, transcript)
        As the arguments of :func:`align`.
    lang, letter_names, adapt, progress, first_pass, notes
        See :func:`align_audio` (``notes`` with this list's indices).
    failed : callable, optional
        Called as ``failed(index, error)`` for a pair that cannot be read or aligned; the
        others are aligned together and its entry is None. Without it, the first such error
        is raised (transcripts are all read before any audio).

    Returns
    -------
    list of Utterance (None for a failed pair)
        One per pair, in order.
    """
    def attempt(n: int, read: Callable):
        try:
            return read()
        except UnitselError as error:
            if failed is None:
                raise
            failed(n, error)
            return None

    read = [attempt(n, lambda t=transcript: read_transcript(t))
            for n, (_, transcript) in enumerate(pairs)]
    audios = [attempt(n, lambda m=media: load_audio(m)) if read[n] is not None else None
              for n, (media, _) in enumerate(pairs)]
    kept = [n for n, audio in enumerate(audios) if audio is not None]
    aligned = align_audio([audios[n] for n in kept], [read[n][0] for n in kept], lang,
                          letter_names=letter_names, adapt=adapt,
                          transcript_sources=[read[n][1] for n in kept], progress=progress,
                          first_pass=first_pass,
                          failed=None if failed is None else lambda k, e: failed(kept[k], e),
                          notes=None if notes is None else lambda k, m: notes(kept[k], m))
    out: list[Utterance | None] = [None] * len(pairs)
    for n, utterance in zip(kept, aligned, strict=True):
        out[n] = utterance
    return out


def align(
    media_path: str | Path,
    transcript: str | Path,
    lang: str,
    *,
    letter_names: LetterNames | None = None,
    adapt: bool = True,
    first_pass: str = "auto",
) -> Utterance:
    """Time-align a transcript to the speech of a recording.

    Parameters
    ----------
    media_path : str or Path
        A wav (or any audio file FFmpeg reads) or a video with an audio track.
    transcript : str or Path
        A text file, or the text itself (see the module docstring).
    lang : {"zh", "en"}
    letter_names : mapping, optional
        English pronunciations of one-letter words
        (:data:`~unitsel.text.english.GRID_LETTER_NAMES` for GRID's "zed").
    adapt : bool
        Refine with unit models trained on this recording (stage 2).
    first_pass : {"auto", "sphinx", "dtw"}
        See :func:`align_audio`.

    Returns
    -------
    Utterance
        One unit per target unit of the front end (the labels of
        :func:`~unitsel.text.text_to_utterance`), ``sil`` at both ends covering the
        silence before and after the speech, the units tiling the audio from 0 to its end, and
        the words with their times. ``source`` is the media file.

    Raises
    ------
    TextError, PronunciationError
        A missing or unreadable transcript file, text the front end cannot read, or words it
        cannot pronounce (all named).
    AlignmentError
        Unreadable or silent audio (naming the file), or a transcript that cannot fit it (with
        both durations).
    """
    aligned = align_many([(media_path, transcript)], lang, letter_names=letter_names,
                         adapt=adapt, first_pass=first_pass)[0]
    assert aligned is not None  # without ``failed`` a failure raises
    return aligned


def even_alignment(
    audio: Audio,
    text: str,
    lang: str,
    *,
    letter_names: LetterNames | None = None,
) -> Utterance:
    """The naive baseline of the evaluation (DESIGN.md §8): the target units spread evenly
    between the start and end of the speech
    (:func:`~corpus_tools.aligner.features.voiced_span`), ``sil`` before and after."""
    samples = analysis_samples(audio)
    start, end = voiced_span(samples, SAMPLE_RATE, audio.path)
    template = target_units(text, lang, letter_names=letter_names)
    total = len(samples) / SAMPLE_RATE
    inner = len(template.units) - 2  # time_plan puts sil at both edges
    bounds = np.concatenate([[0.0], np.linspace(start, end, inner + 1), [total]])
    return retime(template, tidy_bounds(bounds, total), audio.path)


__all__ = ["align", "align_audio", "align_many", "even_alignment"]
