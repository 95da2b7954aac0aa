"""The demo speaker's face: the photo prepared and tracked once (DESIGN.md §7).

The face
    scikit-image's ``astronaut`` image (``skimage.data.astronaut()``: NASA's portrait of Eileen
    Collins, public domain), scaled so that the eye centres are :data:`EYE_DISTANCE` pixels
    apart (GRID's framing) and cropped to a :data:`FRAME_SIZE` frame, is tracked once with the
    68-point model (:func:`unitsel.face.tracker.load_face_models`). The photo smiles with parted
    lips: the teeth inside its inner-lip contour are painted over with the lips' own colours
    (``cv2.inpaint``), so that lips pressed together show lip, not teeth, at their seam.

The mesh (:attr:`PreparedFace.triangles`, :meth:`PreparedFace.mesh_points`)
    The points the photo is warped by (:mod:`unitsel.parametric.demo_speaker`): the 68
    landmarks, a ring of anchor points around the head (they follow the head's motion, not the
    mouth's, so that a jaw opening stretches only the neck below the chin) and fixed points on
    the frame border (the background never moves); triangulated once (Delaunay) over a
    half-open mouth, so that no inner-lip points are collinear.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from unitsel.errors import UnitselError
from unitsel.face.canonical import (
    apply_transform,
    compose,
    invert_transform,
    to_canonical_transform,
)
from unitsel.parametric.mouth_geometry import MouthGeometry

FRAME_SIZE = (360, 288)
"""(width, height) of a demo-speaker frame: GRID's."""
EYE_DISTANCE = 46.0
"""Pixels between the eye centres (GRID speaker 1: ~45-48)."""
EYES_AT = (180.0, 112.0)
"""Where the midpoint of the eye centres lies in the frame."""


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
class PreparedFace:
    """The photo prepared once: frame-sized image, its landmarks and the mesh (module
    docstring); made by :func:`prepared_face`."""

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

    def mesh_points(self, canonical: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Image positions of the mesh's points: 68 landmarks, anchors, border.

        Parameters
        ----------
        canonical : ndarray, shape (68, 2)
            The landmarks in the canonical frame.
        pose : ndarray, shape (2, 3)
            Image-space similarity of the head (the border does not move with it).
        """
        to_image = compose(pose, invert_transform(self.to_canonical))
        return np.concatenate([apply_transform(to_image, canonical),
                               apply_transform(to_image, self.anchors), self.border])


@functools.cache
def prepared_face() -> PreparedFace:
    """The astronaut photo framed, tracked, its teeth painted over and its mesh triangulated
    (module docstring); computed once per process."""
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
    face = PreparedFace(image, landmarks, to_canonical, geometry, teeth_colour, lip_colour,
                        anchors, border, np.zeros((0, 3), np.int64), centre)
    # Delaunay over a half-open mouth (no collinear inner lips), reused for every frame
    from scipy.spatial import Delaunay

    half_open = np.array([0.12, 0.18, 0.41, 0.90, 0.2])
    points = face.mesh_points(geometry.landmarks(half_open), np.eye(2, 3))
    triangles = Delaunay(points).simplices.astype(np.int64)
    return PreparedFace(image, landmarks, to_canonical, geometry, teeth_colour, lip_colour,
                        anchors, border, triangles, centre)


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


__all__ = ["EYES_AT", "EYE_DISTANCE", "FRAME_SIZE", "PreparedFace", "prepared_face"]
