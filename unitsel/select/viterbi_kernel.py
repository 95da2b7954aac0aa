"""The compiled kernel of the exact Viterbi search (:mod:`unitsel.select.viterbi`, DESIGN.md §4).

Its own module so that numba is imported (and the cached machine code loaded, ``cache=True``)
only by a search that runs compiled: :func:`unitsel.select.viterbi.search` runs small lattices
in numpy in a process that has not loaded it.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def join_step(accumulated_prev, h_last, w_last, recording_prev, position_prev, h_first, w_first,
               recording, position, inverse_height_span, inverse_width_span, join_weight,
               accumulated, backpointer):
    """Best predecessor of every candidate of one column (arrays are per-column views)."""
    for j in range(h_first.shape[0]):
        accumulated[j] = np.inf
        backpointer[j] = 0
    # Predecessors in ascending order with a strict "<": the lowest index wins ties.
    for i in range(accumulated_prev.shape[0]):
        best_i, h_i, w_i = accumulated_prev[i], h_last[i], w_last[i]
        recording_i, next_position = recording_prev[i], position_prev[i] + 1
        for j in range(h_first.shape[0]):
            # DESIGN.md §4: SD = |Ha - Hb|/(max H - min H) + |Wa - Wb|/(max W - min W).
            shape = (abs(h_i - h_first[j]) * inverse_height_span
                     + abs(w_i - w_first[j]) * inverse_width_span)
            if recording[j] == recording_i and position[j] == next_position:
                shape = 0.0  # consecutive clips of one recording join for free
            cost = best_i + join_weight * shape
            # Branch-free update: unconditional stores let LLVM vectorise the j loop.
            better = cost < accumulated[j]
            accumulated[j] = cost if better else accumulated[j]
            backpointer[j] = i if better else backpointer[j]


@numba.njit(cache=True)
def viterbi_kernel(offsets, target, h_first, w_first, h_last, w_last, recording, position,
                    inverse_height_span, inverse_width_span, join_weight):
    n_columns = offsets.shape[0] - 1
    accumulated = np.empty(target.shape[0])  # best cost of a path ending at each candidate
    backpointer = np.zeros(target.shape[0], dtype=np.int64)  # its predecessor in its column
    accumulated[offsets[0]:offsets[1]] = target[offsets[0]:offsets[1]]
    for n in range(1, n_columns):
        p, c = slice(offsets[n - 1], offsets[n]), slice(offsets[n], offsets[n + 1])
        join_step(accumulated[p], h_last[p], w_last[p], recording[p], position[p],
                   h_first[c], w_first[c], recording[c], position[c],
                   inverse_height_span, inverse_width_span, join_weight,
                   accumulated[c], backpointer[c])
        accumulated[c] += target[c]
    last = accumulated[offsets[n_columns - 1]:offsets[n_columns]]
    end = 0
    for j in range(1, last.shape[0]):  # strict "<": the lowest index wins ties
        if last[j] < last[end]:
            end = j
    choice = np.empty(n_columns, dtype=np.int64)
    choice[n_columns - 1] = end
    for n in range(n_columns - 1, 0, -1):
        choice[n - 1] = backpointer[offsets[n] + choice[n]]
    return choice, last[end]


__all__ = ["join_step", "viterbi_kernel"]
