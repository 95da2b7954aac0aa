"""One output frame of a unit-selection synthesis, rendered on demand (DESIGN.md §5).

:func:`unitsel.render.timewarp.time_warp` says which corpus frames, and with what weights, make
output frame ``k``; one frame is used as it is, several (a join) are morphed to their weighted
in-between shape and cross-dissolved (:func:`unitsel.render.morph.morph_layers`); the patch is
composited onto the background frame (:mod:`unitsel.render.background`,
:mod:`unitsel.render.composite`). Nothing but the per-frame plan (a few numbers a frame) is held
in memory.

Shapes shown (mouth normalisation, DESIGN.md §4)
    By default (:data:`NORMALISED_SHAPES` false) a frame shows its rows' *measured* landmarks
    (``Corpus.raw_landmarks``, blended at a join), the shape its patch pixels have: the
    selection ran on the normalised values, the picture is the recordings' own. With
    ``normalised_shapes=True`` it shows the *normalised* landmarks plus the background
    recording's own mouth offset (:attr:`BackgroundTrack.mouth_offset`), so the mouth sits where
    the background face's mouth sat and clips of every recording agree with it: at a join the
    morph warps each layer from its measured shape to the in-between shape shown; a single
    frame whose shapes differ by more than :data:`SHAPE_TOLERANCE` passes the mesh warp's maps
    to the compositor, which folds them into the patch → image resampling it does anyway (a
    clip of the background's own recording is not warped at all).
"""

from __future__ import annotations

import numpy as np

from unitsel.render.background import BackgroundTrack
from unitsel.render.composite import CompositeLayers, Compositor
from unitsel.render.morph import MorphMesh, blend_shapes, morph_layers
from unitsel.render.timewarp import TimeWarp

SHAPE_TOLERANCE = 1e-4
"""Canonical units (0.004 patch pixels at 40 px per unit) below which a frame's measured and
shown shapes count as the same (no shape warp)."""


NORMALISED_SHAPES = False
"""Show the normalised shapes (module docstring). Off, measured: on 13 held-out GRID sentences
re-measured by an independent dlib meter, rendering the same selections with the normalised
shapes lowered r(height) by 0.014 ± 0.007 and r(width) by 0.030 ± 0.019, and one test sentence's
join became faster than the recordings' own 95th percentile (1.1 of it against 0.91): moving
the mouth by its offset but not the jaw and nose around it seems to mislead the re-detection.
To be understood before it is turned on."""


class FrameRenderer:
    """Renders output frame ``k`` of one synthesis (module docstring).

    Parameters
    ----------
    corpus : unitsel.corpus.Corpus
        Where the patches and their landmarks come from.
    warp : TimeWarp
        Which corpus frames (rows) make each output frame, with their weights.
    background : BackgroundTrack
        The frames the patches are composited onto.
    mesh : MorphMesh
        The join morph's mesh.
    compositor : Compositor
        Blends a patch into a background frame.
    normalised_shapes : bool
        Show the mouth-normalised shapes (module docstring).
    """

    def __init__(self, corpus, warp: TimeWarp, background: BackgroundTrack, mesh: MorphMesh,
                 compositor: Compositor, normalised_shapes: bool = NORMALISED_SHAPES):
        self.corpus = corpus
        self.warp = warp
        self.background = background
        self.mesh = mesh
        self.compositor = compositor
        self.normalised_shapes = normalised_shapes
        self._shapes = corpus.landmarks if normalised_shapes else corpus.raw_landmarks
        offset = getattr(background, "mouth_offset", None)
        self._display = np.zeros((68, 2))
        if offset is not None and normalised_shapes:
            self._display[48:68] = np.asarray(offset, dtype=np.float64)

    def _rows(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        used = self.warp.rows[k] >= 0
        return self.warp.rows[k][used], self.warp.weights[k][used]

    def shape(self, k: int) -> np.ndarray:
        """(68, 2): the canonical shape output frame ``k`` shows (module docstring)."""
        rows, weights = self._rows(k)
        shapes = np.asarray(self._shapes[rows], dtype=np.float64)
        shape = shapes[0] if len(rows) == 1 else blend_shapes(shapes, weights)
        return shape + self._display

    def patch(self, k: int) -> tuple[np.ndarray, np.ndarray,
                                     tuple[np.ndarray, np.ndarray] | None]:
        """The canonical patch output frame ``k`` uses (morphed at joins), the shape it shows,
        and the shape maps the compositor still has to apply (None when there are none)."""
        rows, weights = self._rows(k)
        corpus = self.corpus
        shown = np.asarray(self._shapes[rows], dtype=np.float64) + self._display
        measured = np.asarray(corpus.raw_landmarks[rows], dtype=np.float64)
        if len(rows) == 1:
            if np.abs(shown[0] - measured[0]).max() <= SHAPE_TOLERANCE:
                return corpus.patches[rows[0]], shown[0], None
            return (corpus.patches[rows[0]], shown[0],
                    self.mesh.warp_maps(measured[0], shown[0]))
        patch, shape = morph_layers(self.mesh, corpus.patches[rows], shown, weights,
                                    sources=measured)
        return patch, shape, None

    def layers(self, k: int) -> CompositeLayers:
        """Output frame ``k`` with its blend weights."""
        patch, shape, maps = self.patch(k)
        bg = self.background.frame(k)
        return self.compositor.composite(bg.image, bg.to_canonical, patch, shape, bg.patch,
                                         bg.landmarks, shape_maps=maps)

    def frame(self, k: int) -> np.ndarray:
        """Output frame ``k`` (RGB, uint8)."""
        return self.layers(k).image


__all__ = ["NORMALISED_SHAPES", "SHAPE_TOLERANCE", "FrameRenderer"]
