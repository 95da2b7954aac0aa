"""Composite: a canonical lower-face patch into a background frame (DESIGN.md §5.4).

Pose
    A patch lives in the canonical, pose-normalised frame; the background frame's image →
    canonical similarity ``T`` gives the patch → image map ``inverse(canonical_to_patch ∘ T)``
    (:meth:`unitsel.face.canonical.PatchGeometry.patch_to_image`). Only the patch's footprint (the
    bounding box of its corners in the frame) is warped and blended, so the cost does not grow
    with the frame size. The patch is resampled bicubically (it has been resampled once already,
    when the corpus cut it with Lanczos at a little above the source's resolution,
    :mod:`unitsel.face.canonical`; bilinear twice visibly softened the lips), the mask
    bilinearly.

Shape maps
    A patch whose pixels show another shape than the one the frame should show (a corpus's
    measured mouth beside its normalised one, ``unitsel.corpus.schema``) comes with the mesh
    warp's maps between the two (``unitsel.render.morph.MorphMesh.warp_maps``); they are
    carried through the patch → image transform (bilinearly: the maps are piecewise affine)
    and the patch is sampled once, bicubically, through both, so the mouth moves to its
    normalised shape without a second resampling. The mask is drawn for the shape shown; the
    colour statistics are taken on the patch as it is (the shapes differ by a pixel or less).

Resampling compensation
    Two resamplings (the corpus's Lanczos cut, this bicubic warp; a third, the mesh warp, at a
    join) each take a little of the finest detail. The warped patch gets it back with a mild
    unsharp mask, ``fg + a (fg - G_s * fg)`` with ``a`` = :data:`SHARPEN_AMOUNT` and ``G_s`` a
    Gaussian of :data:`SHARPEN_SIGMA` image pixels (the scale the warps soften). ``a`` was
    calibrated on *corpus* recordings resynthesised from their own clips (no joins), where the
    output should be exactly as sharp as its source frames: Laplacian variance in the mouth
    box over the source frame's, median over frames (``benchmarks.measuring.source_sharpness``),
    on three GRID recordings of a fold corpus: 0.88 at ``a = 0``, 0.94 at 0.1, 1.02 at 0.2 (with
    a full Gaussian), 1.02 with the 5x5 kernel used here at 0.17. The held-out figures it gives
    are in README's results.

Mask
    The feathered lower-face mask of :func:`unitsel.face.canonical.lower_face_mask`, bounded by a
    jaw line made from both faces (:func:`composite_shape`): along the chin (landmarks 6–10) the
    lower of the patch's and the background's points, so that where the background's jaw is
    lower than the patch's its chin is covered too (a closed mouth pasted on an open one shows
    no second chin); along the cheeks (2–5, 11–14) the point nearer the face's middle, moved
    :data:`CHEEK_INSET` further in, so the mask never reaches past either face's outline
    (the backdrop beside one speaker's cheek must not show on the other's); the line below the
    nose is the background's.

Colour and brightness
    Matched to the background in a ring just outside the mask (pixels within
    :data:`RING_WIDTH` canonical units of it): per channel, the patch is mapped by
    ``(x - mean_p) * gain + mean_b`` with ``gain = std_b / std_p`` (limited to
    :data:`GAIN_LIMITS`), where the statistics leave out the fifth of the ring pixels that
    differ most between patch and background (a different collar or a strand of hair is
    content, not lighting).

Blending
    ``"feather"``: ``out = background (1 - a) + patch a`` with ``a`` the warped mask.
    ``"poisson"``: :func:`cv2.seamlessClone` (normal clone) inside the mask thresholded at one
    half; where the mask's box would leave the frame, that frame falls back to feathering.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from unitsel.face.canonical import LOWER_FACE, PatchGeometry, lower_face_mask

BLENDS = ("feather", "poisson")
RING_WIDTH = 0.15
"""Width of the colour-matching ring outside the mask (canonical units)."""
GAIN_LIMITS = (0.75, 1.33)
RING_OUTLIERS = 0.2
"""Share of the ring pixels (largest patch/background difference) left out of the statistics."""
SHARPEN_AMOUNT = 0.17
"""Gain ``a`` of the resampling compensation (module docstring; 0 turns it off)."""
SHARPEN_SIGMA = 1.0
"""Scale of the resampling compensation's blur, in image pixels."""
MIN_RING_PIXELS = 30
CHEEK_INSET = 0.1
"""How far (canonical units) the mask's cheek edge stays inside the narrower face."""
CHIN_POINTS = tuple(range(6, 11))
CHEEK_POINTS = (2, 3, 4, 5, 11, 12, 13, 14)
NOSE_POINTS = (31, 33, 35)


def composite_shape(patch_landmarks: np.ndarray,
                    background_landmarks: np.ndarray | None = None) -> np.ndarray:
    """The 68 canonical points whose jaw line and nose bound the composite mask (module
    docstring): chin the lower of the two, cheeks the inner one moved :data:`CHEEK_INSET` in."""
    shape = np.array(patch_landmarks, dtype=np.float64, copy=True)
    if background_landmarks is not None:
        other = np.asarray(background_landmarks, dtype=np.float64)
        chin, cheeks, nose = list(CHIN_POINTS), list(CHEEK_POINTS), list(NOSE_POINTS)
        shape[chin, 1] = np.maximum(shape[chin, 1], other[chin, 1])
        inner = np.abs(other[cheeks, 0]) < np.abs(shape[cheeks, 0])
        shape[cheeks] = np.where(inner[:, None], other[cheeks], shape[cheeks])
        shape[nose] = other[nose]
    cheeks = list(CHEEK_POINTS)
    x = shape[cheeks, 0]
    shape[cheeks, 0] = np.sign(x) * np.maximum(np.abs(x) - CHEEK_INSET, 0.0)
    return shape


@dataclass(frozen=True)
class CompositeLayers:
    """What one composite did, for inspection and tests.

    Attributes
    ----------
    image : ndarray, shape (H, W, 3), uint8
        The composited frame.
    alpha : ndarray, shape (h, w), float32
        The blend weight of the patch inside ``box``.
    box : tuple of int
        ``(x0, y0, x1, y1)``: the footprint in the frame (``alpha`` covers ``[y0:y1, x0:x1]``).
    gain, offset : ndarray, shape (3,)
        The colour correction applied to the patch (1 and 0 when none).
    """

    image: np.ndarray
    alpha: np.ndarray
    box: tuple[int, int, int, int]
    gain: np.ndarray
    offset: np.ndarray

    def alpha_full(self) -> np.ndarray:
        """The blend weight over the whole frame, shape (H, W), float32."""
        full = np.zeros(self.image.shape[:2], dtype=np.float32)
        x0, y0, x1, y1 = self.box
        full[y0:y1, x0:x1] = self.alpha
        return full


def sharpening_kernel(amount: float, sigma: float = SHARPEN_SIGMA) -> np.ndarray:
    """The resampling compensation ``(1 + a) δ - a G_s`` as one 5x5 kernel (float32; the
    Gaussian cut at ±2 pixels and renormalised; module docstring)."""
    gauss = cv2.getGaussianKernel(5, sigma).astype(np.float64)
    blur = gauss @ gauss.T
    kernel = -amount * blur / blur.sum()
    kernel[2, 2] += 1.0 + amount
    return kernel.astype(np.float32)


class Compositor:
    """Paste canonical patches into background frames (module docstring).

    Parameters
    ----------
    geometry : PatchGeometry
    blend : {"feather", "poisson"}
    colour_match : bool
        Match colour and brightness in the ring around the mask.
    sharpen : float
        Gain of the resampling compensation (module docstring; 0: none).
    """

    def __init__(self, geometry: PatchGeometry = LOWER_FACE, blend: str = "feather",
                 colour_match: bool = True, sharpen: float = SHARPEN_AMOUNT):
        if blend not in BLENDS:
            raise ValueError(f"blend={blend!r}: use one of {', '.join(BLENDS)}")
        if not sharpen >= 0:
            raise ValueError(f"sharpen must be 0 or more, got {sharpen!r}")
        self.sharpen = float(sharpen)
        self._sharpen_kernel = sharpening_kernel(self.sharpen)
        self.geometry = geometry
        self.blend = blend
        self.colour_match = colour_match
        radius = max(1, round(RING_WIDTH * geometry.pixels_per_unit))
        self._ring_kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE,
                                                      (2 * radius + 1, 2 * radius + 1))
        w, h = geometry.size
        self._corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5],
                                  [w - 0.5, h - 0.5]])
        self._footprints: dict[bytes, tuple | None] = {}  # by pose: backgrounds repeat frames

    # --- colour ---

    def colour_correction(self, patch: np.ndarray, background_patch: np.ndarray,
                          mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-channel ``gain`` and ``offset`` that match ``patch`` to ``background_patch`` in
        the ring outside ``mask`` (module docstring); ``(1, 0)`` when the ring is too small."""
        gain, offset = np.ones(3), np.zeros(3)
        _, inside = cv2.threshold(mask, 0, 255, cv2.THRESH_BINARY)
        ring = cv2.subtract(cv2.dilate(inside, self._ring_kernel), inside)
        on_ring = ring > 0
        difference = cv2.absdiff(patch, background_patch).sum(axis=2, dtype=np.uint16)
        values = difference[on_ring]
        if len(values) < MIN_RING_PIXELS:
            return gain, offset
        cut = int((1.0 - RING_OUTLIERS) * (len(values) - 1))
        threshold = np.partition(values, cut)[cut]
        ring[difference > threshold] = 0
        if cv2.countNonZero(ring) < MIN_RING_PIXELS:
            ring[on_ring] = 255
        mean_p, std_p = (x.ravel() for x in cv2.meanStdDev(patch, mask=ring))
        mean_b, std_b = (x.ravel() for x in cv2.meanStdDev(background_patch, mask=ring))
        gain = np.clip(np.where(std_p > 1.0, std_b / np.maximum(std_p, 1.0), 1.0), *GAIN_LIMITS)
        return gain, mean_b - gain * mean_p

    # --- the composite ---

    def footprint(self, to_canonical: np.ndarray, width: int, height: int
                  ) -> tuple[np.ndarray, tuple[int, int, int, int]] | None:
        """Image → patch matrix and the patch's bounding box in a ``width`` x ``height`` frame
        (None when the patch lies wholly outside it)."""
        to_canonical = np.asarray(to_canonical, dtype=np.float64)
        key = to_canonical.tobytes() + bytes((width % 256, width // 256, height % 256,
                                              height // 256))
        if key in self._footprints:
            return self._footprints[key]
        if len(self._footprints) > 4096:
            self._footprints.clear()
        self._footprints[key] = placed = self._place(to_canonical, width, height)
        return placed

    def _place(self, to_canonical: np.ndarray, width: int, height: int):
        image_to_patch = self.geometry.image_to_patch(to_canonical)
        patch_to_image = self.geometry.patch_to_image(to_canonical)
        corners = self._corners @ patch_to_image[:, :2].T + patch_to_image[:, 2]
        x0 = max(0, int(np.floor(corners[:, 0].min())) - 1)
        y0 = max(0, int(np.floor(corners[:, 1].min())) - 1)
        x1 = min(width, int(np.ceil(corners[:, 0].max())) + 2)
        y1 = min(height, int(np.ceil(corners[:, 1].max())) + 2)
        if x1 <= x0 or y1 <= y0:
            return None
        local = image_to_patch.copy()
        local[:, 2] += image_to_patch[:, :2] @ np.array([x0, y0], dtype=np.float64)
        return local, (x0, y0, x1, y1)

    def mask(self, patch_landmarks: np.ndarray,
             background_landmarks: np.ndarray | None = None) -> np.ndarray:
        """The composite's feathered mask in patch pixels (module docstring), (h, w) uint8."""
        return lower_face_mask(composite_shape(patch_landmarks, background_landmarks),
                               self.geometry)

    def composite(self, image: np.ndarray, to_canonical: np.ndarray, patch: np.ndarray,
                  patch_landmarks: np.ndarray, background_patch: np.ndarray | None = None,
                  background_landmarks: np.ndarray | None = None,
                  shape_maps: tuple[np.ndarray, np.ndarray] | None = None) -> CompositeLayers:
        """Paste ``patch`` (canonical, showing the face ``patch_landmarks``) into the frame
        ``image`` whose pose is ``to_canonical``.

        Parameters
        ----------
        image : ndarray, shape (H, W, 3), uint8
            The background frame (not modified).
        to_canonical : ndarray, shape (2, 3)
            Its image → canonical similarity.
        patch : ndarray, shape (h, w, 3), uint8
        patch_landmarks : ndarray, shape (68, 2)
            Canonical landmarks of the face in ``patch``.
        background_patch : ndarray, shape (h, w, 3), uint8, optional
            The background frame cut into patch coordinates (for colour matching).
        background_landmarks : ndarray, shape (68, 2), optional
            The background frame's canonical landmarks (the mask follows both jaw lines).
        shape_maps : (map_x, map_y), optional
            When ``patch``'s pixels show another shape than ``patch_landmarks``: for every
            patch pixel of the shape shown, where to sample ``patch`` ((h, w) float32 each;
            module docstring).

        Returns
        -------
        CompositeLayers
        """
        height, width = image.shape[:2]
        out = np.array(image, dtype=np.uint8, copy=True)
        gain, offset = np.ones(3), np.zeros(3)
        placed = self.footprint(to_canonical, width, height)
        if placed is None:
            return CompositeLayers(out, np.zeros((0, 0), np.float32), (0, 0, 0, 0), gain, offset)
        local, (x0, y0, x1, y1) = placed
        mask = self.mask(patch_landmarks, background_landmarks)
        source = patch
        if self.colour_match and background_patch is not None:
            gain, offset = self.colour_correction(patch, background_patch, mask)
            lut = np.clip(np.arange(256)[:, None] * gain + offset + 0.5, 0, 255).astype(np.uint8)
            source = cv2.LUT(np.ascontiguousarray(patch), lut.reshape(256, 1, 3))
        size = (x1 - x0, y1 - y0)
        flags = cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP
        if shape_maps is None:
            fg = cv2.warpAffine(source, local, size, flags=flags,
                                borderMode=cv2.BORDER_REPLICATE)
        else:  # the shape maps seen through the pose: one bicubic sampling of the patch
            maps = cv2.merge([np.asarray(m, dtype=np.float32) for m in shape_maps])
            placed_maps = cv2.warpAffine(maps, local, size,
                                         flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                         borderMode=cv2.BORDER_REPLICATE)
            fg = cv2.remap(source, placed_maps, None, cv2.INTER_CUBIC,
                           borderMode=cv2.BORDER_REPLICATE)
        if self.sharpen > 0:
            fg = cv2.filter2D(fg, -1, self._sharpen_kernel, borderType=cv2.BORDER_REPLICATE)
        alpha8 = cv2.warpAffine(mask, local, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_CONSTANT,
                                borderValue=0)
        alpha = alpha8.astype(np.float32) * np.float32(1.0 / 255.0)
        region = out[y0:y1, x0:x1]
        if not (self.blend == "poisson" and self._poisson(out, fg, alpha8, x0, y0)):
            region[...] = cv2.blendLinear(fg, np.ascontiguousarray(region), alpha, 1.0 - alpha)
        return CompositeLayers(out, alpha, (x0, y0, x1, y1), gain, offset)

    @staticmethod
    def _poisson(out: np.ndarray, fg: np.ndarray, alpha8: np.ndarray, x0: int, y0: int) -> bool:
        """Seamless-clone ``fg`` into ``out`` at ``(x0, y0)``; False when it cannot."""
        binary = np.where(alpha8 >= 128, 255, 0).astype(np.uint8)
        binary[0, :] = binary[-1, :] = 0
        binary[:, 0] = binary[:, -1] = 0
        points = cv2.findNonZero(binary)
        if points is None:
            return False
        bx, by, bw, bh = cv2.boundingRect(points)
        height, width = out.shape[:2]
        left, top = x0 + bx, y0 + by
        if left < 1 or top < 1 or left + bw >= width - 1 or top + bh >= height - 1:
            return False
        centre = (left + bw // 2, top + bh // 2)
        try:
            out[...] = cv2.seamlessClone(fg, out, binary, centre, cv2.NORMAL_CLONE)
        except cv2.error:
            return False
        return True


__all__ = ["BLENDS", "CHEEK_INSET", "GAIN_LIMITS", "RING_WIDTH", "SHARPEN_AMOUNT", "SHARPEN_SIGMA",
           "CompositeLayers", "Compositor", "composite_shape", "sharpening_kernel"]
