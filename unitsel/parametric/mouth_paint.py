"""The demo speaker's lips and inner mouth, painted over the warped photo (DESIGN.md §7).

The lips
    The photo's pale lips are tinted towards :data:`LIP_TINT` (its shading kept) with a little
    shadow in each corner, deeper as the lips round (:func:`tint_lips`), so that the lips and
    their corners read as such — to a viewer and to dlib, whose width measurement follows the
    corners.

The inner mouth
    Inside the inner-lip contour (a centripetal Catmull-Rom curve through 60–67,
    :func:`smooth_closed_curve`) the mouth is painted, 4x supersampled (:func:`paint_mouth`): a
    dark cavity, a tongue, lower teeth that move with the jaw and upper teeth fixed to the skull
    in front of them, in the photo's own tooth colour, shaded towards the corners, with a dark rim
    at the lips' inner edge; closed lips get a thin dark seam line.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from unitsel.face.canonical import apply_transform, compose, invert_transform
from unitsel.parametric.dvm import INNER, JAW
from unitsel.parametric.mouth_geometry import MouthGeometry

_SUPERSAMPLE = 4
CAVITY = np.array([52.0, 18.0, 22.0])
"""RGB of the mouth cavity (darkened under the upper lip)."""
TONGUE = np.array([168.0, 82.0, 86.0])
"""RGB of the tongue."""
UPPER_TEETH_EDGE = 0.06
"""Upper incisal edge below the closed-lip seam (canonical units, fixed to the skull)."""
LOWER_TEETH_EDGE = 0.03
"""Lower incisal edge below the seam with the jaw closed (moves with the jaw, at
:data:`LOWER_TEETH_JAW` of the chin's displacement)."""
LOWER_TEETH_JAW = 0.75
TEETH_HALF_WIDTH = 0.36
RIM_DARKENING, RIM_WIDTH = 0.6, 1.0
"""Darkening at the inner-lip contour inside the opening, fading over this many pixels."""
SEAM_CLOSED = 0.03
"""Inner openings below this get a dark seam line along the lips (fading as they part)."""
LIP_TINT = np.array([178.0, 88.0, 96.0])
"""Lip colour the photo's pale lips are tinted towards (so that lips read as lips)."""
LIP_TINT_STRENGTH = 0.6
CORNER_SHADOW = 0.25
CORNER_SHADOW_RADIUS = 0.035
"""Darkening and length scale r (canonical units) of the shadow in each mouth corner."""
CORNER_SHADOW_SHAPE = (1.8, 0.5)
"""The corner shadow's Gaussian widths along the lip line and across it, in r: a crease where
the lips meet, not a round spot (which read as a dark dot beside the mouth; a newcomer saw it)."""
CORNER_SHADOW_INSET = 0.7
"""How far inside the corner (towards the mouth's centre, in r) the shadow is centred: close
enough that dlib still finds the corner where the lips end. Chosen on 5 Mandarin sentences by
unit selection from the rebuilt 45-sentence demo corpus (the independent articulation meter;
README, demo speaker articulation): rounded/spread 0.84–0.90 and worst closures ≤ 0.018, as
with the round spot (0.84–0.88, ≤ 0.038); centred 1 r in, one sentence rounded to only 0.91,
and 0.4 r in left a bilabial of the test corpus 0.038 above rest."""
ROUNDED_CORNER_SHADOW = 0.15
"""Extra corner darkening of fully rounded lips (the corners of pursed lips sit deeper)."""


@functools.cache
def _hermite_basis(samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The cubic Hermite basis at ``samples`` steps of a span, shape (1, samples, 1) each."""
    s = np.linspace(0.0, 1.0, samples, endpoint=False)[None, :, None]
    basis = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    for b in basis:
        b.setflags(write=False)  # shared by every call
    return basis


@functools.cache
def _neighbours(n: int) -> np.ndarray:
    """Indices of the previous, next and next-but-one point of a closed polygon of ``n``."""
    index = np.arange(n)
    neighbours = np.stack([(index - 1) % n, (index + 1) % n, (index + 2) % n])
    neighbours.setflags(write=False)  # shared by every call
    return neighbours


def smooth_closed_curve(points: np.ndarray, samples: int = 6) -> np.ndarray:
    """A closed centripetal Catmull-Rom curve through ``points`` (N, 2), ``samples`` per span.

    It passes through every point (so the painted mouth keeps the landmarks' measurements) and
    rounds the polygon between them; a span of coincident points (closed lips) stays a point.
    """
    p1 = np.asarray(points, dtype=np.float64)
    p0, p2, p3 = p1[_neighbours(len(p1))]
    # the three knot intervals at once: |b - a| ** 0.5 (np.linalg.norm's own sum of squares)
    steps = np.stack([p1 - p0, p2 - p1, p3 - p2])
    knots = np.maximum(np.sqrt(np.add.reduce(steps * steps, axis=2)) ** 0.5, 1e-6)[..., None]
    d01, d12, d23 = knots
    # tangents of the centripetal parameterisation (Yuksel et al. 2011), Hermite form
    m1 = (p2 - p1) + d12 * ((p1 - p0) / d01 - (p2 - p0) / (d01 + d12))
    m2 = (p2 - p1) + d12 * ((p3 - p2) / d23 - (p3 - p1) / (d12 + d23))
    h00, h10, h01, h11 = _hermite_basis(samples)
    curve = (h00 * p1[:, None] + h10 * m1[:, None] + h01 * p2[:, None] + h11 * m2[:, None])
    return curve.reshape(-1, 2)


def tint_lips(image: np.ndarray, canonical: np.ndarray, to_image: np.ndarray,
              lip_colour: np.ndarray, rounding: float = 0.0) -> None:
    """Tint the lips (between the outer and inner contours) towards :data:`LIP_TINT`, keeping
    the photo's shading, in place.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        The warped frame, changed in place.
    canonical : ndarray, shape (68, 2)
        The frame's landmarks in the canonical frame.
    to_image : ndarray, shape (2, 3)
        Canonical frame → image pixels.
    lip_colour : ndarray, shape (3,)
        The photo's own lip colour (the tint is relative to it).
    rounding : float
        The frame's ``protrusion`` (0-1): deepens the corner shadow.
    """
    outer = smooth_closed_curve(apply_transform(to_image, canonical[48:60]))
    inner = smooth_closed_curve(apply_transform(to_image, canonical[60:68]))
    height, width = image.shape[:2]
    radius = CORNER_SHADOW_RADIUS * pixels_per_unit(to_image)
    along, across = (radius * s for s in CORNER_SHADOW_SHAPE)
    pad = max(3, int(np.ceil(3.0 * along)))  # the corner shadows fit in
    x0 = max(int(np.floor(outer[:, 0].min())) - pad, 0)
    y0 = max(int(np.floor(outer[:, 1].min())) - pad, 0)
    x1 = min(int(np.ceil(outer[:, 0].max())) + pad + 1, width)
    y1 = min(int(np.ceil(outer[:, 1].max())) + pad + 1, height)
    if x1 <= x0 or y1 <= y0:
        return
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    offset = np.array([x0, y0])
    cv2.fillPoly(mask, [np.round((outer - offset) * 16).astype(np.int32)], 255, cv2.LINE_AA, 4)
    cv2.fillPoly(mask, [np.round((inner - offset) * 16).astype(np.int32)], 0, cv2.LINE_AA, 4)
    alpha = cv2.GaussianBlur(mask.astype(np.float32) / 255.0, (0, 0), 0.7)
    alpha = (LIP_TINT_STRENGTH * alpha)[..., None]
    gain = LIP_TINT / np.maximum(lip_colour, 1.0)
    roi = image[y0:y1, x0:x1].astype(np.float32)
    roi *= 1.0 + alpha * (gain - 1.0)
    # the corners of the mouth sit in a little shadow: a crease along the lip line
    rows, cols = np.mgrid[y0:y1, x0:x1].astype(np.float32)
    darkening = CORNER_SHADOW + ROUNDED_CORNER_SHADOW * float(np.clip(rounding, 0.0, 1.0))
    corners = apply_transform(to_image, canonical[[48, 54]])
    centre = corners.mean(axis=0)
    for corner in corners:
        inward = (centre - corner) / max(float(np.linalg.norm(centre - corner)), 1e-9)
        x, y = corner + CORNER_SHADOW_INSET * radius * inward
        d_along = (cols - x) * inward[0] + (rows - y) * inward[1]
        d_across = (rows - y) * inward[0] - (cols - x) * inward[1]
        shadow = np.exp(-0.5 * ((d_along / along) ** 2 + (d_across / across) ** 2))
        roi *= (1.0 - darkening * shadow)[..., None]
    image[y0:y1, x0:x1] = np.clip(roi + 0.5, 0, 255).astype(np.uint8)


def pixels_per_unit(to_image: np.ndarray) -> float:
    """Image pixels per canonical unit of a canonical → image similarity ``(2, 3)``."""
    return float(np.sqrt(abs(np.linalg.det(np.asarray(to_image)[:, :2]))))


def paint_mouth(image: np.ndarray, canonical: np.ndarray, params: np.ndarray,
                to_image: np.ndarray, geometry: MouthGeometry, teeth_colour: np.ndarray,
                lip_colour: np.ndarray) -> None:
    """Paint the inner mouth inside the inner-lip contour, in place (module docstring).

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        The warped frame, changed in place.
    canonical : ndarray, shape (68, 2)
        The frame's landmarks in the canonical frame.
    params : ndarray, shape (5,)
        The frame's DVM parameters (:data:`unitsel.parametric.dvm.PARAMETERS` order).
    to_image : ndarray, shape (2, 3)
        Canonical frame → image pixels.
    geometry : MouthGeometry
        The speaker's mouth proportions (centre line and closed-lip seam).
    teeth_colour, lip_colour : ndarray, shape (3,)
        The photo's own colours.
    """
    inner_height = float(params[INNER])
    contour = smooth_closed_curve(apply_transform(to_image, canonical[60:68]))
    if inner_height < SEAM_CLOSED:
        # 48 → 60 … 64 → 54 along the lips' meeting line (six spans of the closed curve)
        line = smooth_closed_curve(canonical[[48, 60, 61, 62, 63, 64, 54]])[:37]
        seam = apply_transform(to_image, line)
        layer = image.copy()
        cv2.polylines(layer, [np.round(seam * 16).astype(np.int32)], False,
                      tuple(float(c) for c in 0.45 * lip_colour), 1, cv2.LINE_AA, 4)
        alpha = 0.7 * (1.0 - inner_height / SEAM_CLOSED)
        cv2.addWeighted(layer, alpha, image, 1 - alpha, 0, dst=image)
    if inner_height < 0.004:
        return
    height, width = image.shape[:2]
    x0 = max(int(np.floor(contour[:, 0].min())) - 2, 0)
    y0 = max(int(np.floor(contour[:, 1].min())) - 2, 0)
    x1 = min(int(np.ceil(contour[:, 0].max())) + 3, width)
    y1 = min(int(np.ceil(contour[:, 1].max())) + 3, height)
    if x1 <= x0 or y1 <= y0:
        return
    s = _SUPERSAMPLE
    shape = ((y1 - y0) * s, (x1 - x0) * s)
    # canvas pixel centre -> image position -> canonical position
    to_canvas = compose(np.array([[s, 0, -x0 * s + (s - 1) / 2], [0, s, -y0 * s + (s - 1) / 2]]),
                        to_image)
    back = invert_transform(to_canvas)
    rows, cols = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float64)
    x = back[0, 0] * cols + back[0, 1] * rows + back[0, 2] - geometry.centre_x
    y = back[1, 0] * cols + back[1, 1] * rows + back[1, 2]

    seam = geometry.seam_y
    jaw = float(params[JAW])
    upper_lip = canonical[62, 1]
    lower_lip = canonical[66, 1]
    side = np.clip(np.abs(x) / TEETH_HALF_WIDTH, 0, 1)
    upper_edge = seam + UPPER_TEETH_EDGE - 0.07 * side**2
    lower_edge = seam + LOWER_TEETH_EDGE + LOWER_TEETH_JAW * jaw + 0.05 * side**2
    upper_teeth = (y < upper_edge) & (np.abs(x) < TEETH_HALF_WIDTH)
    lower_teeth = (y > lower_edge) & (np.abs(x) < TEETH_HALF_WIDTH * 0.9)
    mid = 0.5 * (upper_lip + lower_lip)
    tongue_top = max(seam + LOWER_TEETH_EDGE + LOWER_TEETH_JAW * jaw - 0.07, mid)
    tongue = (x / (0.7 * TEETH_HALF_WIDTH)) ** 2 + ((y - lower_lip) / max(
        lower_lip - tongue_top, 0.02)) ** 2 < 1

    depth = np.clip((y - upper_lip) / max(lower_lip - upper_lip, 1e-3), 0, 1)
    colour = np.empty((*shape, 3))
    colour[:] = CAVITY
    colour *= (0.55 + 0.45 * depth)[..., None]  # shadow under the upper lip
    colour[tongue] = TONGUE * (0.75 + 0.25 * depth[tongue, None])
    teeth = teeth_colour
    shade = (1.0 - 0.55 * side**2)[..., None]
    gaps = np.ones_like(x)
    for gap in (0.0, 0.12, 0.21, 0.28):  # between incisors, laterals and canines
        gaps = np.minimum(gaps, np.where(np.abs(np.abs(x) - gap) < 0.006, 0.8, 1.0))
    colour[lower_teeth] = (0.8 * teeth * shade * gaps[..., None])[lower_teeth]
    lip_shadow = np.clip((y - upper_lip) / 0.05, 0, 1) * 0.3 + 0.7
    colour[upper_teeth] = (teeth * shade * (gaps * lip_shadow)[..., None])[upper_teeth]

    mask = np.zeros(shape, np.uint8)
    polygon = apply_transform(to_canvas, smooth_closed_curve(canonical[60:68]))
    cv2.fillPoly(mask, [np.round(polygon * 16).astype(np.int32)], 255, cv2.LINE_AA, 4)
    # the lips' wet inner edge and their shadow: a dark rim just inside the opening
    rim = cv2.distanceTransform(mask, cv2.DIST_L2, 3) / s  # image pixels from the contour
    colour *= (1.0 - RIM_DARKENING * np.clip(1.0 - rim / RIM_WIDTH, 0, 1))[..., None]
    size = (x1 - x0, y1 - y0)
    small = cv2.resize(np.clip(colour, 0, 255).astype(np.float32), size,
                       interpolation=cv2.INTER_AREA)
    alpha = cv2.resize(mask.astype(np.float32) / 255.0, size, interpolation=cv2.INTER_AREA)
    roi = image[y0:y1, x0:x1].astype(np.float32)
    image[y0:y1, x0:x1] = np.clip(roi + alpha[..., None] * (small - roi) + 0.5, 0,
                                  255).astype(np.uint8)


__all__ = [
    "CAVITY",
    "CORNER_SHADOW",
    "CORNER_SHADOW_RADIUS",
    "LIP_TINT",
    "LIP_TINT_STRENGTH",
    "LOWER_TEETH_EDGE",
    "LOWER_TEETH_JAW",
    "RIM_DARKENING",
    "RIM_WIDTH",
    "ROUNDED_CORNER_SHADOW",
    "SEAM_CLOSED",
    "TEETH_HALF_WIDTH",
    "TONGUE",
    "UPPER_TEETH_EDGE",
    "paint_mouth",
    "pixels_per_unit",
    "smooth_closed_curve",
    "tint_lips",
]
