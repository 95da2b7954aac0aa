"""What the search's corpus statistics share (DESIGN.md §4): the versioned JSON documents of
confusion trees and hardness, and the per-unit feature samples both are estimated from.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

#: Version of the confusion-tree and hardness JSON documents.
FORMAT_VERSION = 1


def check_format(data: Mapping, expected: str) -> None:
    """Check a document's ``format`` and ``version`` fields (absent ones pass).

    Raises
    ------
    ValueError
        For another format, or a version this unitsel does not read (the message says to
        rebuild the corpus statistics).
    """
    fmt = data.get("format", expected)
    if fmt != expected:
        raise ValueError(f"expected a {expected!r} document, got format {fmt!r}")
    version = data.get("version", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise ValueError(
            f"{expected} version {version!r} is not supported (this unitsel reads version "
            f"{FORMAT_VERSION}); rebuild the corpus statistics with this version"
        )


def sample_arrays(samples: Mapping[str, ArrayLike]) -> dict[str, np.ndarray]:
    """Validate ``samples[label]`` as (n_k, d) finite float arrays of one common d.

    Raises
    ------
    ValueError
        For a sample that is not 2-d, has another width or holds NaN/infinite features (the
        message names the label).
    """
    arrays: dict[str, np.ndarray] = {}
    width = None
    for label, value in samples.items():
        array = np.asarray(value, dtype=np.float64)
        if array.size == 0:
            arrays[label] = array.reshape(0, width or 0)
            continue
        if array.ndim != 2:
            raise ValueError(
                f"samples of {label!r} must be an (instances, features) array, "
                f"got shape {array.shape}"
            )
        if width is None:
            width = array.shape[1]
        elif array.shape[1] != width:
            raise ValueError(
                f"samples of {label!r} have {array.shape[1]} features, the others {width}"
            )
        finite = np.isfinite(array).all(axis=1)
        if not finite.all():
            raise ValueError(
                f"samples of {label!r}: instance {int(np.flatnonzero(~finite)[0])} has NaN or "
                "infinite features; drop frames without a reliable face before estimating"
            )
        arrays[label] = array
    if width is not None:
        arrays = {k: v.reshape(len(v), width) for k, v in arrays.items()}
    return arrays


__all__ = ["FORMAT_VERSION", "check_format", "sample_arrays"]
