"""Pose normalisation, lip measurements and the canonical lower-face patch (DESIGN.md §6).

The canonical frame
    Origin midway between the two eye centres, where an eye centre is the midpoint of its two
    corners (landmarks 36 and 39, 42 and 45); x axis from the subject's right eye to the left eye
    (image right on a frontal face); y axis downwards (image convention, towards the chin); unit
    length the inter-ocular distance (distance between the eye centres). :data:`MEAN_SHAPE` gives
    the 68 dlib landmarks of a frontal face in this frame.

Pose
    Per frame, the least-squares similarity transform (rotation, uniform scale, translation; no
    reflection) that maps the frame's stable points — eye corners 36, 39, 42, 45 and nose bridge
    27–30 — onto the same points of :data:`MEAN_SHAPE` (closed-form Procrustes, vectorised over
    frames). Transforms are 2x3 matrices ``[A | t]`` acting on column vectors ``(x, y, 1)``.

Lips (canonical units)
    Outer height ``y57 - y51``, inner height ``y66 - y62`` (signed vertical distances in the
    canonical frame: small negative values mean the predictor let the lips overlap), width
    ``|p54 - p48|``.

Patch
    :data:`LOWER_FACE` is the canonical rectangle from just above the nose tip to below the
    lowest chin, cheek to cheek, sampled at 40 pixels per unit (100 x 74 pixels): the default
    where no corpus is involved, and the geometry of corpora built before the resolution
    followed the face. A corpus build samples the same rectangle at
    :func:`pixels_per_unit_for` its recordings' median inter-ocular distance in pixels
    (:data:`PATCH_OVERSAMPLING` times it, between :data:`MIN_PIXELS_PER_UNIT` and the memory
    cap :data:`MAX_PIXELS_PER_UNIT`) and stores the geometry in its meta; every user of the
    corpus's patches (renderer, morph mesh, background, demo) takes it from there.
    Pixel ``(col, row)`` of a patch has its centre at canonical
    ``(left + (col + 0.5) / ppu, top + (row + 0.5) / ppu)``; image pixel centres are at integer
    coordinates (dlib's and OpenCV's convention). The renderer maps a patch into a frame with
    :meth:`PatchGeometry.patch_to_image` of that frame's ``to_canonical``.

Resampling
    A patch is cut with Lanczos interpolation (:data:`CUT_INTERPOLATION`). A pose warp samples
    between pixel centres, and bilinear interpolation there is a low-pass filter: on a GRID
    recording, cutting its own patches bilinearly at 40 pixels per unit and pasting them back
    kept 0.61 of the mouth's Laplacian variance (relative to the eyes); Lanczos at 1.25x the
    source resolution keeps all of it (1.00). A patch *coarser* than its frame (a face above the
    :data:`MAX_PIXELS_PER_UNIT` cap: 720p and up) is cut bicubically
    (:data:`DOWNSCALE_CUT_INTERPOLATION`), a fifth of Lanczos's cost (8x8 taps a pixel).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

# Mean dlib 68-point shape of a frontal face in the canonical frame (module docstring): the mean
# of 548 detector-initialised frames of GRID speaker 1, each put into the canonical frame by its
# eye centres, then averaged with its mirror image (left/right points swapped, x negated) so that
# the template is exactly symmetric. Any frontal mean shape would serve; this one fixes the units.
MEAN_SHAPE = np.array([
    (-1.138, 0.077), (-1.112, 0.400), (-1.082, 0.721), (-1.047, 1.043),  # 0–3 jaw
    (-0.971, 1.345), (-0.813, 1.613), (-0.583, 1.826), (-0.317, 1.981),  # 4–7
    (0.000, 2.038), (0.317, 1.981), (0.583, 1.826), (0.813, 1.613),  # 8–11
    (0.971, 1.345), (1.047, 1.043), (1.082, 0.721), (1.112, 0.400),  # 12–15
    (1.138, 0.077), (-0.943, -0.212), (-0.823, -0.380), (-0.621, -0.437),  # 16 jaw, 17–19 brow
    (-0.405, -0.417), (-0.197, -0.355), (0.197, -0.355), (0.405, -0.417),  # 20–23 brows
    (0.621, -0.437), (0.823, -0.380), (0.943, -0.212), (0.000, -0.090),  # 24–26 brow, 27 nose
    (0.000, 0.128), (0.000, 0.340), (0.000, 0.564), (-0.246, 0.785),  # 28–30 nose, 31 nostril
    (-0.125, 0.810), (0.000, 0.833), (0.125, 0.810), (0.246, 0.785),  # 32–35 nostrils
    (-0.708, -0.014), (-0.582, -0.074), (-0.432, -0.069), (-0.292, 0.014),  # 36–39 right eye
    (-0.436, 0.045), (-0.590, 0.046), (0.292, 0.014), (0.432, -0.069),  # 40–41, 42–43 left eye
    (0.582, -0.074), (0.708, -0.014), (0.590, 0.046), (0.436, 0.045),  # 44–47 left eye
    (-0.442, 1.273), (-0.291, 1.193), (-0.125, 1.142), (0.000, 1.178),  # 48–51 outer lip
    (0.125, 1.142), (0.291, 1.193), (0.442, 1.273), (0.295, 1.409),  # 52–55
    (0.135, 1.476), (0.000, 1.490), (-0.135, 1.476), (-0.295, 1.409),  # 56–59
    (-0.367, 1.277), (-0.126, 1.238), (0.000, 1.251), (0.126, 1.238),  # 60–63 inner lip
    (0.367, 1.277), (0.126, 1.323), (0.000, 1.338), (-0.126, 1.323),  # 64–67
], dtype=np.float64)

STABLE_POINTS = (36, 39, 42, 45, 27, 28, 29, 30)
"""Landmarks that speech does not move: eye corners and nose bridge (DESIGN.md §6)."""

TEMPLATE = MEAN_SHAPE[list(STABLE_POINTS)]
"""The canonical positions of :data:`STABLE_POINTS`, shape (8, 2)."""

JAW_LINE = tuple(range(2, 15))
"""Jaw landmarks that bound the lower-face mask (cheek, chin, cheek)."""

LIP_COLUMNS = ("outer_height", "inner_height", "width")


# --- transforms -----------------------------------------------------------------------------


def fit_similarity(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Least-squares similarity transforms mapping ``points`` onto ``targets``.

    Parameters
    ----------
    points : ndarray, shape (..., N, 2)
        Source points (NaN rows make that transform NaN).
    targets : ndarray, shape (N, 2)

    Returns
    -------
    ndarray, shape (..., 2, 3), float64
        ``[[a, -b, tx], [b, a, ty]]`` minimising ``sum |A p + t - q|^2``.
    """
    w = _complex(np.asarray(targets, dtype=np.float64))
    w_mean = w.mean()
    return _fit_to(np.asarray(points, dtype=np.float64), np.conj(w - w_mean), w_mean)


def _complex(points: np.ndarray) -> np.ndarray:
    return points[..., 0] + 1j * points[..., 1]


def _fit_to(points: np.ndarray, conj_centred_targets: np.ndarray, target_mean: complex
            ) -> np.ndarray:
    # In complex numbers z = x + iy a similarity is w = k z + t; the least-squares k is
    # sum((z - mean z) conj(w - mean w)) conj / sum |z - mean z|^2, i.e. the conjugate below.
    z = _complex(points)
    z_mean = z.sum(axis=-1, keepdims=True) / z.shape[-1]
    u = z - z_mean
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.conj(u @ conj_centred_targets) / (u.real * u.real + u.imag * u.imag).sum(axis=-1)
    t = target_mean - k * z_mean[..., 0]
    transform = np.empty((*k.shape, 2, 3))
    transform[..., 0, 0] = transform[..., 1, 1] = k.real
    transform[..., 0, 1] = -k.imag
    transform[..., 1, 0] = k.imag
    transform[..., 0, 2] = t.real
    transform[..., 1, 2] = t.imag
    return transform


_STABLE_INDEX = np.array(STABLE_POINTS)
_TEMPLATE_MEAN = complex(_complex(TEMPLATE).mean())
_TEMPLATE_CONJ_CENTRED = np.conj(_complex(TEMPLATE) - _TEMPLATE_MEAN)


def to_canonical_transform(landmarks: np.ndarray) -> np.ndarray:
    """Image → canonical similarity of each frame from its stable points (DESIGN.md §6).

    Parameters
    ----------
    landmarks : ndarray, shape (..., 68, 2)
        Image landmarks (NaN where the face is lost).

    Returns
    -------
    ndarray, shape (..., 2, 3), float64 (NaN where the landmarks are NaN)
    """
    points = np.asarray(landmarks, dtype=np.float64)[..., _STABLE_INDEX, :]
    return _fit_to(points, _TEMPLATE_CONJ_CENTRED, _TEMPLATE_MEAN)


def apply_transform(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points ``(..., N, 2)`` (or one point, ``(2,)``) mapped by 2x3 transforms ``(..., 2, 3)``."""
    transform = np.asarray(transform, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    if points.ndim == 1:
        return transform[..., :2] @ points + transform[..., 2]
    return points @ np.swapaxes(transform[..., :2], -1, -2) + transform[..., None, :, 2]


def invert_transform(transform: np.ndarray) -> np.ndarray:
    """Inverse of 2x3 affine transforms ``(..., 2, 3)``."""
    transform = np.asarray(transform, dtype=np.float64)
    linear_inverse = np.linalg.inv(transform[..., :2])
    inverse = np.empty_like(transform)
    inverse[..., :2] = linear_inverse
    inverse[..., 2] = -np.einsum("...ij,...j->...i", linear_inverse, transform[..., 2])
    return inverse


def compose(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """The 2x3 transform ``outer ∘ inner`` (apply ``inner`` first)."""
    outer = np.asarray(outer, dtype=np.float64)
    inner = np.asarray(inner, dtype=np.float64)
    result = np.empty(np.broadcast_shapes(outer.shape, inner.shape))
    result[..., :2] = outer[..., :2] @ inner[..., :2]
    result[..., 2] = np.einsum("...ij,...j->...i", outer[..., :2], inner[..., 2]) + outer[..., 2]
    return result


# --- lips -----------------------------------------------------------------------------------


def lip_measurements(canonical: np.ndarray) -> np.ndarray:
    """Outer height, inner height and width of the lips (DESIGN.md §6), canonical units.

    Parameters
    ----------
    canonical : ndarray, shape (..., 68, 2)
        Landmarks in the canonical frame.

    Returns
    -------
    ndarray, shape (..., 3), float32
        Columns :data:`LIP_COLUMNS`: ``y57 - y51``, ``y66 - y62``, ``|p54 - p48|``.
    """
    c = np.asarray(canonical, dtype=np.float64)
    outer = c[..., 57, 1] - c[..., 51, 1]
    inner = c[..., 66, 1] - c[..., 62, 1]
    width = np.linalg.norm(c[..., 54, :] - c[..., 48, :], axis=-1)
    return np.stack([outer, inner, width], axis=-1).astype(np.float32)


# --- the lower-face patch -------------------------------------------------------------------


@dataclass(frozen=True)
class PatchGeometry:
    """Where a canonical patch is cut from the canonical frame, and at what scale.

    Attributes
    ----------
    left, top, right, bottom : float
        The canonical rectangle (canonical units, module docstring).
    pixels_per_unit : float
        Patch pixels per canonical unit (per inter-ocular distance).
    mask_top_margin : float
        The mask's upper edge lies this far below the bottom of the nose (landmark 33).
    mask_feather : float
        Gaussian sigma of the mask's feathered edge, canonical units; the mask is eroded by
        one sigma first, so it has faded to ~0 one sigma outside the jaw line.
    """

    left: float
    top: float
    right: float
    bottom: float
    pixels_per_unit: float
    mask_top_margin: float = 0.03
    mask_feather: float = 0.06

    @property
    def width(self) -> int:
        """Patch width in pixels."""
        return round((self.right - self.left) * self.pixels_per_unit)

    @property
    def height(self) -> int:
        """Patch height in pixels."""
        return round((self.bottom - self.top) * self.pixels_per_unit)

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)`` of a patch in pixels."""
        return self.height, self.width

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` of a patch in pixels (OpenCV's order)."""
        return self.width, self.height

    @property
    def canonical_to_patch(self) -> np.ndarray:
        """2x3 transform canonical coordinates → patch pixel coordinates."""
        s = self.pixels_per_unit
        return np.array([[s, 0.0, -self.left * s - 0.5], [0.0, s, -self.top * s - 0.5]])

    def image_to_patch(self, to_canonical: np.ndarray) -> np.ndarray:
        """Image → patch pixel transforms, given image → canonical ``(..., 2, 3)``."""
        return compose(self.canonical_to_patch, to_canonical)

    def patch_to_image(self, to_canonical: np.ndarray) -> np.ndarray:
        """Patch pixel → image transforms (what the renderer warps a patch back with)."""
        return invert_transform(self.image_to_patch(to_canonical))

    def to_dict(self) -> dict:
        """JSON-ready description (stored in a corpus's meta table)."""
        return {**asdict(self), "width": self.width, "height": self.height,
                "frame": "canonical: origin between the eye centres, x to the subject's left, "
                         "y down, unit = inter-ocular distance; pixel centres at +0.5"}

    @classmethod
    def from_dict(cls, data: dict) -> PatchGeometry:
        """The geometry :meth:`to_dict` described."""
        return cls(**{name: float(data[name]) for name in cls.__dataclass_fields__})


    def with_pixels_per_unit(self, pixels_per_unit: float) -> PatchGeometry:
        """The same canonical rectangle sampled at ``pixels_per_unit``."""
        return replace(self, pixels_per_unit=float(pixels_per_unit))


LOWER_FACE = PatchGeometry(left=-1.25, top=0.55, right=1.25, bottom=2.4, pixels_per_unit=40.0)
"""The default lower-face patch geometry (100 x 74 pixels; module docstring)."""

PATCH_HEIGHT, PATCH_WIDTH = LOWER_FACE.shape

PATCH_OVERSAMPLING = 1.25
"""Patch pixels per source pixel (per pixel of inter-ocular distance). A patch is resampled
twice (cut, then pasted into the output frame at another sub-pixel phase); with the patch a
little finer than the source the second warp is a mild downsampling and keeps the source's
detail (module docstring, Resampling: 0.87 of the mouth's relative Laplacian variance at 1.0x,
1.00 at 1.25x on GRID)."""

MIN_PIXELS_PER_UNIT = 40.0
"""Patches are never coarser than :data:`LOWER_FACE`'s 40 pixels per unit."""

MAX_PIXELS_PER_UNIT = 80.0
"""Memory cap on the patch resolution: at 80 pixels per unit a patch is 200 x 148 pixels, 89 KB
of RGB plus a 30 KB mask per frame (4x the 40-pixel patch); an hour of 25 fps video stores
10.7 GB of patches (memory-mapped: a synthesis reads only the frames it shows), a 3-minute
corpus 0.5 GB. A face larger than 64 pixels between the eyes (720p and up) is stored downsampled
to this; its renders are upscaled from it by up to the face's size over 80."""

PATCH_SAMPLING = "lanczos, 1.25x the inter-ocular distance, 40-80 px per unit"
"""How corpus builds sample patches now (the demo cache is rebuilt when this changes)."""


def pixels_per_unit_for(inter_ocular: float) -> float:
    """The patch resolution for faces ``inter_ocular`` pixels between the eye centres:
    :data:`PATCH_OVERSAMPLING` times it, rounded, within
    [:data:`MIN_PIXELS_PER_UNIT`, :data:`MAX_PIXELS_PER_UNIT`] (:data:`MIN_PIXELS_PER_UNIT`
    when it is not a positive number)."""
    if not (inter_ocular > 0 and np.isfinite(inter_ocular)):
        return MIN_PIXELS_PER_UNIT
    wanted = float(round(PATCH_OVERSAMPLING * inter_ocular))
    return float(min(MAX_PIXELS_PER_UNIT, max(MIN_PIXELS_PER_UNIT, wanted)))


def source_pixels_per_unit(to_canonical: np.ndarray) -> np.ndarray:
    """Image pixels per canonical unit (the inter-ocular distance in pixels) of image →
    canonical similarities ``(..., 2, 3)``: one over their scale."""
    linear = np.asarray(to_canonical, dtype=np.float64)[..., :2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 / np.sqrt(np.abs(np.linalg.det(linear)))


def patch_geometry(geometry: PatchGeometry = LOWER_FACE) -> dict:
    """A geometry (default :data:`LOWER_FACE`) as a JSON-ready dict (for the corpus meta)."""
    return geometry.to_dict()


def warp_patch(frame: np.ndarray, to_canonical: np.ndarray,
               geometry: PatchGeometry = LOWER_FACE, downscale: bool | None = None) -> np.ndarray:
    """The canonical lower-face patch of one frame.

    Parameters
    ----------
    frame : ndarray, shape (H, W, 3), uint8
        The RGB frame.
    to_canonical : ndarray, shape (2, 3)
        The frame's image → canonical transform.
    downscale : bool, optional
        Cut with :data:`DOWNSCALE_CUT_INTERPOLATION`; by default when this frame's patch is
        coarser than the frame (:func:`is_downscale`). A recording decides once for all its
        frames (:func:`recording_downscale`).

    Returns
    -------
    ndarray, shape (geometry.height, geometry.width, 3), uint8
        :data:`CUT_INTERPOLATION` (or :data:`DOWNSCALE_CUT_INTERPOLATION`) warp; pixels
        outside the frame repeat its border.
    """
    return warp_to_patch(frame, geometry.image_to_patch(to_canonical), geometry, downscale)


CUT_INTERPOLATION = 4
"""How patches are cut from frames (module docstring, Resampling): ``cv2.INTER_LANCZOS4``
(the value, so that importing this module does not load OpenCV)."""
DOWNSCALE_CUT_INTERPOLATION = 2
"""How a patch coarser than its frame is cut: ``cv2.INTER_CUBIC``. Measured on an upscaled
720p corpus of 6 GRID clips (``benchmarks/bench_hd.py``'s speaker, faces at 117 image pixels
per unit cut to 80): the cut 5.0 → 1.0 ms a frame; rendered sharpness against the source
frames shown (``benchmarks.measuring.source_sharpness``, 2 held-out and 2 corpus sentences)
1.10, 1.03, 1.08, 0.97 with Lanczos and 1.16, 1.04, 1.12, 1.04 with it; the stored patches'
own mouth Laplacian variance 9 % lower (an area pre-scale before the warp cost 46 % of it, and
up to 0.05 of the rendered ratios). Patches at or above their frame's resolution (GRID, the
demo) are cut with Lanczos as before. The choice is made once per recording
(:func:`recording_downscale`): at the switch the two differ by 0.3 grey levels on average and
the bicubic cut has 6-8 % less of the mouth's Laplacian variance (a GRID mouth at 0.995 and
1.005 times its size), which a face whose size hovers at the patch's resolution would show as
a shimmer if frames switched one by one."""


def is_downscale(image_to_patch: np.ndarray) -> np.ndarray:
    """Whether each image → patch matrix, shape (..., 2, 3), makes the patch coarser than the
    frame (its linear part shrinks areas)."""
    linear = np.asarray(image_to_patch, dtype=np.float64)[..., :2, :2]
    return np.abs(np.linalg.det(linear)) < 1.0


def recording_downscale(image_to_patch: np.ndarray) -> bool:
    """One cut for a whole recording, from its frames' matrices (shape (n, 2, 3); frames
    without a face, NaN, left out): the downscaling cut when most of them shrink."""
    matrices = np.asarray(image_to_patch, dtype=np.float64).reshape(-1, 2, 3)
    matrices = matrices[np.isfinite(matrices).all(axis=(1, 2))]
    return bool(len(matrices)) and bool(np.mean(is_downscale(matrices)) > 0.5)


def warp_to_patch(frame: np.ndarray, image_to_patch: np.ndarray,
                  geometry: PatchGeometry = LOWER_FACE,
                  downscale: bool | None = None) -> np.ndarray:
    """:func:`warp_patch` given the image → patch matrix (``geometry.image_to_patch``):
    Lanczos, or bicubic when the patch is coarser than the frame (module docstring)."""
    import cv2

    if downscale is None:
        downscale = bool(is_downscale(image_to_patch))
    flags = DOWNSCALE_CUT_INTERPOLATION if downscale else CUT_INTERPOLATION
    return cv2.warpAffine(frame, image_to_patch, geometry.size, flags=flags,
                          borderMode=cv2.BORDER_REPLICATE)


def mask_polygon(canonical: np.ndarray, geometry: PatchGeometry = LOWER_FACE) -> np.ndarray:
    """The lower-face outline in canonical coordinates, shape (..., 15, 2).

    The jaw line 2–14 (cheek, chin, cheek), then back along a line just below the nose: from
    the cheek at 14 to below the left nostril (35), below the right nostril (31), to 2.
    """
    c = np.asarray(canonical, dtype=np.float64)
    top = c[..., 33, 1] + geometry.mask_top_margin
    below_nose = np.stack([np.stack([c[..., 35, 0], top], axis=-1),
                           np.stack([c[..., 31, 0], top], axis=-1)], axis=-2)
    return np.concatenate([c[..., list(JAW_LINE), :], below_nose], axis=-2)


_SUBPIXEL_BITS = 4  # OpenCV draws polygons from fixed-point vertices with this many fraction bits


def lower_face_mask(canonical: np.ndarray, geometry: PatchGeometry = LOWER_FACE) -> np.ndarray:
    """Feathered blend mask of the lower face in patch pixels.

    Parameters
    ----------
    canonical : ndarray, shape (68, 2)
        The frame's landmarks in the canonical frame (NaN → an all-zero mask).

    Returns
    -------
    ndarray, shape (geometry.height, geometry.width), uint8
        255 inside the polygon of :func:`mask_polygon`, eroded by one feather sigma and blurred
        with a Gaussian of that sigma.
    """
    return lower_face_masks(np.asarray(canonical)[None], geometry)[0]


def lower_face_masks(canonical: np.ndarray, geometry: PatchGeometry = LOWER_FACE) -> np.ndarray:
    """:func:`lower_face_mask` of every frame: ``(F, 68, 2)`` → ``(F, H, W)`` uint8."""
    import cv2

    polygons = apply_transform(geometry.canonical_to_patch, mask_polygon(canonical, geometry))
    known = np.isfinite(polygons).all(axis=(1, 2))
    vertices = np.zeros(polygons.shape, dtype=np.int32)
    vertices[known] = np.round(polygons[known] * (1 << _SUBPIXEL_BITS))
    sigma = geometry.mask_feather * geometry.pixels_per_unit
    radius = max(1, round(sigma))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    gaussian = cv2.getGaussianKernel(2 * int(np.ceil(3 * sigma)) + 1, sigma)
    masks = np.zeros((len(polygons), *geometry.shape), dtype=np.uint8)
    for i in np.flatnonzero(known):
        mask = masks[i]
        cv2.fillPoly(mask, [vertices[i]], 255, lineType=cv2.LINE_AA, shift=_SUBPIXEL_BITS)
        # sepFilter2D: the same Gaussian as cv2.GaussianBlur, ~4x faster on uint8 patches
        masks[i] = cv2.sepFilter2D(cv2.erode(mask, disc), -1, gaussian, gaussian,
                                   borderType=cv2.BORDER_CONSTANT)
    return masks
