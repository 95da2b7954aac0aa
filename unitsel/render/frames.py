"""One output frame of a unit-selection synthesis, rendered on demand (DESIGN.md §5).

:func:`unitsel.render.timewarp.time_warp` says which corpus frames, and with what weights, make
output frame ``k``; one frame is used as it is, several (a join) are morphed to their weighted
in-between shape and cross-dissolved (:func:`unitsel.render.morph.morph_layers`); the patch is
composited onto the background frame (:mod:`unitsel.render.background`,
:mod:`unitsel.render.composite`). Nothing but the per-frame plan (a few numbers a frame) is held
in memory.
"""

from __future__ import annotations

import numpy as np

from unitsel.render.background import BackgroundTrack
from unitsel.render.composite import CompositeLayers, Compositor
from unitsel.render.morph import MorphMesh, morph_layers
from unitsel.render.timewarp import TimeWarp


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
    """

    def __init__(self, corpus, warp: TimeWarp, background: BackgroundTrack, mesh: MorphMesh,
                 compositor: Compositor):
        self.corpus = corpus
        self.warp = warp
        self.background = background
        self.mesh = mesh
        self.compositor = compositor

    def patch(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The canonical patch output frame ``k`` shows (morphed at joins) and its landmarks."""
        rows = self.warp.rows[k]
        used = rows >= 0
        rows = rows[used]
        corpus = self.corpus
        if len(rows) == 1:
            return corpus.patches[rows[0]], corpus.landmarks[rows[0]]
        return morph_layers(self.mesh, corpus.patches[rows], corpus.landmarks[rows],
                            self.warp.weights[k][used])

    def layers(self, k: int) -> CompositeLayers:
        """Output frame ``k`` with its blend weights."""
        patch, shape = self.patch(k)
        bg = self.background.frame(k)
        return self.compositor.composite(bg.image, bg.to_canonical, patch, shape, bg.patch,
                                         bg.landmarks)

    def frame(self, k: int) -> np.ndarray:
        """Output frame ``k`` (RGB, uint8)."""
        return self.layers(k).image


__all__ = ["FrameRenderer"]
