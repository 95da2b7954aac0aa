"""Savitzky–Golay smoothing of landmark tracks (the tracker's zero-phase filter, DESIGN.md §6).

The same least-squares polynomial fits as ``scipy.signal.savgol_coeffs`` / ``savgol_filter``
with ``mode="interp"`` (equal to within floating-point rounding, checked by a test), written
out here because importing ``scipy.signal`` costs ~1.3 s of CPU in every process that measures
a recording — a corpus build's worker, the demo speaker's build — for a 5-tap filter.
"""

from __future__ import annotations

import numpy as np


def savgol_coeffs(window: int, polyorder: int, pos: int | None = None) -> np.ndarray:
    """Weights ``w`` (length ``window``) such that ``w @ samples`` is the value at position
    ``pos`` (default the centre) of the degree-``polyorder`` least-squares polynomial through
    ``window`` equally spaced samples (scipy's ``use="dot"``)."""
    if polyorder >= window:
        raise ValueError(f"polyorder {polyorder} must be less than the window {window}")
    if pos is None:
        pos = window // 2
    x = np.arange(-pos, window - pos, dtype=np.float64)
    vandermonde = x ** np.arange(polyorder + 1).reshape(-1, 1)  # (polyorder + 1, window)
    unit = np.zeros(polyorder + 1)
    unit[0] = 1.0
    return np.linalg.lstsq(vandermonde, unit, rcond=None)[0]


def savgol_filter(samples: np.ndarray, window: int, polyorder: int) -> np.ndarray:
    """Smooth ``samples`` along axis 0 (scipy's ``savgol_filter(..., axis=0, mode="interp")``):
    each sample replaced by the centred fit of its window; the first and last ``window // 2``
    samples by the fit of the first (last) whole window, evaluated at their positions."""
    samples = np.asarray(samples, dtype=np.float64)
    n = samples.shape[0]
    if window > n:
        raise ValueError(f"the window {window} is longer than the {n} samples")
    half = window // 2
    flat = samples.reshape(n, -1)
    out = np.empty_like(flat)
    centre = savgol_coeffs(window, polyorder)
    windows = np.lib.stride_tricks.sliding_window_view(flat, window, axis=0)  # (n-w+1, d, w)
    out[half:n - half] = windows @ centre
    edges = np.stack([savgol_coeffs(window, polyorder, pos=k) for k in range(window)])
    out[:half] = edges[:half] @ flat[:window]
    out[n - half:] = edges[window - half:] @ flat[n - window:]
    return out.reshape(samples.shape)


__all__ = ["savgol_coeffs", "savgol_filter"]
