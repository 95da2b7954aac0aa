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

import numba
import numpy as np

from corpus_tools.aligner.features import HMM_HOP_SECONDS
from corpus_tools.aligner.transcript import retime, tidy_bounds
from unitsel.speech import enforce_min_durations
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


@numba.njit(cache=True)
def _banded_viterbi(features, means, inv_vars, log_norms, lo, hi):  # pragma: no cover
    """Most likely state per frame of a left-to-right chain (stay or advance one state; start
    in state 0, end in the last), frame t restricted to states lo[t] <= s < hi[t]; Gaussian
    log-likelihoods with diagonal covariance. Returns -1s when no path fits the window."""
    n_frames, dim = features.shape
    n_states = means.shape[0]
    width = 0
    for t in range(n_frames):
        width = max(width, hi[t] - lo[t])
    advanced = np.zeros((n_frames, width), np.bool_)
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
                stay = -np.inf
                if lo[t - 1] <= s < hi[t - 1]:
                    stay = previous[s - lo[t - 1]]
                advance = -np.inf
                if s > 0 and lo[t - 1] <= s - 1 < hi[t - 1]:
                    advance = previous[s - 1 - lo[t - 1]]
                if advance > stay:
                    best = advance
                    advanced[t, s - lo[t]] = True
                else:
                    best = stay
                if best == -np.inf:
                    continue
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
        if t > 0 and advanced[t, s - lo[t]]:
            s -= 1
    return states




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
    radius = round(ADAPT_RADIUS / HMM_HOP_SECONDS)
    for _ in range(iterations):
        trained = [k for k, ok in enumerate(usable) if ok]
        if not trained:
            break
        models = _UnitModels([utterances[k] for k in trained], [features[k] for k in trained],
                             [states[k] for k in trained])
        changed = frames = 0
        for k in trained:
            lo, hi = _state_window(bounds[k], radius)
            chain = _banded_viterbi(features[k], *models.chain(utterances[k]), lo, hi)
            if chain[0] < 0:  # no path inside the window: keep the previous alignment
                continue
            changed += int(np.count_nonzero(chain != states[k]))
            frames += len(chain)
            states[k] = chain
            starts = np.searchsorted(chain // STATES_PER_UNIT,
                                     np.arange(len(utterances[k].units)), side="left")
            bounds[k] = np.append(starts, len(chain)).astype(np.int64)
        if not frames or changed / frames < ADAPT_CONVERGED:
            break
    out = []
    for utterance, b, ok in zip(utterances, bounds, usable, strict=True):
        if not ok:
            out.append(utterance)
            continue
        # a boundary lies between the last frame of one unit and the first of the next, half a
        # hop before that frame's centre
        times = (b.astype(float) - 0.5) * HMM_HOP_SECONDS
        out.append(retime(utterance, tidy_bounds(times, utterance.end), utterance.source))
    return out


__all__ = [
    "ADAPT_CONVERGED",
    "ADAPT_ITERATIONS",
    "ADAPT_RADIUS",
    "PRIOR_FRAMES",
    "STATES_PER_UNIT",
    "VARIANCE_FLOOR",
    "adapt_alignments",
]
