"""Long recordings: PocketSphinx's alignment chunk by chunk, cut at confident pauses (DESIGN.md
§8).

PocketSphinx aligns a whole recording in one search whose time and memory grow faster than
its length (3 minutes of GRID took 760 MB; the word search alone 9 s for 3 minutes, 41 s
for 9). A recording longer than
:data:`LONG_RECORDING_SECONDS` is first aligned by the DTW against espeak-ng (linear: a band of
at most :data:`~corpus_tools.aligner.dtw.BAND_MAX_FRAMES` frames), which puts the pauses it
finds in the audio at word boundaries (:func:`~corpus_tools.aligner.dtw.place_pauses`); it is
cut in the middle of pauses of at least :data:`CUT_PAUSE_SECONDS`, one at least every
:data:`CHUNK_SECONDS` (:func:`chunk_cuts`), and each chunk, with the words the DTW put in it, is
aligned by PocketSphinx (:func:`align_in_chunks`). A chunk it cannot align, or aligns with a
word longer than :data:`MAX_WORD_SECONDS` or a word within :data:`EDGE_SILENCE_SECONDS` of a
cut, has the wrong words (the DTW put one on the wrong side of the cut): the splits up to
:data:`SHIFT_WORDS` either side are tried and the best-scoring that looks right kept; when
none does, it is aligned again together with the chunk before it (the first, with the one
after). Time and memory grow linearly with the length as
long as the chunks hold.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from corpus_tools.aligner.features import SAMPLE_RATE, Audio, analysis_samples
from corpus_tools.aligner.sphinx import sphinx_score
from corpus_tools.aligner.transcript import retime, tidy_bounds
from unitsel.text.inventory import SIL
from unitsel.text.utterance import Utterance, Word

#: Recordings longer than this (s) are aligned in chunks.
LONG_RECORDING_SECONDS = 120.0
#: A chunk is cut at the first confident pause after this many seconds.
CHUNK_SECONDS = 45.0
#: A pause (s) at least this long between two words is a confident place to cut.
CUT_PAUSE_SECONDS = 0.3
#: A chunk whose alignment has a word longer than this (s) had the wrong words (the DTW put
#: a word on the wrong side of a cut): it is aligned again together with the next chunk.
MAX_WORD_SECONDS = 1.5
#: ... and so does one whose first word starts, or last word ends, closer than this (s) to a
#: cut (in the middle of a pause).
EDGE_SILENCE_SECONDS = 0.1
#: Word splits tried at each cut: the DTW's and this many words either side of it.
SHIFT_WORDS = 1


def chunk_cuts(rough: Utterance, chunk_seconds: float | None = None) -> list[int]:
    """Indices of the inner ``sil`` units of ``rough`` to cut in: the first of at least
    :data:`CUT_PAUSE_SECONDS` once ``chunk_seconds`` (default :data:`CHUNK_SECONDS`) have
    passed since the last cut."""
    chunk_seconds = CHUNK_SECONDS if chunk_seconds is None else chunk_seconds
    cuts, since = [], 0.0
    for k, unit in enumerate(rough.units[1:-1], start=1):
        if (unit.label == SIL and unit.duration >= CUT_PAUSE_SECONDS
                and unit.start - since >= chunk_seconds):
            cuts.append(k)
            since = unit.end
    return cuts


def _piece(rough: Utterance, first: int, stop: int) -> Utterance:
    """The template of words ``first <= w < stop`` of ``rough`` (``sil`` at both ends, the words
    numbered from 0)."""
    sil = rough.units[0]
    units = [sil] + [u for u in rough.units if u.word is not None and first <= u.word < stop]
    units.append(sil)
    renumbered = tuple(u if u.word is None else replace(u, word=u.word - first) for u in units)
    words = tuple(Word(w.text, 0.0, 0.0, w.pronunciation) for w in rough.words[first:stop])
    return Utterance(rough.language, renumbered, words, rough.source)


def align_in_chunks(audio: Audio, rough: Utterance) -> Utterance | None:
    """PocketSphinx's alignment of ``rough``'s units, chunk by chunk (module docstring).

    Parameters
    ----------
    audio : Audio
    rough : Utterance
        The DTW's alignment of the whole recording (its pauses at word boundaries).

    Returns
    -------
    Utterance or None
        ``rough``'s units and words retimed, with the pauses PocketSphinx found; None when
        a chunk finds no alignment (the caller keeps ``rough``).
    """
    samples = analysis_samples(audio)
    total = len(samples) / SAMPLE_RATE
    cuts = chunk_cuts(rough)
    edges = [0.0] + [0.5 * (rough.units[k].start + rough.units[k].end) for k in cuts] + [total]
    # the first word after each cut
    firsts = [0] + [next(u.word for u in rough.units[k:] if u.word is not None) for k in cuts]
    stops = [*firsts[1:], len(rough.words)]
    n = len(edges) - 1

    def attempt(i: int, j: int, first: int, stop: int) -> tuple[Utterance | None, float]:
        """Chunks i..j-1 with words first..stop-1, and its score (None when that fails or
        does not look right)."""
        lo, hi = round(edges[i] * SAMPLE_RATE), round(edges[j] * SAMPLE_RATE)
        if stop <= first:
            return None, -np.inf
        piece, score, _ = sphinx_score(Audio(samples[lo:hi], SAMPLE_RATE, audio.path),
                                       _piece(rough, first, stop))
        if piece is None or max(w.end - w.start for w in piece.words) > MAX_WORD_SECONDS:
            return None, -np.inf
        # cut in the middle of a pause, a chunk starts and ends in silence
        if (i > 0 and piece.words[0].start < EDGE_SILENCE_SECONDS) or (
                j < n and piece.words[-1].end > piece.end - EDGE_SILENCE_SECONDS):
            return None, -np.inf
        return piece, score

    done: list[tuple[int, int, int, Utterance]] = []
    i, first = 0, 0
    while i < n:
        j = i + 1
        while True:
            stop = stops[j - 1]
            piece, _ = attempt(i, j, first, stop)
            if piece is None and j < n:
                # the DTW may have put a word on the wrong side of the cut: the best-scoring
                # of the splits up to SHIFT_WORDS either side of its split
                tries = [(attempt(i, j, first, stop + d), stop + d)
                         for s in range(1, SHIFT_WORDS + 1) for d in (-s, s)]
                (piece, _), stop = max(tries, key=lambda t: t[0][1])
            if piece is not None:
                break
            if done:  # take in the chunk before (or, first, after) and try again
                i, first = done[-1][0], done[-1][1]
                done.pop()
            elif j < n:
                j += 1
            else:
                return None
        done.append((i, first, stop, piece))
        i, first = j, stop
    units, starts = [], []
    for i, first, _, piece in done:
        a = edges[i]
        for unit in piece.units:
            if unit.label == SIL and units and units[-1].label == SIL:
                continue  # the pause at a cut: one unit
            units.append(unit if unit.word is None else replace(unit, word=unit.word + first))
            starts.append(unit.start + a)
    result = Utterance(rough.language, tuple(units), rough.words, rough.source)
    return retime(result, tidy_bounds(np.append(starts, total), total), audio.path)


__all__ = ["CHUNK_SECONDS", "CUT_PAUSE_SECONDS", "EDGE_SILENCE_SECONDS", "LONG_RECORDING_SECONDS",
           "MAX_WORD_SECONDS", "SHIFT_WORDS", "align_in_chunks", "chunk_cuts"]
