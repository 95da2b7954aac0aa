"""Stage 2 of the aligner: speaker adaptation, an HMM trained on the recordings (DESIGN.md §8).

A left-to-right HMM with :data:`STATES_PER_UNIT` diagonal-Gaussian states per unit over the
:func:`~corpus_tools.aligner.features.hmm_features` (MFCCs c0–c12 with deltas and
delta-deltas): models per label and state estimated from the current alignments of all the
recordings given together (smoothed toward their unit kind's, so rare labels borrow strength),
every recording re-aligned by Viterbi (numba) inside a window around its previous alignment,
repeated until the alignments settle (:func:`adapt_alignments`; Viterbi training, as a forced
aligner trained on its data does).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import replace

import numba
import numpy as np

from corpus_tools.aligner.features import HMM_HOP_SECONDS
from corpus_tools.aligner.transcript import retime, tidy_bounds
from unitsel.speech import enforce_min_durations
from unitsel.text.inventory import SIL
from unitsel.text.utterance import TimedUnit, Utterance

#: Left-to-right states per unit (a unit lasts at least this many frames).
STATES_PER_UNIT = 3
#: Re-estimation rounds (fewer when the alignments stop changing).
ADAPT_ITERATIONS = 8
#: Stop when fewer than this share of the frames change state in a round.
ADAPT_CONVERGED = 0.002
#: Pseudo-frames of the unit kind's model mixed into each label's estimate (MAP smoothing).
PRIOR_FRAMES = 8.0
#: Floor of a state's variance (the features have unit variance per recording).
VARIANCE_FLOOR = 0.02
#: A unit may move this far (s) from where the previous round put it.
ADAPT_RADIUS = 0.30
#: Log-likelihood added on entering a pause between words that the transcript does not mark.
OPTIONAL_PAUSE = -10.0
#: A pause the HMM inserts is kept when it lasts this long (s); a shorter one is a closure.
MIN_PAUSE_SECONDS = 0.1
#: Log-likelihood added on skipping a pause that the transcript marks (preferred, not required).
SKIP_MARKED_PAUSE = -10.0


@numba.njit(cache=True)
def _banded_viterbi(features, means, inv_vars, log_norms, lo, hi, skip_from, skip_score,
                    enter_score):  # pragma: no cover - compiled
    """Most likely state per frame of a left-to-right chain (stay, advance one state, or from
    state ``skip_from[s]`` when it is >= 0: past an optional unit), start in state 0, end in
    the last; ``enter_score[s]`` is added on advancing into s, ``skip_score[s]`` on skipping
    into it; frame t restricted to states lo[t] <= s < hi[t]; Gaussian log-likelihoods with
    diagonal covariance. Returns -1s when no path fits the window."""
    n_frames, dim = features.shape
    n_states = means.shape[0]
    width = 0
    for t in range(n_frames):
        width = max(width, hi[t] - lo[t])
    came = np.zeros((n_frames, width), np.int8)  # 0 stayed, 1 advanced, 2 skipped
    previous = np.full(width, -np.inf)
    current = np.full(width, -np.inf)
    for t in range(n_frames):
        current[:] = -np.inf
        for s in range(lo[t], hi[t]):
            if t == 0:
                if s != 0:
                    continue
                best = 0.0
            else:
                best = -np.inf
                step = 0
                if lo[t - 1] <= s < hi[t - 1]:
                    best = previous[s - lo[t - 1]]
                if s > 0 and lo[t - 1] <= s - 1 < hi[t - 1]:
                    advance = previous[s - 1 - lo[t - 1]] + enter_score[s]
                    if advance > best:
                        best, step = advance, 1
                k = skip_from[s]
                if k >= 0 and lo[t - 1] <= k < hi[t - 1]:
                    skip = previous[k - lo[t - 1]] + skip_score[s]
                    if skip > best:
                        best, step = skip, 2
                if best == -np.inf:
                    continue
                came[t, s - lo[t]] = step
            ll = log_norms[s]
            for k in range(dim):
                diff = features[t, k] - means[s, k]
                ll -= 0.5 * diff * diff * inv_vars[s, k]
            current[s - lo[t]] = best + ll
        previous, current = current, previous
    states = np.full(n_frames, -1, np.int64)
    last = n_states - 1
    if not (lo[n_frames - 1] <= last < hi[n_frames - 1]) or \
            previous[last - lo[n_frames - 1]] == -np.inf:
        return states
    s = last
    for t in range(n_frames - 1, -1, -1):
        states[t] = s
        if t > 0:
            step = came[t, s - lo[t]]
            if step == 1:
                s -= 1
            elif step == 2:
                s = skip_from[s]
    return states


def with_optional_pauses(utterance: Utterance) -> tuple[Utterance, np.ndarray, np.ndarray]:
    """``utterance`` with a pause (``sil``, no length) between every two words that have
    none, for the HMM to use or skip (as MFA's and HTK's optional silence between words).

    Returns
    -------
    expanded : Utterance
    optional : ndarray of bool
        Per unit of ``expanded``: a pause that may be skipped (the inserted ones, and the
        transcript's own pauses between words).
    marked : ndarray of bool
        Per unit: a pause of the transcript (skipped at :data:`SKIP_MARKED_PAUSE`; the
        inserted ones are entered at :data:`OPTIONAL_PAUSE`).
    """
    units = utterance.units
    sil = next((u for u in units if u.label == SIL), None)
    out, optional, marked = [], [], []
    for k, unit in enumerate(units):
        inner = 0 < k < len(units) - 1
        if (inner and unit.label != SIL and units[k - 1].label != SIL and sil is not None
                and unit.word != units[k - 1].word):
            out.append(replace(sil, start=unit.start, end=unit.start, word=None))
            optional.append(True)
            marked.append(False)
        out.append(unit)
        optional.append(inner and unit.label == SIL)
        marked.append(inner and unit.label == SIL)
    return (replace(utterance, units=tuple(out)), np.array(optional, bool),
            np.array(marked, bool))


def _skips(optional: np.ndarray, marked: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The chain's ``skip_from``, ``skip_score`` and ``enter_score`` (see _banded_viterbi)."""
    n_states = len(optional) * STATES_PER_UNIT
    skip_from = np.full(n_states, -1, np.int64)
    skip_score = np.zeros(n_states)
    enter_score = np.zeros(n_states)
    for u in np.flatnonzero(optional):
        first = u * STATES_PER_UNIT
        skip_from[first + STATES_PER_UNIT] = first - 1
        if marked[u]:
            skip_score[first + STATES_PER_UNIT] = SKIP_MARKED_PAUSE
        else:
            enter_score[first] = OPTIONAL_PAUSE
    return skip_from, skip_score, enter_score


def _frame_bounds(utterance: Utterance, n_frames: int) -> np.ndarray:
    """Unit boundaries as frame indices (unit k: frames b[k] <= t < b[k + 1]), every unit at
    least STATES_PER_UNIT frames when the frames allow."""
    bounds = np.array([0] + [round(u.start / HMM_HOP_SECONDS) for u in utterance.units[1:]]
                      + [n_frames], dtype=float)
    bounds = np.clip(bounds, 0, n_frames)
    if n_frames >= len(utterance.units) * STATES_PER_UNIT:
        bounds = enforce_min_durations(bounds, STATES_PER_UNIT)
    return np.round(bounds).astype(np.int64)


def _state_window(bounds: np.ndarray, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the chain states allowed: those of the units within ``radius`` frames."""
    n_units = len(bounds) - 1
    frames = np.arange(bounds[-1])
    first = np.searchsorted(bounds[1:] + radius, frames, side="right")  # ends after t - radius
    last = np.searchsorted(bounds[:-1] - radius, frames, side="right") - 1  # start <= t + r
    lo = np.clip(first, 0, n_units - 1) * STATES_PER_UNIT
    hi = (np.clip(last, 0, n_units - 1) + 1) * STATES_PER_UNIT
    lo[0], hi[-1] = 0, n_units * STATES_PER_UNIT
    return lo.astype(np.int64), np.maximum(hi, lo + 1).astype(np.int64)


def _initial_states(bounds: np.ndarray) -> np.ndarray:
    """Chain state per frame: each unit's frames split evenly among its states."""
    chain = np.empty(bounds[-1], np.int64)
    for k, (a, b) in enumerate(itertools.pairwise(bounds)):
        chain[a:b] = k * STATES_PER_UNIT + np.minimum(
            (np.arange(b - a) * STATES_PER_UNIT) // max(b - a, 1), STATES_PER_UNIT - 1)
    return chain


class _UnitModels:
    """Gaussian state models of the units, estimated from state alignments.

    Per (label, state) the mean and variance of its frames, smoothed toward the (unit kind,
    state) pool with :data:`PRIOR_FRAMES` pseudo-frames (the kind's pool toward all units'),
    variances floored at :data:`VARIANCE_FLOOR`.
    """

    def __init__(self, utterances: Sequence[Utterance], features: Sequence[np.ndarray],
                 states: Sequence[np.ndarray]):
        dim = features[0].shape[1]
        self._stats: dict[tuple[str, int], list] = {}
        for utterance, x, chain in zip(utterances, features, states, strict=True):
            keys = [(label, s) for unit in utterance.units
                    for label in (unit.label,) for s in range(STATES_PER_UNIT)]
            kinds = [(f"<{unit.kind.value}>", s) for unit in utterance.units
                     for s in range(STATES_PER_UNIT)]
            for state in np.unique(chain):
                rows = x[chain == state]
                for key in (keys[state], kinds[state], ("<all>", keys[state][1])):
                    acc = self._stats.setdefault(key, [0.0, np.zeros(dim), np.zeros(dim)])
                    acc[0] += len(rows)
                    acc[1] += rows.sum(axis=0)
                    acc[2] += np.einsum("ij,ij->j", rows, rows)
        self._dim = dim
        self._cache: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}

    def _moments(self, key: tuple[str, int], prior: tuple[np.ndarray, np.ndarray] | None):
        n, s1, s2 = self._stats.get(key, (0.0, np.zeros(self._dim), np.zeros(self._dim)))
        if prior is not None:
            mean_p, var_p = prior
            n = n + PRIOR_FRAMES
            s1 = s1 + PRIOR_FRAMES * mean_p
            s2 = s2 + PRIOR_FRAMES * (var_p + mean_p * mean_p)
        mean = s1 / max(n, 1e-9)
        return mean, np.maximum(s2 / max(n, 1e-9) - mean * mean, VARIANCE_FLOOR)

    def state(self, unit: TimedUnit, state: int) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance of one state of ``unit``."""
        key = (unit.label, state)
        if key not in self._cache:
            overall = self._moments(("<all>", state), None)
            kind = self._moments((f"<{unit.kind.value}>", state), overall)
            self._cache[key] = self._moments(key, kind)
        return self._cache[key]

    def chain(self, utterance: Utterance) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Means, inverse variances and log normalisers of an utterance's state chain."""
        pairs = [self.state(unit, s) for unit in utterance.units for s in range(STATES_PER_UNIT)]
        means = np.array([m for m, _ in pairs])
        variances = np.array([v for _, v in pairs])
        log_norms = -0.5 * np.sum(np.log(2.0 * np.pi * variances), axis=1)
        return np.ascontiguousarray(means), np.ascontiguousarray(1.0 / variances), log_norms


def adapt_alignments(
    utterances: Sequence[Utterance],
    features: Sequence[np.ndarray],
    iterations: int = ADAPT_ITERATIONS,
) -> list[Utterance]:
    """Stage 2: re-align recordings of one speaker with unit models trained on them.

    Viterbi training of the HMM described in the module docstring: estimate the models from
    the current alignments of all recordings, re-align each inside a window of
    :data:`ADAPT_RADIUS` around its previous alignment, repeat (at most ``iterations`` times).

    Parameters
    ----------
    utterances : sequence of Utterance
        Initial alignments (stage 1's), each tiling its recording.
    features : sequence of ndarray
        :func:`~corpus_tools.aligner.features.hmm_features` of each recording.
    iterations : int

    Returns
    -------
    list of Utterance
        The same units with new times; a recording too short to give each unit
        :data:`STATES_PER_UNIT` frames keeps its initial alignment.
    """
    if len(utterances) != len(features):
        raise ValueError(f"{len(utterances)} alignments but {len(features)} feature arrays")
    bounds = [_frame_bounds(u, len(x)) for u, x in zip(utterances, features, strict=True)]
    usable = [len(x) >= len(u.units) * STATES_PER_UNIT
              for u, x in zip(utterances, features, strict=True)]
    states = [_initial_states(b) for b in bounds]
    # the first models from the initial alignments; then every chain has its optional pauses
    models = _UnitModels([u for u, ok in zip(utterances, usable, strict=True) if ok],
                         [x for x, ok in zip(features, usable, strict=True) if ok],
                         [c for c, ok in zip(states, usable, strict=True) if ok]
                         ) if any(usable) else None
    expanded, optional, marked, skips = [], [], [], []
    for k, utterance in enumerate(utterances):
        longer, is_optional, is_marked = with_optional_pauses(utterance)
        place = np.flatnonzero(~(is_optional & ~is_marked))  # where the original units went
        unit_bounds = np.empty(len(longer.units) + 1, np.int64)
        unit_bounds[place] = bounds[k][:-1]
        unit_bounds[-1] = bounds[k][-1]
        for u in np.flatnonzero(is_optional & ~is_marked):  # an inserted pause starts with the
            unit_bounds[u] = unit_bounds[u + 1]  # next unit, so it has no length
        states[k] = place[states[k] // STATES_PER_UNIT] * STATES_PER_UNIT + \
            states[k] % STATES_PER_UNIT
        bounds[k] = unit_bounds
        expanded.append(longer)
        optional.append(is_optional)
        marked.append(is_marked)
        skips.append(_skips(is_optional, is_marked))
    radius = round(ADAPT_RADIUS / HMM_HOP_SECONDS)
    min_pause = round(MIN_PAUSE_SECONDS / HMM_HOP_SECONDS)
    trained = [k for k, ok in enumerate(usable) if ok]
    for _ in range(iterations):
        if not trained or models is None:
            break
        changed = frames = 0
        for k in trained:
            lo, hi = _state_window(bounds[k], radius)
            chain = _banded_viterbi(features[k], *models.chain(expanded[k]), lo, hi, *skips[k])
            if chain[0] < 0:  # no path inside the window: keep the previous alignment
                continue
            changed += int(np.count_nonzero(chain != states[k]))
            frames += len(chain)
            states[k] = chain
            starts = np.searchsorted(chain // STATES_PER_UNIT,
                                     np.arange(len(expanded[k].units)), side="left")
            bounds[k] = np.append(starts, len(chain)).astype(np.int64)
        if not frames or changed / frames < ADAPT_CONVERGED:
            break
        models = _UnitModels([expanded[k] for k in trained], [features[k] for k in trained],
                             [states[k] for k in trained])
    out = []
    for k, (utterance, b, ok) in enumerate(zip(utterances, bounds, usable, strict=True)):
        if not ok:
            out.append(utterance)
            continue
        # the pauses the audio holds; a shorter inserted one is a stop's closure, given back
        lengths = b[1:] - b[:-1]
        drop = optional[k] & ((lengths == 0) | (~marked[k] & (lengths < min_pause)))
        b = b.copy()
        for u in np.flatnonzero(drop):
            b[u + 1] = b[u]
        keep = ~drop
        template = replace(expanded[k], units=tuple(
            u for u, kept in zip(expanded[k].units, keep, strict=True) if kept))
        # a boundary lies between the last frame of one unit and the first of the next, half a
        # hop before that frame's centre
        times = (np.append(b[:-1][keep], b[-1]).astype(float) - 0.5) * HMM_HOP_SECONDS
        out.append(retime(template, tidy_bounds(times, utterance.end), utterance.source))
    return out


__all__ = [
    "ADAPT_CONVERGED",
    "ADAPT_ITERATIONS",
    "ADAPT_RADIUS",
    "MIN_PAUSE_SECONDS",
    "OPTIONAL_PAUSE",
    "PRIOR_FRAMES",
    "SKIP_MARKED_PAUSE",
    "STATES_PER_UNIT",
    "VARIANCE_FLOOR",
    "adapt_alignments",
    "with_optional_pauses",
]
