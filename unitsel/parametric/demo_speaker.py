"""The demo speaker: a real face photo moved by DVM parameters (DESIGN.md §7).

The face
    scikit-image's ``astronaut`` image (``skimage.data.astronaut()``: NASA's portrait of Eileen
    Collins, public domain), scaled so that the eye centres are :data:`EYE_DISTANCE` pixels
    apart (GRID's framing) and cropped to a :data:`FRAME_SIZE` frame, is tracked once with the
    68-point model (:func:`unitsel.face.tracker.load_face_models`). The photo smiles with parted
    lips:
    the teeth inside its inner-lip contour are painted over with the lips' own colours
    (``cv2.inpaint``), so that lips pressed together show lip, not teeth, at their seam.

Landmarks from parameters (:class:`MouthGeometry`, in the canonical frame of
:mod:`unitsel.face.canonical`)
    The mouth is rebuilt from the parameters on the photo's own proportions (the symmetrised
    horizontal place of every lip point, the thickness profile of each lip with its Cupid's
    bow, the share of the thickness in the upper lip, the inset of the inner corners):

    - corners 48/54 at ``width / 2`` either side of the mouth's centre line, at one height;
      inner corners 60/64 the photo's inset inwards;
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

Rendering one frame
    Head motion is a slow similarity wobble of the face (sums of sines, ~1° and ~1.5 pixels,
    seeded); blinks come every 2–5.5 s (seeded), ~0.25 s long. The photo is warped through a
    triangulated mesh: Delaunay over the 68 landmarks, a ring of anchor points around the head
    (they follow the head's motion, not the mouth's, so that a jaw opening stretches only the
    neck below the chin) and fixed points on the frame border (the background never moves).
    The warp is piecewise affine: OpenCV rasterises each destination triangle into a triangle
    index map, one affine map per triangle gives the source position of every pixel, and one
    ``cv2.remap`` samples the photo (bilinear). The photo's pale lips are tinted towards
    :data:`LIP_TINT` (its shading kept) with a little shadow in each corner, so that the lips
    and their corners read as such — to a viewer and to dlib, whose width measurement follows
    the corners. Inside the inner-lip contour (a centripetal Catmull-Rom curve through 60–67)
    the mouth is painted (4x supersampled): a dark cavity, a tongue, lower teeth that move with
    the jaw and upper teeth fixed to the skull in front of them, in the photo's own tooth
    colour, shaded towards the corners, with a dark rim at the lips' inner edge; closed lips
    get a thin dark seam line. A frame takes ~5 ms.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from unitsel.errors import UnitselError
from unitsel.face.canonical import (
    apply_transform,
    compose,
    invert_transform,
    lip_measurements,
    to_canonical_transform,
)
from unitsel.parametric.dvm import INNER, JAW, OUTER, PARAMETERS, PROTRUSION, WIDTH, ParameterTrack

FRAME_SIZE = (360, 288)
"""(width, height) of a demo-speaker frame: GRID's."""
EYE_DISTANCE = 46.0
"""Pixels between the eye centres (GRID speaker 1: ~45-48)."""
EYES_AT = (180.0, 112.0)
"""Where the midpoint of the eye centres lies in the frame."""
FPS = 25.0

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
JAW_SHARE = {4: 0.1, 5: 0.3, 6: 0.55, 7: 0.85, 8: 1.0, 9: 0.85, 10: 0.55, 11: 0.3, 12: 0.1}
"""Share of the jaw opening by which each jaw-line landmark moves down."""
_MIRROR = {49: 53, 50: 52, 55: 59, 56: 58, 61: 63, 65: 67}
_UPPER_OUTER, _LOWER_OUTER = (49, 50, 51, 52, 53), (55, 56, 57, 58, 59)
_UPPER_INNER, _LOWER_INNER = (61, 62, 63), (65, 66, 67)
_EYELIDS = ((37, 41), (38, 40), (43, 47), (44, 46))  # (upper, lower) pairs
BLINK_UPPER, BLINK_LOWER = 0.8, 0.12
"""Shares of the lid gap that the upper and lower lid cover in a full blink."""


# --- landmarks from parameters --------------------------------------------------------------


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
        inner_half = half * (1 - self.inset)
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
        Landmarks in image pixels (as :meth:`DemoSpeaker.landmarks_for` gives them).

    Returns
    -------
    ndarray, shape (..., 3), float32 — the columns of
    :func:`unitsel.face.canonical.lip_measurements`,
    measured in the pose-normalised frame exactly as the corpus builder does.
    """
    landmarks = np.asarray(landmarks, dtype=np.float64)
    return lip_measurements(apply_transform(to_canonical_transform(landmarks), landmarks))


# --- motion ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Motion:
    """Head pose and eyelid closure per frame.

    Attributes
    ----------
    poses : ndarray, shape (F, 2, 3)
        Image-space similarity applied to the face.
    blinks : ndarray, shape (F,)
        Eyelid closure, 0 (open) to 1 (closed).
    """

    poses: np.ndarray
    blinks: np.ndarray


# (frequency Hz, amplitude) of the sines that make each component of the head motion
_ROTATION = ((0.11, 0.6), (0.27, 0.35), (0.53, 0.12))  # degrees
_SHIFT_X = ((0.09, 1.0), (0.23, 0.5), (0.47, 0.2))  # pixels
_SHIFT_Y = ((0.13, 0.7), (0.31, 0.35), (0.61, 0.15))
_SCALE = ((0.07, 0.005), (0.19, 0.003))  # relative
BLINK_INTERVAL = (2.0, 5.5)
"""Seconds between blinks (uniform)."""
_BLINK_SHAPE = (0.07, 0.05, 0.13)  # closing, closed, opening (s)


def _wobble(t: np.ndarray, components, rng: np.random.Generator) -> np.ndarray:
    phases = rng.uniform(0, 2 * np.pi, len(components))
    return sum(a * np.sin(2 * np.pi * f * t + phase)
               for (f, a), phase in zip(components, phases, strict=True))


def _blink_curve(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    closing, closed, opening = _BLINK_SHAPE
    out = np.zeros_like(t)
    end = float(t[-1]) if len(t) else 0.0
    onset = rng.uniform(0.4, 2.0)
    while onset < end + 1.0:
        s = t - onset
        rise = np.clip(s / closing, 0, 1)
        fall = np.clip(1 - (s - closing - closed) / opening, 0, 1)
        shape = np.where(s < closing, rise, np.where(s < closing + closed, 1.0, fall))
        shape = np.where(s < 0, 0.0, shape)
        out = np.maximum(out, 0.5 - 0.5 * np.cos(np.pi * shape))  # eased
        onset += rng.uniform(*BLINK_INTERVAL)
    return out


# --- the speaker ----------------------------------------------------------------------------


@functools.cache
def _photo() -> np.ndarray:
    from skimage import data

    return data.astronaut()


def _detect_landmarks(image: np.ndarray, models) -> np.ndarray:
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    rects = models.detector(gray, 1)
    if not len(rects):
        raise UnitselError("the demo speaker's photo: no face found (is scikit-image's "
                           "astronaut image intact?)")
    rect = max(rects, key=lambda r: r.width() * r.height())
    shape = models.predictor(gray, rect)
    return np.array([(p.x, p.y) for p in shape.parts()], dtype=np.float64)


@dataclass(frozen=True)
class _Face:
    """The photo prepared once: frame-sized image, its landmarks and the mesh."""

    image: np.ndarray  # (H, W, 3) uint8, teeth painted over
    landmarks: np.ndarray  # (68, 2) image pixels, dlib
    to_canonical: np.ndarray  # (2, 3)
    geometry: MouthGeometry
    teeth_colour: np.ndarray  # (3,) float
    lip_colour: np.ndarray  # (3,) float
    anchors: np.ndarray  # (A, 2) canonical
    border: np.ndarray  # (B, 2) image pixels
    triangles: np.ndarray  # (T, 3) indices into [68 landmarks, anchors, border]
    centre: np.ndarray  # (2,) image point the head turns about


@functools.cache
def _prepared_face() -> _Face:
    from unitsel.face.tracker import load_face_models

    models = load_face_models()
    photo = _photo()
    found = _detect_landmarks(photo, models)
    eyes = np.array([found[[36, 39]].mean(axis=0), found[[42, 45]].mean(axis=0)])
    scale = EYE_DISTANCE / float(np.linalg.norm(eyes[1] - eyes[0]))
    shift = np.asarray(EYES_AT) - scale * eyes.mean(axis=0)
    to_frame = np.array([[scale, 0.0, shift[0]], [0.0, scale, shift[1]]])
    width, height = FRAME_SIZE
    image = cv2.warpAffine(photo, to_frame, (width, height), flags=cv2.INTER_CUBIC,
                           borderMode=cv2.BORDER_REFLECT)
    landmarks = _detect_landmarks(image, models)  # tracked once, on the frame itself
    to_canonical = to_canonical_transform(landmarks)
    rest = apply_transform(to_canonical, landmarks)
    geometry = MouthGeometry.from_rest(rest)

    # the photo's teeth: their colour, then painted over with the lips' colours
    mouth = np.zeros((height, width), np.uint8)
    cv2.fillPoly(mouth, [np.round(landmarks[60:68]).astype(np.int32)], 255)
    inside = image[mouth > 0].astype(np.float64)
    brightness = inside.mean(axis=1)
    teeth_colour = np.median(inside[brightness >= np.percentile(brightness, 60)], axis=0)
    lips = np.zeros_like(mouth)
    cv2.fillPoly(lips, [np.round(landmarks[48:60]).astype(np.int32)], 255)
    lips[cv2.dilate(mouth, np.ones((3, 3), np.uint8)) > 0] = 0
    lip_colour = np.median(image[lips > 0].astype(np.float64), axis=0)
    image = cv2.inpaint(image, cv2.dilate(mouth, np.ones((5, 5), np.uint8)), 3,
                        cv2.INPAINT_TELEA)

    anchors = _anchor_ring(rest)
    border = _border_points(width, height)
    centre = landmarks[[27, 28, 29, 30, 33]].mean(axis=0)
    face = _Face(image, landmarks, to_canonical, geometry, teeth_colour, lip_colour, anchors,
                 border, np.zeros((0, 3), np.int64), centre)
    # Delaunay over a half-open mouth (no collinear inner lips), reused for every frame
    from scipy.spatial import Delaunay

    half_open = np.array([0.12, 0.18, 0.41, 0.90, 0.2])
    points = _mesh_points(face, geometry.landmarks(half_open), np.eye(2, 3))
    triangles = Delaunay(points).simplices.astype(np.int64)
    return _Face(image, landmarks, to_canonical, geometry, teeth_colour, lip_colour, anchors,
                 border, triangles, centre)


def _anchor_ring(rest: np.ndarray) -> np.ndarray:
    """Points around the head (canonical) that follow the head but not the mouth or eyes."""
    centre = np.array([0.0, 0.55])
    ring = []
    for k in range(17):  # outside the jaw line, further below the chin
        direction = rest[k] - centre
        direction /= np.linalg.norm(direction)
        distance = 0.3 + 0.35 * max(direction[1], 0.0)
        ring.append(rest[k] + distance * direction)
    for k in range(17, 27):  # above the brows, in the hair
        ring.append(rest[k] + 0.8 * (rest[k] - centre) / np.linalg.norm(rest[k] - centre))
    return np.array(ring)


def _border_points(width: int, height: int, step: int = 60) -> np.ndarray:
    xs = np.linspace(0, width - 1, max(2, round(width / step) + 1))
    ys = np.linspace(0, height - 1, max(2, round(height / step) + 1))
    top = [(x, 0.0) for x in xs]
    bottom = [(x, height - 1.0) for x in xs]
    sides = [(x, y) for y in ys[1:-1] for x in (0.0, width - 1.0)]
    return np.array(top + bottom + sides, dtype=np.float64)


def _mesh_points(face: _Face, canonical: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Image positions of the mesh's points: 68 landmarks, anchors, border."""
    to_image = compose(pose, invert_transform(face.to_canonical))
    return np.concatenate([apply_transform(to_image, canonical),
                           apply_transform(to_image, face.anchors), face.border])


def _pose(centre: np.ndarray, degrees: float, dx: float, dy: float, scale: float) -> np.ndarray:
    """Similarity turning by ``degrees`` and scaling about ``centre``, then shifting."""
    angle = math.radians(degrees)
    a, b = scale * math.cos(angle), scale * math.sin(angle)
    linear = np.array([[a, -b], [b, a]])
    shift = centre - linear @ centre + (dx, dy)
    return np.concatenate([linear, shift[:, None]], axis=1)


class DemoSpeaker:
    """The built-in demo speaker (module docstring).

    Parameters
    ----------
    seed : int
        Seeds the head motion and the blinks.
    head_motion, blinks : bool
        Turn the small head motion and the blinks on or off.

    Attributes
    ----------
    frame_size : (int, int)
        ``(width, height)`` of the frames.
    rest_landmarks : ndarray, shape (68, 2)
        The photo's landmarks as dlib found them (image pixels).
    geometry : MouthGeometry
        The photo's mouth proportions (canonical frame).
    """

    def __init__(self, seed: int = 0, *, head_motion: bool = True, blinks: bool = True):
        self.seed = int(seed)
        self.head_motion = head_motion
        self.blinks = blinks
        self._face = _prepared_face()
        self.frame_size = FRAME_SIZE
        self.rest_landmarks = self._face.landmarks.copy()
        self.geometry = self._face.geometry
        self.to_canonical = self._face.to_canonical.copy()
        self._source = self.mesh_points()

    # -- geometry --

    def canonical_landmarks(self, params: Sequence[float], blink: float = 0.0) -> np.ndarray:
        """The 68 landmarks of ``params`` in the canonical frame."""
        return self.geometry.landmarks(params, blink)

    def landmarks_for(self, params: Sequence[float], pose: np.ndarray | None = None,
                      blink: float = 0.0) -> np.ndarray:
        """The 68 image landmarks the renderer moves to for ``params`` (the ground truth).

        Parameters
        ----------
        params : sequence of float
            One frame's values in :data:`unitsel.parametric.dvm.PARAMETERS` order.
        pose : ndarray, shape (2, 3), optional
            Head pose (a :class:`Motion` row); none by default.
        blink : float
            Eyelid closure 0–1.
        """
        pose = np.eye(2, 3) if pose is None else np.asarray(pose, dtype=np.float64)
        to_image = compose(pose, invert_transform(self._face.to_canonical))
        return apply_transform(to_image, self.canonical_landmarks(params, blink))

    def motion(self, n_frames: int, fps: float = FPS, seed: int | None = None) -> Motion:
        """Head poses and blinks for ``n_frames`` frames (deterministic for a seed)."""
        rng = np.random.default_rng(self.seed if seed is None else seed)
        t = (np.arange(n_frames) + 0.5) / fps
        poses = np.tile(np.eye(2, 3), (n_frames, 1, 1))
        if self.head_motion:
            rotation = _wobble(t, _ROTATION, rng)
            dx, dy = _wobble(t, _SHIFT_X, rng), _wobble(t, _SHIFT_Y, rng)
            scale = 1.0 + _wobble(t, _SCALE, rng)
            poses = np.array([_pose(self._face.centre, *values)
                              for values in zip(rotation, dx, dy, scale, strict=True)])
            poses = poses.reshape(n_frames, 2, 3)
        blinks = _blink_curve(t, rng) if self.blinks else np.zeros(n_frames)
        return Motion(poses, blinks)

    @property
    def triangles(self) -> np.ndarray:
        """The warp mesh's triangles, (T, 3) indices into :meth:`mesh_points`."""
        return self._face.triangles

    def mesh_points(self, params: Sequence[float] | None = None, pose: np.ndarray | None = None,
                    blink: float = 0.0) -> np.ndarray:
        """Image positions of the mesh's points for a frame: the 68 landmarks, the anchor ring,
        the frame border; the photo's own positions (the warp's source) without ``params``."""
        pose = np.eye(2, 3) if pose is None else np.asarray(pose, dtype=np.float64)
        canonical = (self._face.geometry.rest if params is None
                     else self.canonical_landmarks(params, blink))
        return _mesh_points(self._face, canonical, pose)

    # -- rendering --

    def frame(self, params: Sequence[float], pose: np.ndarray | None = None,
              blink: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """One rendered RGB frame and its image landmarks."""
        face = self._face
        pose = np.eye(2, 3) if pose is None else np.asarray(pose, dtype=np.float64)
        canonical = self.canonical_landmarks(params, blink)
        destination = _mesh_points(face, canonical, pose)
        source = self._source
        image = _piecewise_affine(face.image, source, destination, face.triangles)
        to_image = compose(pose, invert_transform(face.to_canonical))
        _tint_lips(image, canonical, to_image, face)
        _paint_mouth(image, canonical, np.asarray(params, dtype=np.float64), to_image, face)
        return image, destination[:68]

    def render_with_landmarks(self, track: ParameterTrack, seed: int | None = None
                              ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """``(frame, landmarks)`` for every frame of ``track`` (one frame at a time)."""
        if track.values.shape[1:] != (len(PARAMETERS),):
            raise ValueError(f"expected a track of {len(PARAMETERS)} parameters")
        motion = self.motion(track.n_frames, track.fps, seed)
        for params, pose, blink in zip(track.values, motion.poses, motion.blinks, strict=True):
            yield self.frame(params, pose, blink)

    def background(self, n_frames: int, fps: float = FPS, seed: int | None = None
                   ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """``(frame, landmarks)`` of the speaker at rest (mouth neutral) with head motion and
        blinks, for any length: a background track for the renderer."""
        from unitsel.parametric.dvm import NEUTRAL

        values = np.tile(np.asarray(NEUTRAL.target, dtype=np.float64), (n_frames, 1))
        track = ParameterTrack("zh", float(fps), (np.arange(n_frames) + 0.5) / fps, values)
        yield from self.render_with_landmarks(track, seed)

    def render(self, track: ParameterTrack, seed: int | None = None) -> Iterator[np.ndarray]:
        """RGB frames (H, W, 3) uint8 of ``track``, streamed (head motion and blinks seeded by
        ``seed``, default the speaker's)."""
        for image, _ in self.render_with_landmarks(track, seed):
            yield image


# --- the warp -------------------------------------------------------------------------------

_SHIFT_BITS = 4


def _piecewise_affine(image: np.ndarray, source: np.ndarray, destination: np.ndarray,
                      triangles: np.ndarray) -> np.ndarray:
    """Warp ``image`` so that each source triangle lands on its destination triangle."""
    height, width = image.shape[:2]
    dst = destination[triangles]  # (T, 3, 2)
    src = source[triangles]
    # inverse maps: destination pixel -> source position, one affine per triangle
    homogeneous = np.concatenate([dst, np.ones((*dst.shape[:2], 1))], axis=2)  # (T, 3, 3)
    # Closed lips and eyes collapse their triangles to lines: those cover no area, take a
    # least-squares map, and are drawn first so that their neighbours own the shared pixels.
    flat = np.abs(np.linalg.det(homogeneous)) < 1e-6
    maps = np.empty((len(triangles), 2, 3))
    maps[~flat] = np.linalg.solve(homogeneous[~flat], src[~flat]).transpose(0, 2, 1)
    maps[flat] = (np.linalg.pinv(homogeneous[flat]) @ src[flat]).transpose(0, 2, 1)
    index = np.zeros((height, width), np.int32)
    vertices = np.round(dst * (1 << _SHIFT_BITS)).astype(np.int32)
    for t in [*np.flatnonzero(flat), *np.flatnonzero(~flat)]:
        cv2.fillConvexPoly(index, vertices[t], int(t) + 1, lineType=cv2.LINE_8,
                           shift=_SHIFT_BITS)
    # row 0: the identity, for pixels no triangle covers
    coefficients = np.concatenate([np.eye(2, 3)[None], maps]).reshape(-1, 6).T.astype(np.float32)
    xs, ys = _pixel_grid(height, width)
    flat = index.ravel()
    a, b, c, d, e, f = (np.take(row, flat) for row in coefficients)
    map_x = (a * xs + b * ys + c).reshape(height, width)
    map_y = (d * xs + e * ys + f).reshape(height, width)
    return cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


@functools.cache
def _pixel_grid(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
    return xs.ravel(), ys.ravel()


# --- the inner mouth ------------------------------------------------------------------------


def smooth_closed_curve(points: np.ndarray, samples: int = 6) -> np.ndarray:
    """A closed centripetal Catmull-Rom curve through ``points`` (N, 2), ``samples`` per span.

    It passes through every point (so the painted mouth keeps the landmarks' measurements) and
    rounds the polygon between them; a span of coincident points (closed lips) stays a point.
    """
    p1 = np.asarray(points, dtype=np.float64)
    p0, p2, p3 = np.roll(p1, 1, axis=0), np.roll(p1, -1, axis=0), np.roll(p1, -2, axis=0)

    def knot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.maximum(np.linalg.norm(b - a, axis=1) ** 0.5, 1e-6)[:, None]

    d01, d12, d23 = knot(p0, p1), knot(p1, p2), knot(p2, p3)
    # tangents of the centripetal parameterisation (Yuksel et al. 2011), Hermite form
    m1 = (p2 - p1) + d12 * ((p1 - p0) / d01 - (p2 - p0) / (d01 + d12))
    m2 = (p2 - p1) + d12 * ((p3 - p2) / d23 - (p3 - p1) / (d12 + d23))
    s = np.linspace(0.0, 1.0, samples, endpoint=False)[None, :, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    curve = (h00 * p1[:, None] + h10 * m1[:, None] + h01 * p2[:, None] + h11 * m2[:, None])
    return curve.reshape(-1, 2)


_SUPERSAMPLE = 4
CAVITY = np.array([52.0, 18.0, 22.0])
TONGUE = np.array([168.0, 82.0, 86.0])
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
CORNER_SHADOW = 0.35
CORNER_SHADOW_RADIUS = 0.035
"""Darkening and Gaussian radius (canonical units) of the shadow in each mouth corner."""


def _tint_lips(image: np.ndarray, canonical: np.ndarray, to_image: np.ndarray,
               face: _Face) -> None:
    """Tint the lips (between the outer and inner contours) towards :data:`LIP_TINT`, keeping
    the photo's shading, in place."""
    outer = smooth_closed_curve(apply_transform(to_image, canonical[48:60]))
    inner = smooth_closed_curve(apply_transform(to_image, canonical[60:68]))
    height, width = image.shape[:2]
    x0 = max(int(np.floor(outer[:, 0].min())) - 3, 0)
    y0 = max(int(np.floor(outer[:, 1].min())) - 3, 0)
    x1 = min(int(np.ceil(outer[:, 0].max())) + 4, width)
    y1 = min(int(np.ceil(outer[:, 1].max())) + 4, height)
    if x1 <= x0 or y1 <= y0:
        return
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    offset = np.array([x0, y0])
    cv2.fillPoly(mask, [np.round((outer - offset) * 16).astype(np.int32)], 255, cv2.LINE_AA, 4)
    cv2.fillPoly(mask, [np.round((inner - offset) * 16).astype(np.int32)], 0, cv2.LINE_AA, 4)
    alpha = cv2.GaussianBlur(mask.astype(np.float32) / 255.0, (0, 0), 0.7)
    alpha = (LIP_TINT_STRENGTH * alpha)[..., None]
    gain = LIP_TINT / np.maximum(face.lip_colour, 1.0)
    roi = image[y0:y1, x0:x1].astype(np.float32)
    roi *= 1.0 + alpha * (gain - 1.0)
    # the corners of the mouth sit in a little shadow
    rows, cols = np.mgrid[y0:y1, x0:x1].astype(np.float32)
    radius = CORNER_SHADOW_RADIUS * _pixels_per_unit(to_image)
    for corner in apply_transform(to_image, canonical[[48, 54]]):
        d2 = (cols - corner[0]) ** 2 + (rows - corner[1]) ** 2
        roi *= (1.0 - CORNER_SHADOW * np.exp(-0.5 * d2 / radius**2))[..., None]
    image[y0:y1, x0:x1] = np.clip(roi + 0.5, 0, 255).astype(np.uint8)


def _pixels_per_unit(to_image: np.ndarray) -> float:
    return float(np.sqrt(abs(np.linalg.det(np.asarray(to_image)[:, :2]))))


def _paint_mouth(image: np.ndarray, canonical: np.ndarray, params: np.ndarray,
                 to_image: np.ndarray, face: _Face) -> None:
    """Paint the inner mouth inside the inner-lip contour, in place (module docstring)."""
    inner_height = float(params[INNER])
    contour = smooth_closed_curve(apply_transform(to_image, canonical[60:68]))
    if inner_height < SEAM_CLOSED:
        # 48 → 60 … 64 → 54 along the lips' meeting line (six spans of the closed curve)
        line = smooth_closed_curve(canonical[[48, 60, 61, 62, 63, 64, 54]])[:37]
        seam = apply_transform(to_image, line)
        layer = image.copy()
        cv2.polylines(layer, [np.round(seam * 16).astype(np.int32)], False,
                      tuple(float(c) for c in 0.45 * face.lip_colour), 1, cv2.LINE_AA, 4)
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
    x = back[0, 0] * cols + back[0, 1] * rows + back[0, 2] - face.geometry.centre_x
    y = back[1, 0] * cols + back[1, 1] * rows + back[1, 2]

    seam = face.geometry.seam_y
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
    teeth = face.teeth_colour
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


# --- looking at it --------------------------------------------------------------------------


def contact_sheet(frames: Sequence[np.ndarray], columns: int = 6,
                  labels: Sequence[str] | None = None, scale: float = 1.0) -> np.ndarray:
    """Frames tiled into one RGB image (for looking at a rendering), optionally labelled."""
    if not len(frames):
        raise ValueError("no frames to put on a contact sheet")
    tiles = [cv2.resize(f, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
             if scale != 1.0 else f.copy() for f in frames]
    h, w = tiles[0].shape[:2]
    rows = math.ceil(len(tiles) / columns)
    sheet = np.full((rows * h, columns * w, 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        if labels is not None:
            cv2.putText(tile, str(labels[i]), (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        (255, 255, 0), 1, cv2.LINE_AA)
        r, c = divmod(i, columns)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = tile
    return sheet


__all__ = [
    "EYE_DISTANCE",
    "FPS",
    "FRAME_SIZE",
    "DemoSpeaker",
    "Motion",
    "MouthGeometry",
    "contact_sheet",
    "ground_truth_lips",
]
