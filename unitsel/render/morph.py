"""Join morph: piecewise-affine mesh warp of canonical patches and cross-dissolve (DESIGN.md §5.2).

The mesh
    Vertices are the landmarks the lower face moves — jaw 2–14, the bottom of the nose 31–35,
    the mouth 48–67 — in patch pixel coordinates, plus :data:`BORDER_POINTS_PER_SIDE` fixed points
    on every side of the patch (corners included) that never move, so the warp is the identity
    at the patch border and everything stays continuous. The triangles are a Delaunay
    triangulation of :data:`unitsel.face.canonical.MEAN_SHAPE`'s vertices, computed once and used
    for every shape (the same triangle always joins the same landmarks, so the warp between two
    shapes is well defined).

The warp
    Warping a patch from shape ``S`` to shape ``D`` is piecewise affine
    (:mod:`unitsel.render.mesh`): each pixel of the output lies in one triangle of ``D`` (found
    by rasterising ``D``'s triangles into a label image with :func:`cv2.fillConvexPoly`), and
    that triangle's affine map ``D → S`` gives where to sample the input; the samples are taken
    in one :func:`cv2.remap` (bicubic, border pixels repeated: bilinear sampling between pixel
    centres is a low-pass filter that visibly softened the lips at every join). Triangles that
    collapse to a
    line are not drawn; pixels no triangle covers (the odd one on the hull's edge) map to
    themselves, as the fixed border does.

The morph
    A frame that blends runs with weights ``w_R`` (:mod:`unitsel.render.timewarp`) gets the shape
    ``sum_R w_R S_R``; every run's patch is warped to it and they are cross-dissolved
    (:func:`morph_layers`); the compositor draws the mask of the in-between shape. The dissolve
    is split in two bands: the coarse band (a Gaussian of :data:`DETAIL_SIGMA` canonical units)
    is blended with the weights ``w_R``, the fine detail that remains with the weights
    ``w_R ** DETAIL_SHARPNESS`` (renormalised), so it comes mostly from the heavier run.
    Averaging two textures that never line up exactly averages their detail away: on the demo
    speaker, where ~70 % of the frames lie in a join window, a plain dissolve left the mouth
    0.55 as sharp (Laplacian variance relative to the eyes, before encoding) as the recording,
    the heavier run alone 0.73, the two bands 0.69 with an exponent of 8 (measured before the
    exponent became 3: at 8 the re-detected mouth jumped faster than the recordings' 95th
    percentile at one GRID join; it is 6 now, :data:`DETAIL_SHARPNESS`). With
    ``normalised_shapes=True`` (off by default) the shapes blended are the normalised ones and
    each layer is warped from the shape its pixels show (its measured landmarks), in the same
    single warp.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from unitsel.face.canonical import LOWER_FACE, MEAN_SHAPE, PatchGeometry, apply_transform
from unitsel.render.mesh import piecewise_affine_maps, piecewise_affine_warp

MESH_LANDMARKS = (*range(2, 15), *range(31, 36), *range(48, 68))
"""Landmarks that are mesh vertices: jaw 2–14, nose bottom 31–35, mouth 48–67."""

BORDER_POINTS_PER_SIDE = 5
"""Fixed points along each side of the patch, corners included."""

DETAIL_SIGMA = 0.04
"""Scale (canonical units) below which the join dissolve takes detail from the heavier run."""

DETAIL_SHARPNESS = 6.0
"""Exponent on the run weights for the fine band of the dissolve (module docstring). At 8 the
detail switched runs so abruptly that the re-detected mouth jumped faster than the recordings'
95th percentile at a GRID join (tests/synthesis); 3 kept the joins as smooth as before. 6
(2026-12-17, with the guide's contrast): the join-speed and closure tests pass; on 20
cross-validation GRID sentences the meter's r moves by 0.000 ± 0.003 (height) and +0.006 ±
0.011 (width) against 3 and the sharpness against the source frames 1.006 → 1.025; on the demo
speaker, whose frames lie ~60 % in join windows, `unitsel say`'s test sentence 0.94 → 0.98."""

FLAT_TOLERANCE = 1e-9
"""Triangles whose destination covers no more area than this are not drawn
(:mod:`unitsel.render.mesh`, ``degenerate="skip"``)."""


def border_points(geometry: PatchGeometry = LOWER_FACE) -> np.ndarray:
    """Fixed mesh vertices on the patch border (patch pixel coordinates), shape (B, 2).

    They lie on the outer edges of the edge pixels (-0.5 and size - 0.5), so every pixel centre
    of the patch is inside the mesh.
    """
    width, height = geometry.size
    xs = np.linspace(-0.5, width - 0.5, BORDER_POINTS_PER_SIDE)
    ys = np.linspace(-0.5, height - 0.5, BORDER_POINTS_PER_SIDE)
    top = np.stack([xs, np.full_like(xs, -0.5)], axis=1)
    bottom = np.stack([xs, np.full_like(xs, height - 0.5)], axis=1)
    left = np.stack([np.full_like(ys[1:-1], -0.5), ys[1:-1]], axis=1)
    right = np.stack([np.full_like(ys[1:-1], width - 0.5), ys[1:-1]], axis=1)
    return np.concatenate([top, bottom, left, right])


def delaunay_triangles(vertices: np.ndarray) -> np.ndarray:
    """SciPy's (Qhull's) Delaunay triangles of ``vertices`` (N, 2), shape (T, 3) int64.

    The mesh of a geometry is the same in every process, so it is kept in the user cache
    (``mesh/SHA.npy``, keyed by the vertices' bytes and SciPy's version): a command then need
    not import ``scipy.spatial`` (0.3-1 s). A cache that cannot be read or written is
    ignored."""
    import hashlib

    from unitsel.files import cached, package_version, user_cache_dir

    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    key = hashlib.sha1(vertices.tobytes() + str(vertices.shape).encode()
                       + package_version("scipy").encode()).hexdigest()

    def load(path: Path) -> np.ndarray:
        triangles = np.load(path, allow_pickle=False)
        if not (triangles.ndim == 2 and triangles.shape[1] == 3 and triangles.dtype == np.int64
                and len(triangles) and triangles.min() >= 0
                and triangles.max() < len(vertices)):
            raise ValueError(f"{path}: not triangles of these vertices")
        return triangles

    def build() -> np.ndarray:
        from scipy.spatial import Delaunay

        return Delaunay(vertices).simplices.astype(np.int64)

    def save(triangles: np.ndarray, tmp: Path) -> None:
        with open(tmp, "wb") as file:
            np.save(file, triangles)

    return cached(user_cache_dir() / "mesh" / f"{key}.npy", load, build, save)


@dataclass(frozen=True, eq=False)
class MorphMesh:
    """The triangulated lower-face mesh of one patch geometry (module docstring).

    Build with :meth:`build`; :meth:`warp_maps` and :meth:`warp` use it.

    Attributes
    ----------
    geometry : PatchGeometry
    triangles : ndarray, shape (T, 3), int64
        Vertex indices: ``0 .. len(MESH_LANDMARKS) - 1`` are the landmarks of
        :data:`MESH_LANDMARKS`, then the border points.
    border : ndarray, shape (B, 2)
        The fixed border vertices (patch pixels).
    """

    geometry: PatchGeometry
    triangles: np.ndarray
    border: np.ndarray

    @classmethod
    def build(cls, geometry: PatchGeometry = LOWER_FACE) -> MorphMesh:
        """Triangulate :data:`MEAN_SHAPE`'s mesh landmarks and the border (module docstring)."""
        border = border_points(geometry)
        vertices = np.concatenate([cls._landmark_pixels(geometry, MEAN_SHAPE), border])
        triangles = delaunay_triangles(vertices)
        # consistent (counter-clockwise in pixel coordinates) orientation
        a, b, c = (vertices[triangles[:, i]] for i in range(3))
        cross = ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                 - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
        flip = cross < 0
        triangles[flip] = triangles[flip][:, [0, 2, 1]]
        return cls(geometry, triangles, border)

    @staticmethod
    def _landmark_pixels(geometry: PatchGeometry, canonical: np.ndarray) -> np.ndarray:
        points = np.asarray(canonical, dtype=np.float64)[list(MESH_LANDMARKS)]
        return apply_transform(geometry.canonical_to_patch, points)

    def vertices(self, canonical: np.ndarray) -> np.ndarray:
        """Mesh vertices (patch pixels) of a 68-point canonical shape, shape (V, 2)."""
        return np.concatenate([self._landmark_pixels(self.geometry, canonical), self.border])

    def warp_maps(self, source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`cv2.remap` maps that warp a patch of shape ``source`` to shape ``target``.

        Parameters
        ----------
        source, target : ndarray, shape (68, 2)
            Canonical landmarks of the input patch and of the wanted output.

        Returns
        -------
        map_x, map_y : ndarray, shape (H, W), float32
            For every output pixel, where to sample the input.
        """
        return piecewise_affine_maps(self.vertices(source), self.vertices(target),
                                     self.triangles, self.geometry.shape, degenerate="skip",
                                     tolerance=FLAT_TOLERANCE)

    def warp(self, image: np.ndarray, source: np.ndarray, target: np.ndarray) -> np.ndarray:
        """``image`` (a patch or a mask of this geometry) warped from shape ``source`` to
        ``target`` (bicubic, border pixels repeated)."""
        return piecewise_affine_warp(image, self.vertices(source), self.vertices(target),
                                     self.triangles, shape=self.geometry.shape,
                                     degenerate="skip", tolerance=FLAT_TOLERANCE,
                                     border_mode=cv2.BORDER_REPLICATE,
                                     interpolation=cv2.INTER_CUBIC)


def blend_shapes(shapes: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The in-between shape ``sum_R w_R S_R`` of ``(K, 68, 2)`` shapes and ``(K,)`` weights."""
    weights = np.asarray(weights, dtype=np.float64)
    return np.tensordot(weights / weights.sum(), np.asarray(shapes, dtype=np.float64), axes=1)


def morph_layers(
    mesh: MorphMesh,
    patches: np.ndarray,
    shapes: np.ndarray,
    weights: np.ndarray,
    sources: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Warp every layer to the weighted in-between shape and cross-dissolve (module docstring).

    Parameters
    ----------
    mesh : MorphMesh
    patches : ndarray, shape (K, H, W, 3) (or (K, H, W)), uint8
    shapes : ndarray, shape (K, 68, 2)
        Canonical landmarks of each layer: the shapes that are blended.
    weights : ndarray, shape (K,)
        Cross-dissolve weights (normalised here).
    sources : ndarray, shape (K, 68, 2), optional
        The shapes the layers' pixels show, when they differ from ``shapes`` (a corpus's
        measured landmarks beside its mouth-normalised ones, ``unitsel.corpus.schema``): each
        layer is warped from its source to the in-between shape, so the normalisation costs
        no extra resampling. Default ``shapes``.

    Returns
    -------
    patch : ndarray, shape (H, W, 3), uint8
    shape : ndarray, shape (68, 2), float64
        The in-between shape (what the frame shows).
    """
    weights = np.asarray(weights, dtype=np.float64)
    weights = weights / weights.sum()
    target = blend_shapes(shapes, weights)
    sources = shapes if sources is None else sources
    detail = weights ** DETAIL_SHARPNESS
    detail = detail / detail.sum()
    sigma = DETAIL_SIGMA * mesh.geometry.pixels_per_unit
    total = np.zeros(patches.shape[1:], dtype=np.float32)
    for k in range(len(weights)):
        image = mesh.warp(patches[k], sources[k], target).astype(np.float32)
        coarse = cv2.GaussianBlur(image, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
        total += np.float32(detail[k]) * image + np.float32(weights[k] - detail[k]) * coarse
    return np.clip(total + 0.5, 0, 255).astype(np.uint8), target


__all__ = [
    "BORDER_POINTS_PER_SIDE",
    "DETAIL_SHARPNESS",
    "DETAIL_SIGMA",
    "FLAT_TOLERANCE",
    "MESH_LANDMARKS",
    "MorphMesh",
    "blend_shapes",
    "border_points",
    "morph_layers",
]
