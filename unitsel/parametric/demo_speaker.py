"""The demo speaker: a real face photo moved by DVM parameters (DESIGN.md §7).

The pieces
    The photo, framed, tracked once and triangulated (:mod:`unitsel.parametric.photo`); the 68
    landmarks of any DVM parameters on the photo's own mouth proportions
    (:mod:`unitsel.parametric.mouth_geometry`); the tinted lips and the painted inner mouth
    (:mod:`unitsel.parametric.mouth_paint`). :class:`DemoSpeaker` puts them together, adding
    head motion and blinks.

Rendering one frame
    Head motion is a slow similarity wobble of the face (sums of sines, ~1° and ~1.5 pixels,
    seeded); blinks come every 2–5.5 s (seeded), ~0.25 s long. The photo is warped through its
    triangulated mesh (the 68 landmarks, perioral points that follow part of the lips'
    motion, a ring of anchor points around the head that follows the head but not the mouth,
    fixed points on the frame border: :mod:`unitsel.parametric.photo`) from the photo's own
    positions to the frame's. The warp is piecewise affine (:mod:`unitsel.render.mesh`): OpenCV
    rasterises each destination triangle into a triangle index map, one affine map per triangle
    gives the source position of every pixel, and one ``cv2.remap`` samples the photo
    (bilinear, reflected at the border); triangles that collapse to a line (closed lips and
    eyes) take a least-squares map and are drawn first, so that their neighbours own the pixels
    they share. Then the lips are tinted (their corners deeper in shadow as they round) and
    the inner mouth is painted. A frame takes ~5 ms.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from unitsel.face.canonical import apply_transform, compose, invert_transform
from unitsel.parametric.dvm import PARAMETERS, PROTRUSION, ParameterTrack
from unitsel.parametric.mouth_paint import paint_mouth, tint_lips
from unitsel.parametric.photo import FRAME_SIZE, prepared_face
from unitsel.render.mesh import piecewise_affine_warp

FPS = 25.0
"""Frame rate of the demo speaker's head motion and blinks unless given."""
FLAT_TOLERANCE = 1e-6
"""Mesh triangles whose destination covers less area than this (closed lips, a blink) take a
least-squares map and are drawn first (:mod:`unitsel.render.mesh`, ``"least_squares"``)."""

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


def _pose(centre: np.ndarray, degrees: float, dx: float, dy: float, scale: float) -> np.ndarray:
    """Similarity turning by ``degrees`` and scaling about ``centre``, then shifting."""
    angle = math.radians(degrees)
    a, b = scale * math.cos(angle), scale * math.sin(angle)
    linear = np.array([[a, -b], [b, a]])
    shift = centre - linear @ centre + (dx, dy)
    return np.concatenate([linear, shift[:, None]], axis=1)


# --- the speaker ----------------------------------------------------------------------------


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
    geometry : unitsel.parametric.mouth_geometry.MouthGeometry
        The photo's mouth proportions (canonical frame).
    """

    def __init__(self, seed: int = 0, *, head_motion: bool = True, blinks: bool = True):
        self.seed = int(seed)
        self.head_motion = head_motion
        self.blinks = blinks
        self._face = prepared_face()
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
        return self._face.mesh_points(canonical, pose)

    # -- rendering --

    def frame(self, params: Sequence[float], pose: np.ndarray | None = None,
              blink: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """One rendered RGB frame and its image landmarks."""
        face = self._face
        pose = np.eye(2, 3) if pose is None else np.asarray(pose, dtype=np.float64)
        canonical = self.canonical_landmarks(params, blink)
        destination = face.mesh_points(canonical, pose)
        image = piecewise_affine_warp(face.image, self._source, destination, face.triangles,
                                      degenerate="least_squares", tolerance=FLAT_TOLERANCE,
                                      border_mode=cv2.BORDER_REFLECT)
        to_image = compose(pose, invert_transform(face.to_canonical))
        tint_lips(image, canonical, to_image, face.lip_colour,
                  float(np.asarray(params, dtype=np.float64)[PROTRUSION]))
        paint_mouth(image, canonical, np.asarray(params, dtype=np.float64), to_image,
                    face.geometry, face.teeth_colour, face.lip_colour)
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


__all__ = ["BLINK_INTERVAL", "FLAT_TOLERANCE", "FPS", "DemoSpeaker", "Motion", "contact_sheet"]
