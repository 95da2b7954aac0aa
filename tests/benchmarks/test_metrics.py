"""The benchmark's metric functions on hand-made inputs (benchmarks/metrics.py, DESIGN.md §8)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

from benchmarks import metrics  # noqa: E402


@pytest.fixture
def track() -> np.ndarray:
    t = np.arange(50) / 25.0
    return 0.2 + 0.1 * np.sin(2 * np.pi * 1.3 * t) + 0.03 * np.cos(2 * np.pi * 3.1 * t)


@pytest.fixture
def mouth(track) -> np.ndarray:
    rng = np.random.default_rng(3)
    base = rng.normal(0.0, 0.3, (20, 2))
    return base[None] + track[:, None, None] * np.array([0.2, 1.0])[None, None]


def test_identical_tracks_are_perfect(track, mouth):
    assert metrics.rmse(track, track) == 0.0
    assert metrics.pearson(track, track) == pytest.approx(1.0)
    assert metrics.dtw_cost(track, track) == 0.0
    assert metrics.lmd(mouth, mouth) == 0.0
    assert metrics.lmd(mouth, mouth, centred=True) == 0.0


def test_a_constant_offset_gives_its_size(track, mouth):
    assert metrics.rmse(track + 0.05, track) == pytest.approx(0.05)
    assert metrics.pearson(track + 0.05, track) == pytest.approx(1.0)  # r ignores offsets
    assert metrics.pearson(3.0 * track, track) == pytest.approx(1.0)  # ... and scale
    assert metrics.pearson(-track, track) == pytest.approx(-1.0)
    # landmarks moved by (0.3, 0.4): every point is 0.5 away; centring removes the offset
    assert metrics.lmd(mouth + np.array([0.3, 0.4]), mouth) == pytest.approx(0.5)
    assert metrics.lmd(mouth + np.array([0.3, 0.4]), mouth, centred=True) == pytest.approx(0.0)
    # flat tracks 0.3 apart: every warping path pays 0.3 per step
    assert metrics.dtw_cost(np.zeros(10), np.full(12, 0.3)) == pytest.approx(0.3)


def test_rmse_of_a_known_difference():
    a = np.array([0.0, 0.0, 0.0, 0.0])
    b = np.array([1.0, -1.0, 1.0, -1.0])
    assert metrics.rmse(a, b) == pytest.approx(1.0)
    assert metrics.rmse(np.zeros((3, 2)), np.full((3, 2), 2.0)) == pytest.approx(2.0)


def test_dtw_absorbs_a_delay_that_rmse_and_correlation_punish(track):
    delayed = np.r_[np.full(3, track[0]), track]  # three frames late (first frame held)
    assert metrics.rmse(delayed[:len(track)], track) > 0.02
    assert metrics.pearson(delayed[:len(track)], track) < 0.95
    assert metrics.dtw_cost(delayed, track) == 0.0
    # and it works on several values per frame, of different lengths
    two = np.stack([track, 2 * track], axis=1)
    assert metrics.dtw_cost(two[:-5], two) < 0.02
    assert metrics.dtw_cost(np.zeros((8, 2)), np.tile([0.3, 0.4], (9, 1))) == pytest.approx(0.5)


def test_dtw_cost_is_per_step_not_growing_with_length():
    short = metrics.dtw_cost(np.zeros(10), np.ones(10))
    long = metrics.dtw_cost(np.zeros(100), np.ones(100))
    assert short == pytest.approx(1.0) and long == pytest.approx(1.0)


def test_lost_frames_are_left_out(track, mouth):
    a, b = track.copy(), track + 0.1
    a[[3, 7]] = np.nan
    assert metrics.rmse(a, b) == pytest.approx(0.1)
    assert metrics.pearson(a, b) == pytest.approx(1.0)
    flat = np.zeros(10)
    flat[[2, 5]] = np.nan
    assert metrics.dtw_cost(flat, np.full(10, 0.1)) == pytest.approx(0.1)
    m = mouth.copy()
    m[5, 2, 0] = np.nan
    assert metrics.lmd(m, mouth + np.array([0.0, 0.2])) == pytest.approx(0.2)
    assert math.isnan(metrics.rmse(np.full(4, np.nan), np.zeros(4)))
    assert math.isnan(metrics.dtw_cost(np.full(4, np.nan), np.zeros(4)))


def test_correlation_is_undefined_for_a_flat_track(track):
    assert math.isnan(metrics.pearson(np.full_like(track, 0.2), track))
    assert math.isnan(metrics.pearson(track[:1], track[:1]))


def test_mismatched_shapes_are_refused(track, mouth):
    with pytest.raises(ValueError, match="common length"):
        metrics.rmse(track, track[:-1])
    with pytest.raises(ValueError, match="F, P, 2"):
        metrics.lmd(mouth, mouth[:-1])
    cut = metrics.common_length(track, track[:-4], mouth)
    assert [len(x) for x in cut] == [46, 46, 46]


def test_join_speed_ratio_against_the_recordings_percentile():
    reference = np.r_[np.nan, np.linspace(0.0, 0.1, 101)]  # 95th percentile = 0.095
    speeds = np.array([np.nan, 0.01, 0.19, 0.02, 0.0475, 0.01])
    ratios = metrics.join_speed_ratio(speeds, [2, 4, 0, 9], reference)
    np.testing.assert_allclose(ratios, [2.0, 0.5])  # frames 0 and 9 have no speed: skipped
    assert metrics.join_speed_ratio(speeds, [], reference).size == 0


def test_mouth_speeds_are_mean_point_displacements(mouth):
    still = np.repeat(mouth[:1], 6, axis=0)
    speeds = metrics.mouth_speeds(still)
    assert math.isnan(speeds[0]) and np.allclose(speeds[1:], 0.0)
    moving = still + np.array([0.03, 0.04]) * np.arange(6)[:, None, None]
    np.testing.assert_allclose(metrics.mouth_speeds(moving)[1:], 0.05)


def test_psnr_outside_the_mask():
    rng = np.random.default_rng(0)
    background = rng.integers(0, 256, (2, 30, 40, 3)).astype(np.uint8)
    mask = np.zeros((2, 30, 40), dtype=bool)
    mask[:, 10:20, 15:25] = True
    output = background.copy()
    output[mask] = 255 - output[mask]  # the mouth changed, nothing else
    assert metrics.psnr_outside_mask(output, background, mask) == math.inf
    off_by_one = output.astype(np.int16)
    off_by_one[~mask] = np.where(off_by_one[~mask] < 255, off_by_one[~mask] + 1,
                                 off_by_one[~mask] - 1)
    expected = 10 * math.log10(255.0**2 / 1.0)  # MSE 1 outside: 48.13 dB
    assert metrics.psnr_outside_mask(off_by_one, background, mask) == pytest.approx(expected)
    assert metrics.psnr(off_by_one[~mask], background[~mask]) == pytest.approx(expected)
    assert math.isnan(metrics.psnr_outside_mask(output, background, np.ones_like(mask)))
    with pytest.raises(ValueError):
        metrics.psnr_outside_mask(output[:1], background, mask)


def test_pixels_per_unit_of_a_similarity():
    angle, scale = 0.2, 1 / 45.0  # 45 pixels between the eyes
    m = np.array([[scale * math.cos(angle), -scale * math.sin(angle), 3.0],
                  [scale * math.sin(angle), scale * math.cos(angle), -1.0]])
    assert metrics.pixels_per_unit(m) == pytest.approx(45.0)
    assert metrics.pixels_per_unit(np.stack([m, m])).shape == (2,)


def test_summary_of_values_ignores_missing_ones():
    s = metrics.summary([1.0, 2.0, 3.0, math.nan, None])
    assert s == {"mean": 2.0, "std": 1.0, "median": 2.0, "min": 1.0, "max": 3.0, "n": 3}
    assert metrics.summary([])["n"] == 0 and math.isnan(metrics.summary([])["mean"])
    assert metrics.summary([4.0])["std"] == 0.0


def test_region_sharpness_is_mouth_over_eyes_laplacian_variance():
    import cv2

    rng = np.random.default_rng(5)
    image = np.full((200, 200, 3), 128, np.uint8)
    image[20:60, 20:180] = rng.integers(0, 256, (40, 160, 1), dtype=np.uint8)  # eyes
    image[120:170, 50:150] = rng.integers(0, 256, (50, 100, 1), dtype=np.uint8)  # mouth
    landmarks = np.zeros((68, 2))
    landmarks[36:48] = np.column_stack([np.linspace(30, 170, 12), np.linspace(30, 50, 12)])
    landmarks[48:68] = np.column_stack([np.linspace(60, 140, 20), np.linspace(130, 160, 20)])
    sharp = metrics.region_sharpness(image, landmarks)
    grey = cv2.Laplacian(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(float), cv2.CV_64F)
    expected = grey[125:164, 48:152].var() / grey[27:53, 9:191].var()
    assert sharp == pytest.approx(expected)
    blurred = image.copy()
    blurred[100:190] = cv2.GaussianBlur(image, (0, 0), 1.0)[100:190]
    soft = metrics.region_sharpness(blurred, landmarks)
    assert soft < 0.5 * sharp
    frames = [image, blurred, blurred, image, blurred, blurred]
    assert metrics.relative_sharpness(frames, np.stack([landmarks] * 6)) == pytest.approx(sharp)
    lost = np.full((68, 2), np.nan)
    assert np.isnan(metrics.region_sharpness(image, lost))
    assert np.isnan(metrics.relative_sharpness([image], lost[None]))
