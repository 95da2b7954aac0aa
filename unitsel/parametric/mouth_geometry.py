"""The demo speaker's mouth: 68 landmarks from DVM parameters (DESIGN.md §7).

Landmarks from parameters (:class:`MouthGeometry`, in the canonical frame of
:mod:`unitsel.face.canonical`; the demo speaker, :mod:`unitsel.parametric.demo_speaker`, warps
its photo to them)
    The mouth is rebuilt from the parameters on the photo's own proportions (the symmetrised
    horizontal place of every lip point, the thickness profile of each lip with its Cupid's
    bow, the share of the thickness in the upper lip, the inset of the inner corners):

    - corners 48/54 at ``width / 2`` either side of the mouth's centre line, at one height;
      inner corners 60/64 the photo's inset inwards, and further in as the lips round
      (:data:`ROUNDING_INSET`: a small oval opening, not a slit from corner to corner);
    - the inner opening parts 62 from 66 by exactly ``inner_height``: the upper lip rises by
      ``K_UPPER * inner_height - K_JAW_UPPER * jaw`` (pulled down when the jaw opens but the
      lips stay shut), the lower lip drops by the rest; the other inner points lie on
      ``(1 - u^2)^e`` between the corners (a lens, rounder as ``protrusion`` grows);
    - the outer contour lies the lip thickness (``outer_height - inner_height``, split as in
      the photo) above and below, following the photo's thickness profile;
    - the corners keep :data:`SMILE_KEPT` of the photo's smile, follow the middle of the
      opening down, and lose most of the smile as the lips round;
    - ``jaw`` moves the chin (8) down by exactly ``jaw`` and the jaw line 4–12 by a share;
    - a blink closes the eyelids: upper-lid points 37, 38, 43, 44 go most of the way down to
      the lower lid, whose points 40, 41, 46, 47 rise a little.

    So the rendered landmarks measure exactly the track's ``outer_height``, ``inner_height``
    and ``width`` (:func:`ground_truth_lips`): eye corners and nose, which set the pose, never
    move except with the head.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from unitsel.errors import UnitselError
from unitsel.face.canonical import apply_transform, lip_measurements, to_canonical_transform
from unitsel.parametric.dvm import INNER, JAW, OUTER, PROTRUSION, WIDTH

K_UPPER = 0.2
"""Share of the inner opening that the upper lip rises."""
K_JAW_UPPER = 0.15
"""Per unit of jaw opening, how far the upper lip is pulled down (lips shut, jaw open)."""
CORNER_FOLLOW = 0.6
"""How far the corners follow the middle of the opening down."""
SMILE_KEPT = 0.6
"""Share of the photo's smile (corners above the seam) kept at rest: it speaks, not grins."""
ROUNDING_UNSMILES = 0.8
"""Share of the remaining smile that full rounding takes away (pursed lips do not smile)."""
ROUNDING_INSET = 0.3
"""Share of the half width by which full rounding draws the inner corners further in: the
opening of rounded lips is a small oval in the middle, not a slit from corner to corner."""
JAW_SHARE = {4: 0.1, 5: 0.3, 6: 0.55, 7: 0.85, 8: 1.0, 9: 0.85, 10: 0.55, 11: 0.3, 12: 0.1}
"""Share of the jaw opening by which each jaw-line landmark moves down."""
_MIRROR = {49: 53, 50: 52, 55: 59, 56: 58, 61: 63, 65: 67}
_UPPER_OUTER, _LOWER_OUTER = (49, 50, 51, 52, 53), (55, 56, 57, 58, 59)
_UPPER_INNER, _LOWER_INNER = (61, 62, 63), (65, 66, 67)
_EYELIDS = ((37, 41), (38, 40), (43, 47), (44, 46))  # (upper, lower) pairs
BLINK_UPPER, BLINK_LOWER = 0.8, 0.12
"""Shares of the lid gap that the upper and lower lid cover in a full blink."""


def _interp_contour(x: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    order = np.argsort(xs)
    return float(np.interp(x, np.asarray(xs)[order], np.asarray(ys)[order]))


@dataclass(frozen=True)
class MouthGeometry:
    """A speaker's mouth proportions, and landmarks for any DVM parameters (module docstring).

    Build with :meth:`from_rest` from a face's landmarks in the canonical frame; any frontal
    face works (the demo photo, ``unitsel.face.canonical.MEAN_SHAPE``).
    """

    rest: np.ndarray  # (68, 2) canonical landmarks of the face at rest
    centre_x: float
    seam_y: float  # where the lips meet in the middle when closed
    corner_y: float  # height of the corners at rest
    inset: float  # inner corner inset, share of the half width
    upper_share: float  # share of the lip thickness in the upper lip
    u: dict  # landmark -> horizontal place: share of the (inner) half width, -1 .. 1
    thickness: dict  # outer landmark -> its lip's thickness there over the thickness mid-lip

    @classmethod
    def from_rest(cls, rest: np.ndarray) -> MouthGeometry:
        """Measure the proportions of a face at rest (landmarks in the canonical frame)."""
        r = np.asarray(rest, dtype=np.float64)
        centre_x = 0.5 * (r[48, 0] + r[54, 0])
        half = 0.5 * abs(r[54, 0] - r[48, 0])
        inset = 0.5 * (abs(r[60, 0] - r[48, 0]) + abs(r[54, 0] - r[64, 0])) / half
        inner_half = half * (1 - inset)
        seam_y = 0.5 * (r[62, 1] + r[66, 1])
        corner_y = 0.25 * (r[48, 1] + r[54, 1] + r[60, 1] + r[64, 1])
        upper_thick = r[62, 1] - r[51, 1]
        lower_thick = r[57, 1] - r[66, 1]
        if not (half > 0.1 and upper_thick > 0 and lower_thick > 0):
            raise UnitselError("the face's mouth landmarks are not a frontal mouth at rest")
        upper_inner = [60, 61, 62, 63, 64]
        lower_inner = [64, 65, 66, 67, 60]
        u: dict[int, float] = {48: -1.0, 54: 1.0, 51: 0.0, 57: 0.0, 60: -1.0, 64: 1.0,
                               62: 0.0, 66: 0.0}
        thickness: dict[int, float] = {51: 1.0, 57: 1.0}
        for k in (*_UPPER_OUTER, *_LOWER_OUTER, *_UPPER_INNER, *_LOWER_INNER):
            if k in u:
                continue
            scale = inner_half if k >= 60 else half
            u[k] = float(np.clip((r[k, 0] - centre_x) / scale, -0.95, 0.95))
            if k < 60:
                if k in _UPPER_OUTER:
                    inner_y = _interp_contour(r[k, 0], r[upper_inner, 0], r[upper_inner, 1])
                    thickness[k] = (inner_y - r[k, 1]) / upper_thick
                else:
                    inner_y = _interp_contour(r[k, 0], r[lower_inner, 0], r[lower_inner, 1])
                    thickness[k] = (r[k, 1] - inner_y) / lower_thick
        # closed lips meet point for point: the inner lower points share the upper ones' places
        inner_place = 0.25 * sum(abs(u[k]) for k in (61, 63, 65, 67))
        for k in (61, 63, 65, 67):
            u[k] = math.copysign(inner_place, u[k])
        for a, b in _MIRROR.items():  # symmetrise
            place = 0.5 * (abs(u[a]) + abs(u[b]))
            u[a], u[b] = math.copysign(place, u[a]), math.copysign(place, u[b])
            if a < 60:
                profile = float(np.clip(0.5 * (thickness[a] + thickness[b]), 0.3, 2.0))
                thickness[a] = thickness[b] = profile
        return cls(r.copy(), float(centre_x), float(seam_y), float(corner_y), float(inset),
                   float(upper_thick / (upper_thick + lower_thick)), u, thickness)

    def landmarks(self, params: Sequence[float], blink: float = 0.0) -> np.ndarray:
        """The 68 canonical landmarks for one frame's parameters (:data:`PARAMETERS` order).

        ``inner_height`` below 0 is taken as 0, ``outer_height`` at least ``inner_height``.
        """
        p = np.asarray(params, dtype=np.float64)
        jaw = float(p[JAW])
        inner = max(float(p[INNER]), 0.0)
        outer = max(float(p[OUTER]), inner + 0.02)
        width = max(float(p[WIDTH]), 0.2)
        rounding = float(np.clip(p[PROTRUSION], 0.0, 1.0))
        out = self.rest.copy()
        cx = self.centre_x
        rise = K_UPPER * inner - K_JAW_UPPER * jaw  # negative: the upper lip is pulled down
        y62 = self.seam_y - rise
        y66 = y62 + inner
        thick = outer - inner
        upper_thick = self.upper_share * thick
        lower_thick = thick - upper_thick
        smile = max(self.seam_y - self.corner_y, 0.0)  # corners above the seam: a smile
        kept = SMILE_KEPT * (1.0 - ROUNDING_UNSMILES * rounding)
        corner = (self.seam_y - kept * smile
                  + CORNER_FOLLOW * (0.5 * (y62 + y66) - self.seam_y))
        half = 0.5 * width
        inner_half = half * max(1 - self.inset - ROUNDING_INSET * rounding, 0.2)
        upper_exponent = 1.0 - 0.4 * rounding  # lens (spread) .. ellipse (rounded)
        lower_exponent = 0.7 - 0.2 * rounding  # the lower lip hangs rounder

        def inner_y(u: float, mid: float) -> float:
            exponent = upper_exponent if mid <= corner else lower_exponent
            return corner + (mid - corner) * (1.0 - min(u * u, 1.0)) ** exponent

        out[48] = (cx - half, corner)
        out[54] = (cx + half, corner)
        out[60] = (cx - inner_half, corner)
        out[64] = (cx + inner_half, corner)
        for k in _UPPER_INNER:
            out[k] = (cx + self.u[k] * inner_half, inner_y(self.u[k], y62))
        for k in _LOWER_INNER:
            out[k] = (cx + self.u[k] * inner_half, inner_y(self.u[k], y66))
        for k in _UPPER_OUTER:
            u_inner = self.u[k] * half / inner_half
            out[k] = (cx + self.u[k] * half,
                      inner_y(u_inner, y62) - upper_thick * self.thickness[k])
        for k in _LOWER_OUTER:
            u_inner = self.u[k] * half / inner_half
            out[k] = (cx + self.u[k] * half,
                      inner_y(u_inner, y66) + lower_thick * self.thickness[k])
        for k, share in JAW_SHARE.items():
            out[k, 1] += share * jaw
        if blink > 0:
            b = float(np.clip(blink, 0.0, 1.0))
            for upper, lower in _EYELIDS:
                gap = self.rest[lower, 1] - self.rest[upper, 1]
                out[upper, 1] += b * BLINK_UPPER * gap
                out[lower, 1] -= b * BLINK_LOWER * gap
        return out


def ground_truth_lips(landmarks: np.ndarray) -> np.ndarray:
    """Outer height, inner height and width of image landmarks, canonical units.

    Parameters
    ----------
    landmarks : ndarray, shape (..., 68, 2)
        Landmarks in image pixels (as
        :meth:`unitsel.parametric.demo_speaker.DemoSpeaker.landmarks_for` gives them).

    Returns
    -------
    ndarray, shape (..., 3), float32 — the columns of
    :func:`unitsel.face.canonical.lip_measurements`,
    measured in the pose-normalised frame exactly as the corpus builder does.
    """
    landmarks = np.asarray(landmarks, dtype=np.float64)
    return lip_measurements(apply_transform(to_canonical_transform(landmarks), landmarks))


__all__ = [
    "BLINK_LOWER",
    "BLINK_UPPER",
    "CORNER_FOLLOW",
    "JAW_SHARE",
    "K_JAW_UPPER",
    "K_UPPER",
    "ROUNDING_INSET",
    "ROUNDING_UNSMILES",
    "SMILE_KEPT",
    "MouthGeometry",
    "ground_truth_lips",
]
