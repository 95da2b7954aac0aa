"""Piecewise-affine warp through a triangle mesh (DESIGN.md §5.2, §7).

One implementation for both users: the join morph (:mod:`unitsel.render.morph`, patches warped
between two mouth shapes) and the demo speaker (:mod:`unitsel.parametric.demo_speaker`, the photo
warped to the landmarks of DVM parameters).

The warp
    Every output pixel lies in one destination triangle, found by rasterising the destination
    triangles into a label image (:func:`cv2.fillConvexPoly`, 4 bits of sub-pixel precision,
    label ``t + 1`` for triangle ``t``; 8-bit labels looked up with :func:`cv2.LUT` when there
    are fewer than :data:`LUT_LABELS`); that triangle's affine map ``destination → source``
    says where to sample the input, and one :func:`cv2.remap` samples it (bilinear). Label 0 —
    pixels no triangle covers — maps to itself. (At 512×512 with the demo speaker's 248
    triangles the 8-bit labels, the table look-up and the in-place arithmetic take the maps
    from ~9.8 to ~6 ms a frame, with the same bits.)

Triangles that cover no area (``degenerate``)
    A triangle whose destination collapses to a line (closed lips, a blink) has no affine map.
    ``"skip"`` (the morph): a triangle with ``|det| <= tolerance`` is not drawn, so its pixels
    belong to its neighbours or map to themselves. ``"least_squares"`` (the demo speaker): one
    with ``|det| < tolerance``, or whose exact map would magnify more than
    :data:`MAX_MAGNIFICATION` times in some direction (a sliver), takes the least-squares map
    along its long side (its centred vertices' pseudo-inverse without the thin direction, so
    that it does not magnify across it) and is drawn before the others, so that its neighbours
    own the pixels they share. (The exact map of a closed lip's sliver magnified hundreds of
    times across it: the pixels the rasteriser gives it on its edges then sampled the photo far
    away, dark and orange specks along nearly closed lips that a newcomer saw.)
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

SUBPIXEL_BITS = 4
"""Fractional bits of the vertex positions given to :func:`cv2.fillConvexPoly`."""

DEGENERATE = ("skip", "least_squares")
MAX_MAGNIFICATION = 8.0
"""With ``degenerate="least_squares"``, a triangle whose exact map (destination → source)
stretches some direction more than this many times counts as flat (module docstring): a pixel
half outside it then samples at most 4 source pixels away."""
SLIVER_RCOND = 0.5
"""A flat triangle's map keeps the directions of its centred vertices whose singular value is
at least this fraction of the largest (its long side; both for a tiny, well-shaped one)."""
LUT_LABELS = 256
"""Meshes of fewer triangles than this label their pixels in 8 bits and look the maps up with
:func:`cv2.LUT`; larger ones use 32-bit labels and :func:`numpy.take`."""


@functools.cache
def pixel_grid(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The x and y coordinates of every pixel of an ``(height, width)`` image, raveled.

    Returns
    -------
    xs, ys : ndarray, shape (height * width,), float32
        Read-only (cached per size).
    """
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
    xs, ys = xs.ravel(), ys.ravel()
    xs.setflags(write=False)
    ys.setflags(write=False)
    return xs, ys


def triangle_maps(source: np.ndarray, destination: np.ndarray, triangles: np.ndarray, *,
                  degenerate: str = "skip", tolerance: float = 1e-9
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The affine map of every triangle, destination → source, and the order to draw them.

    Parameters
    ----------
    source, destination : ndarray, shape (V, 2)
        Vertex positions (pixels) in the input and in the output.
    triangles : ndarray, shape (T, 3)
        Vertex indices.
    degenerate : {"skip", "least_squares"}
        What becomes of triangles that cover no area (module docstring).
    tolerance : float
        ``|det|`` of a triangle's homogeneous destination matrix below which it covers no area.

    Returns
    -------
    maps : ndarray, shape (T, 2, 3), float64
        ``[sx, sy] = maps[t] @ [dx, dy, 1]``; the identity for skipped triangles.
    order : ndarray, shape (N,), int
        The triangles to draw, in drawing order (later ones own shared pixels).
    """
    if degenerate not in DEGENERATE:
        raise ValueError(f"degenerate={degenerate!r}: use one of {', '.join(DEGENERATE)}")
    dst = destination[triangles]  # (T, 3, 2)
    src = source[triangles]
    homogeneous = np.concatenate([dst, np.ones((*dst.shape[:2], 1))], axis=2)  # rows = points
    area = np.abs(np.linalg.det(homogeneous))
    flat = ~(area > tolerance) if degenerate == "skip" else area < tolerance
    maps = np.empty((len(triangles), 2, 3))
    if (~flat).any():
        # solve homogeneous @ X = src for X (3x2): the map is X.T
        maps[~flat] = np.linalg.solve(homogeneous[~flat], src[~flat]).transpose(0, 2, 1)
    if degenerate != "skip" and (~flat).any():  # slivers: see MAX_MAGNIFICATION
        stretch = np.linalg.norm(maps[~flat][:, :, :2], ord=2, axis=(1, 2))
        flat[np.flatnonzero(~flat)[stretch > MAX_MAGNIFICATION]] = True
    if degenerate == "skip":
        maps[flat] = np.eye(2, 3)
        return maps, np.flatnonzero(~flat)
    if flat.any():
        dst_centre = dst[flat].mean(axis=1, keepdims=True)
        src_centre = src[flat].mean(axis=1, keepdims=True)
        # (dst - dst_centre) @ X = src - src_centre, without the thin direction
        linear = (np.linalg.pinv(dst[flat] - dst_centre, rcond=SLIVER_RCOND)
                  @ (src[flat] - src_centre)).transpose(0, 2, 1)  # (F, 2, 2)
        shift = src_centre[:, 0, :] - np.einsum("fij,fj->fi", linear, dst_centre[:, 0, :])
        maps[flat] = np.concatenate([linear, shift[:, :, None]], axis=2)
    return maps, np.concatenate([np.flatnonzero(flat), np.flatnonzero(~flat)])


def piecewise_affine_maps(source: np.ndarray, destination: np.ndarray, triangles: np.ndarray,
                          shape: tuple[int, int], *, degenerate: str = "skip",
                          tolerance: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """:func:`cv2.remap` maps that move each source triangle onto its destination triangle.

    Parameters
    ----------
    source, destination : ndarray, shape (V, 2)
        Vertex positions (pixels) in the input and in the output.
    triangles : ndarray, shape (T, 3)
        Vertex indices.
    shape : (int, int)
        ``(height, width)`` of the output.
    degenerate, tolerance
        As for :func:`triangle_maps`.

    Returns
    -------
    map_x, map_y : ndarray, shape (height, width), float32
        For every output pixel, where to sample the input.
    """
    height, width = shape
    maps, order = triangle_maps(source, destination, triangles, degenerate=degenerate,
                                tolerance=tolerance)
    # label 0: the identity, for pixels no triangle covers
    coefficients = np.concatenate([np.eye(2, 3)[None], maps]).reshape(-1, 6).T.astype(np.float32)
    small = len(coefficients[0]) <= LUT_LABELS
    labels = np.zeros((height, width), np.uint8 if small else np.int32)
    vertices = np.round(destination[triangles] * (1 << SUBPIXEL_BITS)).astype(np.int32)
    for t in order:
        cv2.fillConvexPoly(labels, vertices[t], int(t) + 1, lineType=cv2.LINE_8,
                           shift=SUBPIXEL_BITS)
    xs, ys = pixel_grid(height, width)
    if small:  # each coefficient looked up by OpenCV's table: the same values as np.take
        table = np.zeros((LUT_LABELS, 6), np.float32)
        table[:len(coefficients[0])] = coefficients.T
        a, b, c, d, e, f = (cv2.LUT(labels, np.ascontiguousarray(table[:, k])).ravel()
                            for k in range(6))
    else:
        index = labels.ravel()
        a, b, c, d, e, f = (np.take(row, index) for row in coefficients)
    # (a * xs + b * ys) + c in float32, in place: the same roundings as the plain expression
    map_x = np.multiply(a, xs, out=a)
    map_x += np.multiply(b, ys, out=b)
    map_x += c
    map_y = np.multiply(d, xs, out=d)
    map_y += np.multiply(e, ys, out=e)
    map_y += f
    map_x, map_y = map_x.reshape(height, width), map_y.reshape(height, width)
    return map_x, map_y


def piecewise_affine_warp(image: np.ndarray, source: np.ndarray, destination: np.ndarray,
                          triangles: np.ndarray, *, shape: tuple[int, int] | None = None,
                          degenerate: str = "skip", tolerance: float = 1e-9,
                          border_mode: int = cv2.BORDER_REPLICATE,
                          interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """``image`` warped so that each source triangle lands on its destination triangle.

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, C)
    source, destination : ndarray, shape (V, 2)
        Vertex positions (pixels) in ``image`` and in the output.
    triangles : ndarray, shape (T, 3)
        Vertex indices.
    shape : (int, int), optional
        ``(height, width)`` of the output; default the image's.
    degenerate, tolerance
        As for :func:`triangle_maps`.
    border_mode : int
        How :func:`cv2.remap` samples outside ``image`` (an OpenCV ``BORDER_*`` constant).
    interpolation : int
        How it samples between pixels (an OpenCV ``INTER_*`` constant; default bilinear).

    Returns
    -------
    ndarray, same dtype as ``image``.
    """
    map_x, map_y = piecewise_affine_maps(source, destination, triangles,
                                         image.shape[:2] if shape is None else shape,
                                         degenerate=degenerate, tolerance=tolerance)
    return cv2.remap(np.ascontiguousarray(image), map_x, map_y, interpolation,
                     borderMode=border_mode)


__all__ = [
    "DEGENERATE",
    "MAX_MAGNIFICATION",
    "SLIVER_RCOND",
    "SUBPIXEL_BITS",
    "piecewise_affine_maps",
    "piecewise_affine_warp",
    "pixel_grid",
    "triangle_maps",
]
