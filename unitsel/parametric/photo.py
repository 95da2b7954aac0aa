"""The demo speaker's face: the photo prepared and tracked once (DESIGN.md §7).

The face
    scikit-image's ``astronaut`` image (``skimage.data.astronaut()``: NASA's portrait of Eileen
    Collins, public domain) is used as it is, at its native :data:`FRAME_SIZE` of 512×512
    pixels (no resampling: the eye centres are ~43 pixels apart, about GRID's 45-48), and
    tracked once with the 68-point model (:func:`unitsel.face.tracker.load_face_models`). The
    photo smiles with parted lips: the teeth inside its inner-lip contour are painted over with
    the lips' own colours (``cv2.inpaint``), so that lips pressed together show lip, not teeth,
    at their seam; its smile creases round the mouth are smoothed (:func:`_soften_smile`), and
    a face-like region elsewhere (the mission patch on the suit) is softened until the face
    detector no longer finds it (:func:`_hide_other_faces`).

The mesh (:attr:`PreparedFace.triangles`, :meth:`PreparedFace.mesh_points`)
    The points the photo is warped by (:mod:`unitsel.parametric.demo_speaker`): the 68
    landmarks; perioral points round the lips that follow a share of their lip point's
    displacement (:data:`PERIORAL`: the skin round the mouth goes with it, so that rounded lips
    draw the cheeks in rather than leave the photo's smile round a narrow mouth); a ring of
    anchor points around the head (they follow the head's motion, not the mouth's, so that a
    jaw opening stretches only the neck below the chin); fixed points on the frame border (the
    background never moves). Triangulated once (Delaunay) over a half-open mouth, so that no
    inner-lip points are collinear.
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

FRAME_SIZE = (512, 512)
"""(width, height) of a demo-speaker frame: the photo's native size."""
PERIORAL = (
    (48, -0.18, 0.0, 0.55), (54, 0.18, 0.0, 0.55),  # beside the corners
    (48, -0.14, 0.22, 0.45), (54, 0.14, 0.22, 0.45),  # below and outside them
    (49, -0.05, -0.07, 0.35), (53, 0.05, -0.07, 0.35), (51, 0.0, -0.07, 0.3),  # under the nose
    (59, -0.05, 0.17, 0.8), (58, 0.0, 0.18, 0.8), (57, 0.0, 0.19, 0.8), (56, 0.0, 0.18, 0.8),
    (55, 0.05, 0.17, 0.8),  # above the chin
)
"""Perioral mesh points: ``(lip landmark, dx, dy, share)`` — placed ``(dx, dy)`` (canonical
units) from the lip landmark at rest, moving by ``share`` of that landmark's displacement."""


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
    triangles: np.ndarray  # (T, 3) indices into [68 landmarks, perioral, anchors, border]
    centre: np.ndarray  # (2,) image point the head turns about

    def perioral_points(self, canonical: np.ndarray) -> np.ndarray:
        """The :data:`PERIORAL` points (canonical) for the frame's landmarks ``canonical``."""
        rest = self.geometry.rest
        out = np.empty((len(PERIORAL), 2))
        for i, (k, dx, dy, share) in enumerate(PERIORAL):
            out[i] = rest[k] + (dx, dy) + share * (canonical[k] - rest[k])
        return out

    def mesh_points(self, canonical: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Image positions of the mesh's points: 68 landmarks, perioral points, anchors,
        border.

        Parameters
        ----------
        canonical : ndarray, shape (68, 2)
            The landmarks in the canonical frame.
        pose : ndarray, shape (2, 3)
            Image-space similarity of the head (the border does not move with it).
        """
        to_image = compose(pose, invert_transform(self.to_canonical))
        canonical = np.asarray(canonical, dtype=np.float64)
        return np.concatenate([apply_transform(to_image, canonical),
                               apply_transform(to_image, self.perioral_points(canonical)),
                               apply_transform(to_image, self.anchors), self.border])


@functools.cache
def prepared_face() -> PreparedFace:
    """The astronaut photo framed, tracked, its teeth painted over and its mesh triangulated
    (module docstring); computed once per process."""
    from unitsel.face.tracker import load_face_models

    models = load_face_models()
    photo = _photo()
    width, height = FRAME_SIZE
    if photo.shape[:2] != (height, width):
        raise UnitselError(f"the demo speaker's photo is {photo.shape[1]}x{photo.shape[0]}, "
                           f"expected {width}x{height} (is scikit-image's astronaut image "
                           "intact?)")
    image = np.ascontiguousarray(photo[..., :3])
    landmarks = _detect_landmarks(image, models)
    image = _hide_other_faces(image, landmarks, models)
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
    image = _soften_smile(image, landmarks, to_canonical)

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


SMILE_SOFTENING = 4.0
"""Gaussian sigma (pixels) that smooths the skin round the mouth (:func:`_soften_smile`)."""
_SMILE_REGION = ((0.0, 0.95), (1.0, 0.55))  # canonical centre and semi-axes of the ellipse


def _soften_smile(image: np.ndarray, landmarks: np.ndarray, to_canonical: np.ndarray
                  ) -> np.ndarray:
    """Smooth the photo's smile creases (the folds from the nose round the mouth corners, the
    dimples) inside an ellipse round the mouth, lips and nose left out: the landmark tracker
    reads those creases as a wide smile whatever the lips do, so a rounded mouth would measure
    hardly narrower than a spread one."""
    height, width = image.shape[:2]
    (cx, cy), (ax, ay) = _SMILE_REGION
    t = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
    ellipse = np.stack([cx + ax * np.cos(t), cy + ay * np.sin(t)], axis=1)
    mask = np.zeros((height, width), np.float32)
    outline = apply_transform(invert_transform(to_canonical), ellipse)
    cv2.fillPoly(mask, [np.round(outline).astype(np.int32)], 1.0)
    kept = np.zeros((height, width), np.uint8)
    cv2.fillPoly(kept, [np.round(landmarks[48:60]).astype(np.int32)], 255)
    cv2.fillPoly(kept, [np.round(landmarks[[30, 31, 32, 33, 34, 35]]).astype(np.int32)], 255)
    mask[cv2.dilate(kept, np.ones((5, 5), np.uint8)) > 0] = 0.0
    mask = cv2.GaussianBlur(mask, (0, 0), 5.0)[..., None]
    smooth = cv2.GaussianBlur(image, (0, 0), SMILE_SOFTENING).astype(np.float32)
    return np.clip(image + mask * (smooth - image) + 0.5, 0, 255).astype(np.uint8)


OTHER_FACE_BLUR = (2.0, 3.0, 4.5, 6.0)
"""Gaussian sigmas (pixels) tried in turn on a face-like detection away from the speaker."""


def _hide_other_faces(image: np.ndarray, landmarks: np.ndarray, models) -> np.ndarray:
    """Soften whatever else the face detector takes for a face (the astronaut's mission patch
    is one at the native size, larger than her face): a feathered Gaussian blur of the
    detection's box, stronger until neither the plain nor the upsampled detector finds it, so
    that any re-detection of a frame finds the speaker and only her."""
    face = np.array([landmarks.min(axis=0), landmarks.max(axis=0)])
    for sigma in (0.0, *OTHER_FACE_BLUR):
        others = []
        for upsample in (0, 1):
            for r in models.detector(image, upsample):
                box = np.array([[r.left(), r.top()], [r.right(), r.bottom()]], dtype=np.float64)
                overlap = np.clip(np.minimum(box[1], face[1]) - np.maximum(box[0], face[0]),
                                  0, None).prod()
                if overlap < 0.2 * np.prod(box[1] - box[0]):
                    others.append(box)
        if not others:
            return image
        if sigma == 0.0:
            original = image
            continue
        blurred = cv2.GaussianBlur(original, (0, 0), sigma).astype(np.float32)
        weight = np.zeros(image.shape[:2], np.float32)
        for box in others:
            (x0, y0), (x1, y1) = np.round(box).astype(int)
            pad = int((x1 - x0) * 0.15)
            cv2.rectangle(weight, (x0 - pad, y0 - pad), (x1 + pad, y1 + pad), 1.0, -1)
        weight = cv2.GaussianBlur(weight, (0, 0), 6.0)[..., None]
        image = np.clip(original + weight * (blurred - original) + 0.5, 0, 255).astype(np.uint8)
    raise UnitselError("the demo speaker's photo: a second face-like region could not be "
                       "softened away")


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


__all__ = ["FRAME_SIZE", "PERIORAL", "PreparedFace", "prepared_face"]
