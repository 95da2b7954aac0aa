"""Stage 1 of the aligner: DTW against espeak-ng's speech of the transcript (DESIGN.md §8).

The transcript is spoken by espeak-ng (:func:`unitsel.speech.espeak.speak`) at the speaking
rate that makes its speech as long as the recording's, in a female voice for a high-pitched
speaker; the two are matched frame by frame with dynamic time warping, and every unit boundary
is carried from the synthetic clock to the real one (:func:`dtw_align`).

The warping (:func:`dtw_path`): numba, cosine distance, steps (1, 1), (1, 0), (0, 1) of equal
weight, inside a Sakoe–Chiba band around the diagonal scaled by the length ratio; above
:data:`MAX_DIRECT_CELLS` cells coarse to fine (frames averaged in fours inside the band, then a
full-resolution pass within :data:`FINE_RADIUS` frames of that path), so time and memory grow
linearly with the length.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numba
import numpy as np
from scipy.signal import resample_poly

from corpus_tools.aligner.features import (
    HOP_SECONDS,
    SAMPLE_RATE,
    VOICED_RUN,
    Audio,
    alignment_features,
    analysis_samples,
    cepstra,
    match_noise,
    mel_energies,
    pause_frames,
    speaker_pitch,
    voice_variant,
    voiced_span,
)
from corpus_tools.aligner.transcript import LetterNames, retime, tidy_bounds
from unitsel.errors import AlignmentError
from unitsel.speech import DEFAULT_WPM, MAX_WPM, MIN_WPM, Speech, speak
from unitsel.text.inventory import SIL, get_language
from unitsel.text.utterance import Utterance

#: A transcript whose synthetic speech is this many times longer or shorter than the speech in
#: the recording is rejected.
MAX_LENGTH_RATIO = 3.0
#: The synthetic speech is re-spoken at a matching rate when its length is off by more than this.
RATE_TOLERANCE = 0.08
#: Silence around the speech included in the DTW (s).
EDGE_MARGIN = 0.25
#: Sakoe–Chiba band half-width: this fraction of the longer sequence, at least BAND_MIN_FRAMES.
BAND_FRACTION = 0.15
BAND_MIN_FRAMES = 150
#: ... and at most this many frames (60 s), so that a long recording costs linear time.
BAND_MAX_FRAMES = 6000
#: Weight of a diagonal step's cost: 1 makes a diagonal move cheaper than a horizontal plus a
#: vertical one, which keeps the path near the diagonal where the features are ambiguous.
DIAGONAL_WEIGHT = 1.0
#: Cost weight of holding a synthetic frame through a pause of the recording (dtw_path).
PAUSE_WEIGHT = 0.3
#: A pause of the recording this far (s) from a word boundary of the DTW's is given to it.
PAUSE_REACH = 0.5
#: Above this many cells the banded DTW goes coarse to fine.
MAX_DIRECT_CELLS = 4_000_000
COARSE_FACTOR = 4
FINE_RADIUS = 12


# --- dynamic time warping ---------------------------------------------------------------------


@numba.njit(cache=True)
def _windowed_dtw(x, y, lo, hi, diagonal_weight, y_weight):  # pragma: no cover - compiled
    """DTW of x (n, d) against y (m, d), rows of unit length, cosine distance, with row i
    restricted to columns lo[i] <= j < hi[i]; steps (1, 1) (cost times ``diagonal_weight``),
    (1, 0) and (0, 1) (cost times ``y_weight[j]``). Returns the path as (i, j) arrays."""
    n, m, d = x.shape[0], y.shape[0], x.shape[1]
    width = 0
    for i in range(n):
        width = max(width, hi[i] - lo[i])
    steps = np.full((n, width), -1, np.int8)  # 0 diagonal, 1 from (i-1, j), 2 from (i, j-1)
    previous = np.full(width, np.inf)
    current = np.full(width, np.inf)
    for i in range(n):
        current[:] = np.inf
        for j in range(lo[i], hi[i]):
            cost = 1.0  # cosine distance of unit-length rows
            for k in range(d):
                cost -= x[i, k] * y[j, k]
            if i == 0 and j == 0:
                current[0] = cost
                steps[0, 0] = 0
                continue
            best = np.inf
            step = -1
            if i > 0 and lo[i - 1] <= j - 1 < hi[i - 1]:
                value = previous[j - 1 - lo[i - 1]] + diagonal_weight * cost
                if value < best:
                    best, step = value, 0
            if i > 0 and lo[i - 1] <= j < hi[i - 1]:
                value = previous[j - lo[i - 1]] + cost
                if value < best:
                    best, step = value, 1
            if j > lo[i]:
                value = current[j - 1 - lo[i]] + y_weight[j] * cost
                if value < best:
                    best, step = value, 2
            current[j - lo[i]] = best
            steps[i, j - lo[i]] = step
        previous, current = current, previous
    path_i = np.empty(n + m, np.int64)
    path_j = np.empty(n + m, np.int64)
    i, j, count = n - 1, m - 1, 0
    while True:
        path_i[count], path_j[count] = i, j
        count += 1
        if i == 0 and j == 0:
            break
        step = steps[i, j - lo[i]]
        if step == 0:
            i, j = i - 1, j - 1
        elif step == 1:
            i -= 1
        elif step == 2:
            j -= 1
        else:
            break  # unreachable cell: cannot happen with a connected window
    return path_i[:count][::-1].copy(), path_j[:count][::-1].copy()


def _band(n: int, m: int, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Sakoe–Chiba window: ±radius columns around the diagonal scaled by m / n."""
    centre = np.arange(n) * ((m - 1) / max(n - 1, 1))
    lo = np.clip(np.floor(centre - radius), 0, m - 1).astype(np.int64)
    hi = np.clip(np.ceil(centre + radius) + 1, 1, m).astype(np.int64)
    lo[0], hi[-1] = 0, m
    return lo, hi


def _window_around(path_i: np.ndarray, path_j: np.ndarray, n: int, m: int, factor: int,
                   radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Full-resolution window: the coarse path's cells scaled by ``factor``, widened by
    ``radius`` frames."""
    lo = np.full(n, m, np.int64)
    hi = np.zeros(n, np.int64)
    for ci, cj in zip(path_i, path_j, strict=True):
        r0, r1 = ci * factor, min(n, (ci + 1) * factor)
        c0, c1 = cj * factor, min(m, (cj + 1) * factor)
        lo[r0:r1] = np.minimum(lo[r0:r1], c0)
        hi[r0:r1] = np.maximum(hi[r0:r1], c1)
    lo = np.maximum(0, lo - radius)
    hi = np.minimum(m, hi + radius)
    lo = np.minimum.accumulate(lo[::-1])[::-1]  # non-decreasing from the right
    hi = np.maximum.accumulate(hi)
    lo[0], hi[-1] = 0, m
    return lo, hi


def _average_frames(features: np.ndarray, factor: int) -> np.ndarray:
    n = math.ceil(len(features) / factor)
    padded = np.pad(features, ((0, n * factor - len(features)), (0, 0)), mode="edge")
    return np.ascontiguousarray(padded.reshape(n, factor, -1).mean(axis=1))


def _unit_rows(features: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(features, axis=1, keepdims=True)
    return np.ascontiguousarray(features / np.maximum(norms, 1e-12), dtype=np.float64)


def dtw_path(x: np.ndarray, y: np.ndarray, y_pause: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Warping path between feature sequences ``x`` (n, d) and ``y`` (m, d).

    A Sakoe–Chiba band of ±max(:data:`BAND_MIN_FRAMES`, :data:`BAND_FRACTION` · max(n, m))
    frames (at most :data:`BAND_MAX_FRAMES`) around the diagonal scaled by m / n; above
    :data:`MAX_DIRECT_CELLS` cells, coarse to fine (see the module docstring). ``y_pause``
    (bool per ``y`` frame) marks pauses of the recording: an ``x`` frame holds through them
    at :data:`PAUSE_WEIGHT` of the cost, so a pause the transcript does not mark is passed
    over between two words rather than swallowed by one.

    Returns
    -------
    path_i, path_j : ndarray of int
        Matched frame indices, both non-decreasing, from (0, 0) to (n - 1, m - 1).
    """
    x, y = _unit_rows(x), _unit_rows(y)
    n, m = len(x), len(y)
    weight = np.ones(m) if y_pause is None else np.where(y_pause[:m], PAUSE_WEIGHT, 1.0)
    radius = max(BAND_MIN_FRAMES, min(BAND_MAX_FRAMES, round(BAND_FRACTION * max(n, m))))
    if n * min(m, 2 * radius + 1) <= MAX_DIRECT_CELLS:
        lo, hi = _band(n, m, radius)
        return _windowed_dtw(x, y, lo, hi, DIAGONAL_WEIGHT, weight)
    xc, yc = _average_frames(x, COARSE_FACTOR), _average_frames(y, COARSE_FACTOR)
    lo, hi = _band(len(xc), len(yc), max(BAND_MIN_FRAMES, math.ceil(radius / COARSE_FACTOR)))
    coarse_weight = _average_frames(weight[:, None], COARSE_FACTOR)[:, 0]
    coarse_i, coarse_j = _windowed_dtw(_unit_rows(xc), _unit_rows(yc), lo, hi,
                                      DIAGONAL_WEIGHT, coarse_weight)
    lo, hi = _window_around(coarse_i, coarse_j, n, m, COARSE_FACTOR, FINE_RADIUS)
    return _windowed_dtw(x, y, lo, hi, DIAGONAL_WEIGHT, weight)


def frame_map(path_i: np.ndarray, path_j: np.ndarray, n: int) -> np.ndarray:
    """For each ``x`` frame of a warping path (:func:`dtw_path`), the mean ``y`` frame matched
    to it.

    Parameters
    ----------
    path_i, path_j : ndarray of int
        The path.
    n : int
        Frames of ``x``.

    Returns
    -------
    ndarray, shape (n,), float
    """
    sums = np.bincount(path_i, weights=path_j, minlength=n)
    counts = np.bincount(path_i, minlength=n)
    return sums / np.maximum(counts, 1)


# --- stage 1: DTW against synthetic speech ----------------------------------------------------


def _speech_span(utterance: Utterance) -> tuple[float, float]:
    """Start of the first and end of the last unit that is not ``sil``."""
    spoken = [u for u in utterance.units if u.label != SIL]
    return spoken[0].start, spoken[-1].end


def _clip_rate(rate: float) -> float:
    return min(max(rate, MIN_WPM / DEFAULT_WPM), MAX_WPM / DEFAULT_WPM)


def _matching_rate(text: str, lang: str, real_seconds: float, source: str | None,
                   letter_names: LetterNames | None) -> float:
    """The speaking rate at which espeak-ng's speech of ``text`` lasts ``real_seconds``.

    Raises
    ------
    AlignmentError
        When the two lengths differ by more than :data:`MAX_LENGTH_RATIO` times.
    """
    speech = speak(text, lang, letter_names=letter_names)
    start, end = _speech_span(speech.utterance)
    ratio = (end - start) / real_seconds
    if not 1 / MAX_LENGTH_RATIO <= ratio <= MAX_LENGTH_RATIO:
        relation = (f"{ratio:.1f} times as long" if ratio > 1
                    else f"{1 / ratio:.1f} times shorter")
        raise AlignmentError(
            f"the transcript cannot be this recording's: spoken, it lasts about "
            f"{end - start:.2f} s, but the speech in the audio lasts {real_seconds:.2f} s "
            f"({relation}); check that the transcript and the recording belong together",
            source)
    return 1.0 if abs(ratio - 1.0) <= RATE_TOLERANCE else _clip_rate(ratio)


def _warp_bounds(speech: Speech, real_cepstra: np.ndarray, real_mel: np.ndarray,
                 real_speech: np.ndarray, real_pauses: np.ndarray,
                 real_span: tuple[float, float], total: float) -> np.ndarray:
    """The synthetic units' boundaries carried onto the recording by DTW (s; first 0, last
    ``total``)."""
    synthetic = resample_poly(speech.samples, SAMPLE_RATE, speech.sample_rate).astype(np.float32)
    syn_start, syn_end = _speech_span(speech.utterance)
    real_start, real_end = real_span
    r0 = round((real_start - min(EDGE_MARGIN, real_start)) / HOP_SECONDS)
    r1 = round((real_end + min(EDGE_MARGIN, total - real_end)) / HOP_SECONDS)
    s0 = round((syn_start - min(EDGE_MARGIN, syn_start)) / HOP_SECONDS)
    s1 = round((syn_end + min(EDGE_MARGIN, speech.duration - syn_end)) / HOP_SECONDS)
    syn_cepstra = cepstra(match_noise(mel_energies(synthetic, SAMPLE_RATE), real_mel,
                                      real_speech))
    r1, s1 = min(r1, len(real_cepstra)), min(s1, len(syn_cepstra))
    x = alignment_features(syn_cepstra[s0:s1])
    y = alignment_features(real_cepstra[r0:r1])
    path_i, path_j = dtw_path(x, y, real_pauses[r0:r1])
    mapped = frame_map(path_i, path_j, len(x))
    syn_frames = np.array([u.start / HOP_SECONDS - s0 for u in speech.utterance.units[1:]])
    real_frames = np.interp(syn_frames, np.arange(len(x)), mapped)
    return np.concatenate([[0.0], (r0 + real_frames) * HOP_SECONDS, [total]])


def check_fits(audio: Audio, text: str, lang: str, *,
               letter_names: LetterNames | None = None) -> tuple[tuple[float, float], float]:
    """The speech span of ``audio`` and the espeak-ng speaking rate that makes ``text`` as long
    as it, after checking that ``text`` can be the transcript of ``audio``.

    Raises
    ------
    TextError, PronunciationError
        From the front end.
    AlignmentError
        Audio too short or silent, or a transcript that cannot fit it (both durations).
    """
    samples = analysis_samples(audio)
    if len(samples) < VOICED_RUN * HOP_SECONDS * SAMPLE_RATE:
        raise AlignmentError("the audio is too short to hold speech", audio.path)
    span = voiced_span(samples, SAMPLE_RATE, audio.path)
    rate = _matching_rate(text, get_language(lang).code, span[1] - span[0], audio.path,
                          letter_names)
    return span, rate


def dtw_align(
    audio: Audio,
    text: str,
    lang: str,
    *,
    letter_names: LetterNames | None = None,
) -> Utterance:
    """Stage 1 alone: align ``text`` to ``audio`` by DTW against espeak-ng's speech.

    Parameters
    ----------
    audio : Audio
    text : str
    lang : {"zh", "en"}
    letter_names : mapping, optional
        English pronunciations of one-letter words
        (:data:`~unitsel.text.english.GRID_LETTER_NAMES` for GRID's "zed").

    Raises
    ------
    TextError, PronunciationError
        From the front end (text it cannot read, words it cannot pronounce).
    AlignmentError
        Silent audio, or a transcript that cannot fit it (both durations in the message).
    """
    inventory = get_language(lang)
    samples = analysis_samples(audio)
    real_span, rate = check_fits(audio, text, inventory.code, letter_names=letter_names)
    total = len(samples) / SAMPLE_RATE
    real_mel = mel_energies(samples, SAMPLE_RATE)
    real_speech = np.zeros(len(real_mel), bool)
    real_speech[round(real_span[0] / HOP_SECONDS):round(real_span[1] / HOP_SECONDS)] = True
    variant = voice_variant(speaker_pitch(samples, SAMPLE_RATE))
    real_cepstra = cepstra(real_mel)
    speech = speak(text, inventory.code, rate=rate, letter_names=letter_names,
                   variant=variant or None)
    pauses = pause_frames(real_mel)
    bounds = _warp_bounds(speech, real_cepstra, real_mel, real_speech, pauses, real_span, total)
    template, bounds = place_pauses(speech.utterance, bounds, pause_runs(pauses, real_span))
    return retime(template, tidy_bounds(bounds, total), audio.path)


def pause_runs(pauses: np.ndarray, span: tuple[float, float]) -> list[tuple[float, float]]:
    """The pauses (:func:`~corpus_tools.aligner.features.pause_frames`) inside the speech
    ``span`` as (start, end) seconds."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], pauses.astype(np.int8), [0]])))
    half = HOP_SECONDS / 2
    runs = [(a * HOP_SECONDS - half, b * HOP_SECONDS - half)
            for a, b in zip(edges[::2], edges[1::2], strict=True)]
    return [(a, b) for a, b in runs if a > span[0] and b < span[1]]


def place_pauses(template: Utterance, bounds: np.ndarray, runs: Sequence[tuple[float, float]]
                 ) -> tuple[Utterance, np.ndarray]:
    """Pauses of the recording given to the word boundaries the DTW put nearest them.

    Each run (s) within :data:`PAUSE_REACH` of a boundary between two words becomes a ``sil``
    unit there (the transcript's own pause at that place, or a new one), so the word before
    it no longer swallows it. Returns the units and their boundaries.
    """
    units = list(template.units)
    bounds = list(np.asarray(bounds, float))
    sil = next((u for u in units if u.label == SIL), None)
    if sil is None:
        return template, np.asarray(bounds)
    for a, b in runs:
        candidates = [k for k in range(1, len(units))
                      if units[k - 1].label == SIL or units[k].label == SIL
                      or units[k - 1].word != units[k].word]
        if not candidates:
            break
        k = min(candidates, key=lambda k: abs(bounds[k] - min(max(bounds[k], a), b)))
        if abs(bounds[k] - min(max(bounds[k], a), b)) > PAUSE_REACH:
            continue
        if units[k].label == SIL and k < len(units) - 1:  # the transcript's pause
            bounds[k], bounds[k + 1] = a, max(b, bounds[k + 1])
        elif units[k - 1].label == SIL and k > 1:
            bounds[k - 1], bounds[k] = min(a, bounds[k - 1]), b
        elif units[k - 1].label != SIL and units[k].label != SIL:
            units.insert(k, replace(sil, word=None))
            bounds[k:k + 1] = [a, b]
    bounds = np.maximum.accumulate(np.asarray(bounds))
    return replace(template, units=tuple(units)), bounds


__all__ = [
    "BAND_FRACTION",
    "BAND_MAX_FRAMES",
    "BAND_MIN_FRAMES",
    "COARSE_FACTOR",
    "DIAGONAL_WEIGHT",
    "EDGE_MARGIN",
    "FINE_RADIUS",
    "MAX_DIRECT_CELLS",
    "MAX_LENGTH_RATIO",
    "PAUSE_REACH",
    "PAUSE_WEIGHT",
    "RATE_TOLERANCE",
    "check_fits",
    "dtw_align",
    "dtw_path",
    "frame_map",
    "pause_runs",
    "place_pauses",
]
