"""The tracker's own Savitzky–Golay filter equals SciPy's (unitsel.face.savgol)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_coeffs as scipy_coeffs
from scipy.signal import savgol_filter as scipy_filter

from unitsel.face.savgol import savgol_coeffs, savgol_filter


@pytest.mark.parametrize(("window", "order"), [(5, 2), (7, 2), (3, 1), (9, 3), (5, 0)])
def test_coefficients_and_filter_equal_scipys(window, order):
    rng = np.random.default_rng(window * 10 + order)
    for pos in range(window):
        np.testing.assert_allclose(savgol_coeffs(window, order, pos),
                                   scipy_coeffs(window, order, pos=pos, use="dot"),
                                   rtol=1e-9, atol=1e-12)
    for n in (window, window + 1, 40):
        samples = rng.normal(size=(n, 68, 2)) * 50 + 200
        np.testing.assert_allclose(savgol_filter(samples, window, order),
                                   scipy_filter(samples, window, order, axis=0, mode="interp"),
                                   rtol=1e-9, atol=1e-9)


def test_bad_windows_are_refused():
    with pytest.raises(ValueError, match="polyorder"):
        savgol_coeffs(3, 3)
    with pytest.raises(ValueError, match="longer"):
        savgol_filter(np.zeros((4, 2)), 5, 2)
