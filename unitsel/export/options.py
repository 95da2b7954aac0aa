"""The choices a user makes about cue files, as Rhubarb Lip Sync's options (DESIGN.md §1).

=========================  ===================================  ==============================
:class:`CueOptions`        Rhubarb (``rhubarb/src/rhubarb/``    applies to
                           ``main.cpp``)
=========================  ===================================  ==============================
``extended_shapes``        ``--extendedShapes`` (default GHX)   rhubarb-tsv/json/xml, .dat
``dat_frame_rate``         ``--datFrameRate``                   moho-dat, opentoonz-dat
``dat_preston_blair``      ``--datUsePrestonBlair``             moho-dat
=========================  ===================================  ==============================

``extended_shapes`` names which of the optional shapes G, H, X the user draws; the six basic
shapes A–F are always used (``""`` = A–F only; Rhubarb's ``getTargetShapeSet`` also accepts the
letters A–F, which change nothing). Shapes not drawn become their basic shape (G → A, H → C,
X → A, Rhubarb's ``getBasicShape``).

``dat_frame_rate`` is the frame rate of the .dat keys; unlike Rhubarb (no video, default 24)
the default is the frame rate of the video written beside the cues, so each key falls on the
frame that shows its shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from unitsel.errors import UnitselError

BASIC_SHAPES = "ABCDEF"
EXTENDED_SHAPES = "GHX"

#: Accepted ``dat_frame_rate``. Rhubarb refuses rates outside 24–100 fps (``DatExporter.cpp``:
#: its keys come from cue starts on a 0.01 s timeline, which drop frames below 24 fps); ours
#: sample each frame from the exact timeline, so slow rates (12 fps animation "on twos") work.
DAT_FRAME_RATE_RANGE = (1.0, 1000.0)


def parse_extended_shapes(text: str) -> str:
    """The extended shapes named by ``text`` (any order and case, A–F allowed and ignored), as
    a sorted string of G, H, X.

    Raises
    ------
    UnitselError
        For a letter that is not a Rhubarb shape.
    """
    letters = text.strip().upper()
    wrong = sorted({c for c in letters if c not in BASIC_SHAPES + EXTENDED_SHAPES})
    if wrong:
        raise UnitselError(
            f"--extended-shapes {text!r}: {''.join(wrong)!r} is not a Rhubarb mouth shape; give "
            f"some of {EXTENDED_SHAPES} (default {EXTENDED_SHAPES}; \"\" for the six basic shapes "
            f"A-F only)")
    return "".join(s for s in EXTENDED_SHAPES if s in letters)


@dataclass(frozen=True)
class CueOptions:
    """Options of the cue formats (module docstring); checked when made.

    Attributes
    ----------
    extended_shapes : str
        Which of G, H, X to use (default all three).
    dat_frame_rate : float, optional
        Frame rate of .dat keys (default: the track's).
    dat_preston_blair : bool
        moho-dat writes Preston Blair names (MBP, etc, E, AI, O, U, FV, L, rest).
    """

    extended_shapes: str = EXTENDED_SHAPES
    dat_frame_rate: float | None = None
    dat_preston_blair: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "extended_shapes", parse_extended_shapes(self.extended_shapes))
        if self.dat_frame_rate is not None:
            rate = self.dat_frame_rate
            low, high = DAT_FRAME_RATE_RANGE
            if not (isinstance(rate, int | float) and math.isfinite(rate) and low <= rate <= high):
                raise UnitselError(f"--dat-frame-rate must be a number of frames per second "
                                   f"from {low:g} to {high:g}, got {rate!r}")
            object.__setattr__(self, "dat_frame_rate", float(rate))


__all__ = ["BASIC_SHAPES", "DAT_FRAME_RATE_RANGE", "EXTENDED_SHAPES", "CueOptions",
           "parse_extended_shapes"]
