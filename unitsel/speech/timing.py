"""espeak-ng's phoneme events → the times of our units (DESIGN.md §3).

:func:`phoneme_spans` turns the events of a synthesis into phonemes with sample spans, each in
the espeak-ng word (:class:`~unitsel.speech.feed.Token`) it was said in. :func:`unit_starts`
gives each of our units its start: for English the phonemes espeak-ng reports are aligned with
the ones it was fed (:func:`assign_by_edit_distance`; espeak-ng may change a phoneme, ``t`` →
flap, or insert one), for Mandarin the first phoneme of a syllable with an initial is the
initial; units left without a phoneme share their neighbour's time in proportion to the
duration model's means. :func:`place_pauses` starts each ``sil`` where the speech before it
ends and, where espeak-ng made (almost) no pause, :func:`splice` inserts the planned pause
length of silence into the audio. :func:`enforce_min_durations` keeps every unit at least a
minimum long.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from unitsel.speech.binding import EVENT_WORD, EspeakEvent
from unitsel.speech.feed import Token
from unitsel.text.durations import DurationModel
from unitsel.text.inventory import SIL
from unitsel.text.utterance import TimedUnit

#: A planned pause shorter than this in espeak-ng's output gets silence spliced in (s).
MIN_PAUSE_SECONDS = 0.03

#: One espeak-ng phoneme: (mnemonic, start sample, end sample, index of its Token).
PhonemeSpan = tuple[str, int, int, int]


def assign_by_edit_distance(fed: Sequence[str], heard: Sequence[str]) -> list[int]:
    """For each heard phoneme, the index of the fed phoneme (our unit) it belongs to.

    Levenshtein alignment; a substitution of a phoneme that keeps its first letter (``t`` →
    ``t#``) costs less than another. Heard phonemes espeak-ng inserted join the unit before
    them (the first unit if at the start).

    Parameters
    ----------
    fed : sequence of str
        The phoneme mnemonics espeak-ng was given, one per unit.
    heard : sequence of str
        The ones it reported (stress marks ``'`` ``,`` are ignored).

    Returns
    -------
    list of int
        One index into ``fed`` per heard phoneme.
    """
    def bare(name: str) -> str:
        return name.lstrip("',")

    n, m = len(fed), len(heard)
    cost = np.zeros((n + 1, m + 1))
    cost[:, 0] = np.arange(n + 1)
    cost[0, :] = np.arange(m + 1)
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            a, b = bare(fed[i - 1]), bare(heard[j - 1])
            sub = 0.0 if a == b else (0.5 if a[:1] == b[:1] else 1.0)
            cost[i, j] = min(cost[i - 1, j - 1] + sub, cost[i - 1, j] + 1, cost[i, j - 1] + 1)
    owner = [-1] * m
    i, j = n, m
    while i > 0 and j > 0:
        a, b = bare(fed[i - 1]), bare(heard[j - 1])
        sub = 0.0 if a == b else (0.5 if a[:1] == b[:1] else 1.0)
        if cost[i, j] == cost[i - 1, j - 1] + sub:
            owner[j - 1] = i - 1
            i, j = i - 1, j - 1
        elif cost[i, j] == cost[i, j - 1] + 1:
            j -= 1
        else:
            i -= 1
    last = 0
    for k in range(m):  # insertions join the unit before them
        if owner[k] < 0:
            owner[k] = last
        last = owner[k]
    return owner


def enforce_min_durations(bounds: np.ndarray, minimum: float) -> np.ndarray:
    """Boundaries (first and last fixed) moved as little as needed so that every interval lasts
    at least ``minimum`` (evenly spread if the total is too short for that).

    Parameters
    ----------
    bounds : array_like, shape (n + 1,)
        Non-decreasing boundaries of n intervals.
    minimum : float

    Returns
    -------
    ndarray of float, shape (n + 1,)
    """
    b = np.asarray(bounds, dtype=float).copy()
    n = len(b) - 1
    if n <= 0:
        return b
    total = b[-1] - b[0]
    if total < n * minimum:
        return np.linspace(b[0], b[-1], n + 1)
    for k in range(1, n):
        b[k] = max(b[k], b[k - 1] + minimum)
    for k in range(n - 1, 0, -1):
        b[k] = min(b[k], b[k + 1] - minimum)
    return b


def phoneme_spans(events: Sequence[EspeakEvent], tokens: Sequence[Token],
                  n_samples: int) -> list[PhonemeSpan]:
    """espeak-ng's phonemes as (name, start, end, token): samples in its output, each phoneme
    ending where the next begins, the token being the word the last WORD event pointed into.
    Language-switch markers (``(en)``) make no sound and are left out.

    Parameters
    ----------
    events : sequence of EspeakEvent
        A synthesis's events, in order.
    tokens : sequence of Token
        The words of its input (their spans place the WORD events).
    n_samples : int
        Length of the output; positions are clipped to it.

    Returns
    -------
    list of PhonemeSpan
    """
    token_starts = [t.span[0] for t in tokens]
    phonemes: list[tuple[str, int, int]] = []
    current = -1
    for event in events:
        if event.kind == EVENT_WORD:
            at = event.text_position - 1  # 1-based character position
            current = max((i for i, s in enumerate(token_starts) if s <= at), default=0)
        elif not event.name.startswith("("):
            phonemes.append((event.name, min(max(event.sample, 0), n_samples), current))
    ends = [start for _, start, _ in phonemes[1:]] + [n_samples]
    return [(name, start, max(end, start), token)
            for (name, start, token), end in zip(phonemes, ends, strict=True)]


def unit_starts(tokens: Sequence[Token], spans: Sequence[PhonemeSpan],
                units: Sequence[TimedUnit], model: DurationModel
                ) -> tuple[list[float | None], dict[int, float]]:
    """Start (sample) of each spoken unit, and the end of its last phoneme, from the phonemes
    of its espeak word (``sil`` units are placed by :func:`place_pauses`).

    Parameters
    ----------
    tokens : sequence of Token
    spans : sequence of PhonemeSpan
        From :func:`phoneme_spans`.
    units : sequence of TimedUnit
        The planned units the tokens index.
    model : DurationModel
        Splits a phoneme among units that got none of their own.

    Returns
    -------
    starts : list of float or None
        Per unit; None for the ``sil`` units.
    speech_ends : dict of int to float
        End of the last phoneme of each spoken unit.
    """
    starts: list[float | None] = [None] * len(units)
    speech_ends: dict[int, float] = {}
    for t_index, token in enumerate(tokens):
        indices = [i for i, (name, _, _, tok) in enumerate(spans)
                   if tok == t_index and not name.startswith("_")]
        if not indices:
            continue
        heard = [spans[i][:3] for i in indices]
        first = indices[0]
        while first > 0 and spans[first - 1][0].startswith("_"):
            first -= 1  # a gap before a word (a stop's closure) belongs to the word
        if token.units[0] > 0 and units[token.units[0] - 1].label != SIL:
            heard[0] = (heard[0][0], spans[first][1], heard[0][2])
        if token.fed is not None:
            owner = assign_by_edit_distance(token.fed, [name for name, _, _ in heard])
        elif len(token.units) == 2 and len(heard) >= 2:
            owner = [0] + [1] * (len(heard) - 1)  # the initial is espeak-ng's first phoneme
        else:
            owner = [0] * len(heard)
        for (_, a, b), o in zip(heard, owner, strict=True):
            k = token.units[o]
            if starts[k] is None:
                starts[k] = a
            speech_ends[k] = b
        _share_missing(token.units, starts, speech_ends, units, model)
    spoken = [k for k, u in enumerate(units) if u.label != SIL]
    if any(starts[k] is None for k in spoken):
        _place_unheard(spoken, starts, speech_ends)
    return starts, speech_ends


def place_pauses(units: Sequence[TimedUnit], starts: list, speech_ends: dict,
                 sample_rate: int) -> list[tuple[int, int]]:
    """Start each inner and final ``sil`` where the speech before it ends; where espeak-ng made
    (almost) no pause (under :data:`MIN_PAUSE_SECONDS`), the silence to splice in.

    Parameters
    ----------
    units : sequence of TimedUnit
    starts, speech_ends
        From :func:`unit_starts`; ``starts`` is completed in place.
    sample_rate : int

    Returns
    -------
    list of (int, int)
        (sample position, number of samples) per insertion, for :func:`splice`.
    """
    insertions = []
    for k in range(1, len(units)):
        if units[k].label != SIL:
            continue
        starts[k] = speech_ends[k - 1]  # time_plan never puts two sil units together
        if k == len(units) - 1:
            continue
        have = (starts[k + 1] - starts[k]) / sample_rate
        if have < MIN_PAUSE_SECONDS:
            starts[k] = min(starts[k], starts[k + 1])
            insertions.append((int(starts[k + 1]),
                               round(max(units[k].duration - have, 0.0) * sample_rate)))
    return insertions


def _share_missing(owned: Sequence[int], unit_start: list, unit_end: dict,
                   units: Sequence[TimedUnit], model: DurationModel) -> None:
    """Units of one espeak word that got no phoneme share the time of their neighbour in the
    word (the unit before them, or after them at the word's start) in proportion to the
    duration model's means. A word with no phoneme at all is left alone."""
    k = 0
    while k < len(owned):
        if unit_start[owned[k]] is not None:
            k += 1
            continue
        run_end = k
        while run_end < len(owned) and unit_start[owned[run_end]] is None:
            run_end += 1
        if k == 0 and run_end == len(owned):
            return
        host = owned[k - 1] if k > 0 else owned[run_end]
        group = owned[k - 1:run_end] if k > 0 else owned[k:run_end + 1]
        pieces = model.split([units[g].label for g in group], float(unit_start[host]),
                             float(unit_end[host]))
        for g, (a, b) in zip(group, pieces, strict=True):
            unit_start[g] = a
            unit_end[g] = b
        k = run_end


def _place_unheard(speech_index: Sequence[int], unit_start: list, unit_end: dict) -> None:
    """Units of espeak words that made no sound at all: placed at the end of the speech before
    them (the minimum duration is enforced later)."""
    previous = 0
    for k in speech_index:
        if unit_start[k] is None:
            unit_start[k] = previous
            unit_end[k] = previous
        previous = unit_end.get(k, previous)


@dataclass
class Spliced:
    """A waveform with silence inserted, and the map of old sample positions to new.

    Attributes
    ----------
    samples : ndarray
        The spliced waveform.
    insertions : list of (int, int)
        (position in the original, number of samples inserted), sorted.
    """

    samples: np.ndarray
    insertions: list[tuple[int, int]]

    def __call__(self, sample: float, before_insertion: bool = False) -> float:
        """Position in the spliced waveform of a position in the original one; at an insertion
        point, the start of the inserted silence if ``before_insertion`` else its end."""
        if before_insertion:
            return sample + sum(n for at, n in self.insertions if at < sample)
        return sample + sum(n for at, n in self.insertions if at <= sample)


def splice(samples: np.ndarray, insertions: list[tuple[int, int]]) -> Spliced:
    """``samples`` with ``n`` zeros inserted before each position ``at`` (and the map of old
    positions to new).

    Parameters
    ----------
    samples : ndarray
    insertions : list of (int, int)
        (at, n) pairs, any order; those with ``n <= 0`` are ignored.

    Returns
    -------
    Spliced
    """
    insertions = sorted((int(at), int(n)) for at, n in insertions if n > 0)
    if not insertions:
        return Spliced(samples, [])
    parts = []
    previous = 0
    for at, n in insertions:
        parts.append(samples[previous:at])
        parts.append(np.zeros(n, samples.dtype))
        previous = at
    parts.append(samples[previous:])
    return Spliced(np.concatenate(parts), insertions)


__all__ = [
    "MIN_PAUSE_SECONDS",
    "PhonemeSpan",
    "Spliced",
    "assign_by_edit_distance",
    "enforce_min_durations",
    "phoneme_spans",
    "place_pauses",
    "splice",
    "unit_starts",
]
