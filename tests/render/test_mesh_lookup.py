"""The piecewise-affine maps are the same whichever way the triangles' coefficients are looked
up (8-bit labels and ``cv2.LUT`` below :data:`unitsel.render.mesh.LUT_LABELS` triangles, 32-bit
labels and ``numpy.take`` above), bit for bit."""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from unitsel.render import mesh


def _mesh(n_points: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    corners = np.array([[0, 0], [119, 0], [0, 89], [119, 89]], float)
    source = np.concatenate([corners, rng.uniform([5, 5], [115, 85], (n_points, 2))])
    destination = source + np.concatenate([np.zeros((4, 2)), rng.normal(0, 1.5, (n_points, 2))])
    return source, destination, Delaunay(source).simplices


def test_lookup_table_and_take_give_the_same_maps(monkeypatch):
    for n_points, degenerate in ((30, "skip"), (60, "least_squares"), (150, "skip")):
        source, destination, triangles = _mesh(n_points, n_points)
        fast = mesh.piecewise_affine_maps(source, destination, triangles, (90, 120),
                                          degenerate=degenerate)
        with monkeypatch.context() as patch:
            patch.setattr(mesh, "LUT_LABELS", 0)
            plain = mesh.piecewise_affine_maps(source, destination, triangles, (90, 120),
                                               degenerate=degenerate)
        if n_points == 150:  # more triangles than 8-bit labels: the 32-bit path by default
            assert len(triangles) + 1 > mesh.LUT_LABELS
        for a, b in zip(fast, plain, strict=True):
            assert a.dtype == np.float32 and a.shape == (90, 120)
            assert np.array_equal(a, b)
        moved = np.abs(fast[0] - np.arange(120)[None]).max()
        assert moved > 0.5  # the maps are not the identity


def test_a_squashed_triangle_does_not_sample_the_image_far_away():
    """Nearly closed lips squash their mesh triangles: with ``least_squares`` such a sliver's
    map follows its long side instead of magnifying 600-fold across it (pixels the rasteriser
    gives it on its edges sampled the photo far away: dark specks on the lips)."""
    source = np.array([[0.0, 0.0], [40.0, 0.0], [20.0, 30.0]])
    sliver = np.array([[0.0, 0.0], [40.0, 0.0], [20.0, 0.05]])
    maps, order = mesh.triangle_maps(source, sliver, np.array([[0, 1, 2]]),
                                     degenerate="least_squares")
    assert list(order) == [0]
    for x, y in ((20.0, 1.0), (20.0, -1.0), (10.0, 0.5), (39.0, 0.0)):
        sx, sy = maps[0] @ [x, y, 1.0]
        assert -1.0 <= sx <= 41.0 and -1.0 <= sy <= 31.0, (x, y, sx, sy)
    assert abs((maps[0] @ [10.0, 0.0, 1.0])[0] - 10.0) < 0.5  # along the long side
    well_shaped = source + np.array([0.0, 1.0])
    exact, _ = mesh.triangle_maps(source, well_shaped, np.array([[0, 1, 2]]),
                                  degenerate="least_squares")
    assert np.allclose(exact[0] @ [20.0, 31.0, 1.0], [20.0, 30.0])  # exact where not squashed
