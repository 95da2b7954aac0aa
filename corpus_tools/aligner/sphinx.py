"""Stage 1 for English: PocketSphinx's forced alignment with its en-us model (DESIGN.md §8).

The ``pocketsphinx`` wheel ships CMU's speaker-independent en-us acoustic model (the one
Rhubarb Lip Sync uses) and aligns a word sequence to speech, inserting an optional silence
between every two words. Our units are CMU's phones, so each word is given to it with the
pronunciation of our front end (a dictionary of the transcript's words only) and its phone
times are our units' times (:func:`sphinx_align`). Its pauses between words become ``sil``
units when they last at least :data:`SPHINX_MIN_PAUSE`; shorter ones go to the next word
(a stop's closure). Every boundary between a pause and a word is then moved onto the edge of
the speech in the audio (:func:`refine_pause_edges`: its silence model takes weak onsets and
fading word ends for silence, and lip smacks for words): a word after a pause starts a fixed
lead before the first sound of its speech (:func:`speech_onset`, on levels every 2.5 ms).
Where the transcript marks a pause, one of the audio
(:func:`~corpus_tools.aligner.features.pause_frames`) that a word swallowed goes to the nearest
word boundary (:func:`~corpus_tools.aligner.dtw.place_pauses`) first: the marked pause is
preferred. Last, every word boundary moves by the shift of its class of phone pair
(:func:`~corpus_tools.aligner.calibration.shift_word_boundaries`).

Measured on 29 held-out GRID clips (``benchmarks/bench_align.py``): 91.7 % of the word
boundaries within 40 ms each clip alone (88.5 % without the shifts, 84.8 % without the
refinement of the pauses' edges either; PocketSphinx alone, with its own dictionary, 85.1 %),
against 67 % for the DTW against espeak-ng.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from corpus_tools.aligner.calibration import shift_word_boundaries
from corpus_tools.aligner.dtw import PAUSE_REACH, pause_runs, place_pauses
from corpus_tools.aligner.features import (
    HOP_SECONDS,
    SAMPLE_RATE,
    WINDOW_SECONDS,
    Audio,
    analysis_samples,
    band_levels,
    mel_energies,
    pause_frames,
)
from corpus_tools.aligner.transcript import MIN_UNIT_SECONDS, retime, tidy_bounds
from unitsel.text.inventory import SIL
from unitsel.text.utterance import TimedUnit, Utterance

#: PocketSphinx's frame step (s).
SPHINX_HOP_SECONDS = 0.01
#: Gaussians of each of the en-us model's codebooks (of 128) scored per frame (PocketSphinx's
#: ``-topn``; its default 4). 8 on the 257 GRID tuning clips: joined into recordings of 29,
#: 88.2 -> 88.8 % of the word boundaries within 40 ms (one by one the same), for 20 % more
#: time; 16, 32 and 64 gave no more (88.6-88.7 %) for 1.6-3.5 times the time.
SPHINX_TOPN = 8
#: A pause between words shorter than this (s) is given to the next word.
SPHINX_MIN_PAUSE = 0.05
#: A word after a pause starts earlier over the frames before it that are at least this far
#: above the noise floor (dB; :func:`refine_pause_edges`), up to :data:`ONSET_REACH` (s)...
ONSET_DB, ONSET_REACH = 3.0, 0.2
#: ... unless it starts with one of these: a stop's onset is its silent closure.
STOP_ONSETS = frozenset({"B", "P", "D", "T", "G", "K", "CH", "JH"})
#: A word before a pause ends later over the frames after it at least this far above the
#: noise floor (dB), up to :data:`CODA_REACH` (s).
CODA_DB, CODA_REACH = 5.0, 0.04
#: ... through quieter gaps of at most this many frames.
EDGE_GAP_FRAMES = 1
#: The noise floor of a boundary: the 10th percentile of the frames this far (s) either side.
EDGE_FLOOR_SECONDS = 1.5
#: A word after a pause starts at its speech's first sound (:func:`speech_onset`), found on
#: levels every this many seconds (a quarter of PocketSphinx's frame: a boundary is not tied
#: to its 10 ms grid)...
EDGE_HOP_SECONDS = 0.0025
#: ... where the speech is the first run of ONSET_RUN (s) at least ONSET_SPEECH_DB above the
#: noise floor, from ONSET_SEARCH (s) before PocketSphinx's start of the word to its end,...
ONSET_SPEECH_DB, ONSET_RUN, ONSET_SEARCH = 25.0, 0.05, 0.3
#: ... its first sound the earliest frame at least ONSET_SOUND_DB above the floor reached from
#: there (a lip smack, a breath, a weak /l/ or /s/) through quieter gaps of at most ONSET_GAP
#: (s), at most ONSET_SOUND_REACH (s) back; a stop's first sound is its burst, the start of
#: the speech...
ONSET_SOUND_DB, ONSET_GAP, ONSET_SOUND_REACH = 10.0, 0.1, 0.3
#: ... and the word starts this long (s) before it (a stop's closure; the lips move before
#: they are heard).
ONSET_LEAD = 0.05
#: Below this mean score per frame of the words (PocketSphinx's scores are relative to the best
#: state of each frame), the transcript probably is not what is said. On 129 GRID tuning clips
#: their own transcripts scored -27.0 to -16.3 (median -16.6) and a recording of 29 of them
#: joined -29.4; another clip's transcript 50 times below -40 and 47 times not at all.
POOR_FIT = -40.0


def sphinx_available() -> bool:
    """Whether the ``pocketsphinx`` package (and its en-us model) can be imported."""
    try:
        import pocketsphinx  # noqa: F401
    except ImportError:
        return False
    return True


def _walk(levels: np.ndarray, t: float, threshold: float, reach: float, step: int) -> float:
    """``t`` moved by whole frames in the direction ``step`` (-1 earlier, +1 later) over
    the frames above ``threshold`` next to it (through gaps of :data:`EDGE_GAP_FRAMES`), at
    most ``reach`` seconds; ``t`` when the frame next to it is quiet."""
    hop = HOP_SECONDS
    k = round(t / hop) - (step < 0)  # the first frame on that side of the boundary
    last = None
    for n in range(round(reach / hop)):
        j = k + step * n
        if not 0 <= j < len(levels):
            break
        if levels[j] > threshold:
            last = j
        elif (n + 1 if last is None else abs(j - last)) > EDGE_GAP_FRAMES:
            break
    if last is None:
        return t
    moved = last * hop + step * hop / 2  # the edge of that frame
    return moved if (moved - t) * step > 0 else t


def _floors(levels: tuple[np.ndarray, np.ndarray], t: float) -> tuple[float, float]:
    """The noise floors (dB) of the full and high band at ``t``: the 10th percentile of the
    frames within :data:`EDGE_FLOOR_SECONDS`."""
    at, reach = round(t / HOP_SECONDS), round(EDGE_FLOOR_SECONDS / HOP_SECONDS)
    lo, hi = max(0, at - reach), min(len(levels[0]), at + reach)
    return (float(np.percentile(levels[0][lo:max(hi, lo + 1)], 10)),
            float(np.percentile(levels[1][lo:max(hi, lo + 1)], 10)))


def speech_onset(samples: np.ndarray, levels: tuple[np.ndarray, np.ndarray], start: float,
                 earliest: float, latest: float, stop: bool) -> float | None:
    """Where a word after a pause starts, from the audio: :data:`ONSET_LEAD` before the first
    sound of its speech, on levels every :data:`EDGE_HOP_SECONDS`.

    The speech is the first run of :data:`ONSET_RUN` at least :data:`ONSET_SPEECH_DB` above
    the noise floor from :data:`ONSET_SEARCH` before ``start``; its first sound, the earliest
    frame at least :data:`ONSET_SOUND_DB` above the floor reached back from there through
    gaps of at most :data:`ONSET_GAP`, within :data:`ONSET_SOUND_REACH` (for a ``stop``, the
    speech's own first frame: its burst). Measured on the 257 GRID clips outside the
    benchmark's held-out ones: first-word starts within 40 ms of GRID's 43 % (PocketSphinx)
    and 52 % (the walk of :func:`refine_pause_edges`) -> 84 %; GRID starts a word 40-50 ms
    before its first sound is heard, over a lip smack that precedes it by up to ~0.25 s.

    Parameters
    ----------
    samples : ndarray
        The audio at :data:`~corpus_tools.aligner.features.SAMPLE_RATE`.
    levels : (ndarray, ndarray)
        :func:`~corpus_tools.aligner.features.band_levels` of it (the noise floor).
    start : float
        PocketSphinx's start of the word (s).
    earliest, latest : float
        The pause's start and the word's end (s): the search stays between them.
    stop : bool
        Whether the word starts with a stop (:data:`STOP_ONSETS`).

    Returns
    -------
    float or None
        The start (s), not before ``earliest``; None when no run of speech is found.
    """
    hop, rate = EDGE_HOP_SECONDS, SAMPLE_RATE
    t0 = max(earliest, start - ONSET_SEARCH - ONSET_SOUND_REACH)  # (the walk's reach)
    half = round(WINDOW_SECONDS * rate) // 2
    a = max(0, round(t0 * rate) - half)
    piece = samples[a:round(latest * rate) + half]
    run = round(ONSET_RUN / hop)
    if len(piece) < 2 * half + run * round(hop * rate):
        return None
    full, high = band_levels(mel_energies(piece, rate, hop), rate)
    times = (a + np.arange(len(full)) * round(hop * rate)) / rate  # frame centres
    floor_full, floor_high = _floors(levels, start)
    above = np.maximum(full - floor_full, high - floor_high)
    inside = (times >= earliest) & (times <= latest)
    loud = (above >= ONSET_SPEECH_DB) & inside
    runs = np.convolve(loud.astype(int), np.ones(run, int), "valid") == run
    runs &= times[:len(runs)] >= start - ONSET_SEARCH
    if not runs.any():
        return None
    first = last = int(np.argmax(runs))
    if not stop:
        gap, reach = round(ONSET_GAP / hop), round(ONSET_SOUND_REACH / hop)
        for j in range(first - 1, max(-1, first - reach - 1), -1):
            if not inside[j]:
                break
            if above[j] >= ONSET_SOUND_DB:
                last = j
            elif last - j > gap:
                break
    return max(earliest, float(times[last]) - ONSET_LEAD)


def refine_pause_edges(units: list[TimedUnit], bounds: np.ndarray,
                       levels: tuple[np.ndarray, np.ndarray],
                       samples: np.ndarray | None = None) -> np.ndarray:
    """``bounds`` with every boundary between a pause and a word moved onto the audio's edge
    of the speech: PocketSphinx's silence model takes a weak onset (an /l/, an /s/, breathy
    voicing) and the fading end of a word (a nasal, a diphthong) for silence. A word after a
    ``sil`` unit starts at :func:`speech_onset` (given ``samples``; where it finds no speech,
    and without ``samples``, earlier over the frames before it more than :data:`ONSET_DB`
    above the noise floor, not for one of :data:`STOP_ONSETS`), a word before one ends later
    over those more than :data:`CODA_DB` after it, as long as the pause keeps a quiet frame
    (:data:`SPHINX_MIN_PAUSE` of it); a frame's level is the louder of its full and high
    band's above their floor within :data:`EDGE_FLOOR_SECONDS` (the noise of a long recording
    changes).

    Measured on the 257 GRID clips outside the benchmark's held-out ones, each aligned alone:
    first-word starts within 40 ms 43 % -> 84 % (51 % by the walk over weak frames),
    last-word ends 73 % -> 86 %.

    Parameters
    ----------
    units : list of TimedUnit
        The alignment's units in order.
    bounds : ndarray, shape (len(units) + 1,)
        Their boundaries (s).
    levels : (ndarray, ndarray)
        :func:`~corpus_tools.aligner.features.band_levels` of the audio (frames every
        :data:`~corpus_tools.aligner.features.HOP_SECONDS`).
    samples : ndarray, optional
        The audio itself, for :func:`speech_onset`.
    """
    full, high = levels
    reach = round(EDGE_FLOOR_SECONDS / HOP_SECONDS)
    out = np.asarray(bounds, float).copy()
    last_unit = {unit.word: k for k, unit in enumerate(units) if unit.word is not None}
    for k in range(1, len(units)):
        before, after = units[k - 1], units[k]
        onset = before.label == SIL and after.label != SIL
        if not onset and not (before.label != SIL and after.label == SIL):
            continue
        at = round(out[k] / HOP_SECONDS)
        lo, hi = max(0, at - reach), min(len(full), at + reach)
        if hi - lo < 2:
            continue
        above = np.maximum(full[lo:hi] - np.percentile(full[lo:hi], 10),
                           high[lo:hi] - np.percentile(high[lo:hi], 10))
        if onset and samples is not None:
            moved = speech_onset(samples, levels, out[k], out[k - 1],
                                 out[last_unit[after.word] + 1], after.label in STOP_ONSETS)
            if moved is not None:  # the pause keeps a pause's length (or what it had), the
                # phone a unit's
                out[k] = max(min(out[k], out[k - 1] + SPHINX_MIN_PAUSE),
                             min(moved, out[k + 1] - MIN_UNIT_SECONDS))
                continue
        if onset and after.label not in STOP_ONSETS:
            moved = _walk(above, out[k] - lo * HOP_SECONDS, ONSET_DB, ONSET_REACH, -1)
            # a pause with no quiet (what is left of it shorter than a pause): left alone
            if moved + lo * HOP_SECONDS - out[k - 1] >= SPHINX_MIN_PAUSE:
                out[k] = moved + lo * HOP_SECONDS
        elif not onset:
            moved = _walk(above, out[k] - lo * HOP_SECONDS, CODA_DB, CODA_REACH, +1)
            if out[k + 1] - (moved + lo * HOP_SECONDS) >= SPHINX_MIN_PAUSE:
                out[k] = moved + lo * HOP_SECONDS
    return out


def _word_phones(template: Utterance) -> list[list[TimedUnit]]:
    """The template's units of each word, in order (``sil`` units left out)."""
    phones: list[list[TimedUnit]] = [[] for _ in template.words]
    for unit in template.units:
        if unit.word is not None and unit.label != SIL:
            phones[unit.word].append(unit)
    return phones


def _decode(samples: np.ndarray, words: list[str], dictionary: dict[str, str]):
    """PocketSphinx's phone alignment of ``words`` (entries: word, then its phones), or
    None when it finds no alignment."""
    import pocketsphinx

    pocketsphinx.set_loglevel("FATAL")
    with tempfile.TemporaryDirectory(prefix="unitsel-sphinx-") as folder:
        path = Path(folder) / "words.dict"
        path.write_text("".join(f"{w} {p}\n" for w, p in dictionary.items()))
        decoder = pocketsphinx.Decoder(samprate=SAMPLE_RATE, dict=str(path), lm=None,
                                       bestpath=False, topn=SPHINX_TOPN, loglevel="FATAL")
    pcm = (np.clip(samples, -1.0, 1.0) * 32767).astype("<i2").tobytes()
    decoder.set_align_text(" ".join(words))
    for second_pass in (False, True):
        if second_pass:
            decoder.set_alignment()
        decoder.start_utt()
        decoder.process_raw(pcm, full_utt=True)
        decoder.end_utt()
        if not second_pass and decoder.hyp() is None:  # (hyp() of the second pass crashes)
            return None
    alignment = decoder.get_alignment()
    if alignment is None:
        return None
    return [(word.name, word.start, word.duration,
             [(phone.name, phone.start, phone.duration) for phone in word], word.score)
            for word in alignment]


def sphinx_align(audio: Audio, template: Utterance,
                 boundary_shifts: Mapping[tuple[str, str], float] | None = None
                 ) -> Utterance | None:
    """Align ``template``'s units to ``audio`` with PocketSphinx (:func:`sphinx_score`
    without the scores)."""
    return sphinx_score(audio, template, boundary_shifts)[0]


def sphinx_score(audio: Audio, template: Utterance,
                 boundary_shifts: Mapping[tuple[str, str], float] | None = None
                 ) -> tuple[Utterance | None, float, float]:
    """Align ``template``'s units (English, CMU phones) to ``audio`` with PocketSphinx.

    Parameters
    ----------
    audio : Audio
    template : Utterance
        The target units and words of the transcript (their times are replaced).
    boundary_shifts : mapping, optional
        The word boundaries' shifts per class, applied last
        (:func:`~corpus_tools.aligner.calibration.shift_word_boundaries`; default its
        fitted :data:`~corpus_tools.aligner.calibration.BOUNDARY_SHIFTS`, ``{}`` for
        PocketSphinx's boundaries as refined).

    Returns
    -------
    Utterance or None
        The template's units (pauses between words as ``sil`` units where PocketSphinx
        found them, ``sil`` at both ends) tiling the audio; None when PocketSphinx finds no
        alignment, or one whose phones are not the template's.
    float
        Its acoustic log-likelihood (-inf for None): comparable between templates on the
        same audio.
    float
        The mean score per frame of its words (-inf for None): how well the transcript fits
        the speech, comparable between recordings (:data:`POOR_FIT`).
    """
    samples = analysis_samples(audio)
    total = len(samples) / SAMPLE_RATE
    phones = _word_phones(template)
    if not all(phones):
        return None, -np.inf, -np.inf
    names = [f"w{k}" for k in range(len(phones))]
    dictionary = {name: " ".join(u.label for u in units)
                  for name, units in zip(names, phones, strict=True)}
    entries = _decode(samples, names, dictionary)
    if entries is None:
        return None, -np.inf, -np.inf
    sil = next(u for u in template.units if u.label == SIL)
    units: list[TimedUnit] = [sil]
    starts: list[float] = [0.0]
    spoken = 0
    word_start: list[int] = []  # index in units of each word's first unit
    for name, start, duration, word_phones, _ in entries:
        seconds = start * SPHINX_HOP_SECONDS
        if name not in dictionary:  # <s>, </s>, <sil>, noise: a pause
            if spoken and duration * SPHINX_HOP_SECONDS >= SPHINX_MIN_PAUSE:
                units.append(sil)
                starts.append(seconds)
            continue
        k = names.index(name) if spoken >= len(names) or names[spoken] != name else spoken
        if k != spoken or [p for p, *_ in word_phones] != [u.label for u in phones[k]]:
            return None, -np.inf, -np.inf
        word_start.append(len(units))
        for unit, (_, phone_start, _) in zip(phones[k], word_phones, strict=True):
            units.append(unit)
            starts.append(phone_start * SPHINX_HOP_SECONDS)
        spoken += 1
        end = (start + duration) * SPHINX_HOP_SECONDS
    if spoken != len(names):
        return None, -np.inf, -np.inf
    if units[-1].label == SIL:  # a pause after the last word is the closing silence
        units.pop()
        starts.pop()
    units.append(sil)
    starts.append(end)
    result = Utterance(template.language, tuple(units), template.words, template.source)
    # pauses of the audio that it let a word swallow where the transcript marks one (its
    # silence model misses some quiet); elsewhere this lowered GRID's figures
    energies = mel_energies(samples, SAMPLE_RATE)
    bounds = np.append(starts, total)
    marked = [starts[word_start[before.word + 1]]  # where the next word starts
              for before, unit in zip(template.units[:-2], template.units[1:-1], strict=True)
              if unit.label == SIL and before.word is not None]
    if marked:  # (not those it found: their edges are its, refined below)
        found = [(bounds[k], bounds[k + 1]) for k in range(1, len(units) - 1)
                 if units[k].label == SIL]
        runs = [(a, b) for a, b in pause_runs(pause_frames(energies), (starts[1], end))
                if min(abs(t - min(max(t, a), b)) for t in marked) <= PAUSE_REACH
                and not any(a < y and x < b for x, y in found)]
        result, bounds = place_pauses(result, bounds, runs)
    bounds = refine_pause_edges(list(result.units), bounds, band_levels(energies, SAMPLE_RATE),
                                samples)
    bounds = shift_word_boundaries(result.units, bounds, boundary_shifts)
    score = float(sum(entry[-1] for entry in entries))
    words = [entry for entry in entries if entry[0] in dictionary]
    fit = sum(entry[-1] for entry in words) / max(1, sum(entry[2] for entry in words))
    return retime(result, tidy_bounds(bounds, total), audio.path), score, float(fit)


__all__ = ["CODA_DB", "CODA_REACH", "EDGE_FLOOR_SECONDS", "EDGE_GAP_FRAMES", "EDGE_HOP_SECONDS",
           "ONSET_DB", "ONSET_GAP", "ONSET_LEAD", "ONSET_REACH", "ONSET_RUN", "ONSET_SEARCH",
           "ONSET_SOUND_DB", "ONSET_SOUND_REACH", "ONSET_SPEECH_DB", "POOR_FIT",
           "SPHINX_HOP_SECONDS", "SPHINX_MIN_PAUSE", "SPHINX_TOPN", "STOP_ONSETS",
           "refine_pause_edges", "speech_onset", "sphinx_align", "sphinx_available",
           "sphinx_score"]
