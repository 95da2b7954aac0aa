"""The rendered mouth is as sharp as the recording's (issue 12, item 7): patches are cut at a
resolution chosen from the corpus's own face size and resampled with higher-order filters, and
the harness's mouth-sharpness figure (:func:`benchmarks.measuring.mouth_sharpness`, the
definition of ``shared/meters/sharpness.py``) stays at 0.8 or above on GRID and on a 720p
corpus. The 720p corpus is made here by upscaling GRID clips 2.5x (bicubic) and encoding them
as H.264: an upscaled clip has no more detail than the original, so it checks the mechanics
(resolution follows face size, the cap, the render's sharpness against its own recording),
not the look of a true 720p camera."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from unitsel.corpus import Corpus
from unitsel.media.video import iter_frames

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
GRID = DATA / "grid_s1"

if not GRID.is_dir():
    pytest.skip(f"GRID test data not found at {GRID} (see ../shared/data/README.md)",
                allow_module_level=True)

pytestmark = pytest.mark.data

HELD_OUT = "bbal8p"  # not in the small corpus
TARGET = 0.8
"""Rendered mouth sharpness relative to the recording's (issue 12)."""
UPSCALE = 2.5
"""GRID's 360x288 frames become 900x720."""
UPSCALED_CLIPS = ("bbaf3s", "lgbm4p", "pbwp6n", "srab1s")


def rendered_sharpness(corpus_path: Path, video: Path, alignment: Path, work: Path) -> float:
    """The harness's figure for one held-out sentence: rendered, encoded, re-detected."""
    from benchmarks.measuring import measure_reference, render_and_measure
    from unitsel import Synthesizer

    reference = measure_reference(video)
    with Corpus.open(corpus_path) as corpus:
        synthesizer = Synthesizer(corpus)
        try:
            result = synthesizer.synthesize(alignment=alignment)
            return render_and_measure(result, reference, work).metrics["mouth_sharpness"]
        finally:
            synthesizer.close()


def test_a_recordings_own_patches_pasted_back_keep_its_sharpness(small_grid_corpus):
    """Cut (Lanczos, at the corpus's resolution) and pasted back (bicubic): the mouth keeps
    its detail. Bilinear at 40 pixels per unit, as before, kept 0.61 of it."""
    from benchmarks import metrics
    from unitsel.render.composite import Compositor

    with Corpus.open(small_grid_corpus) as corpus:
        recording = corpus.recordings[0]
        frames = [rgb for _, rgb in iter_frames(recording.path)]
        rows = range(recording.first_row, recording.first_row + recording.n_frames)
        compositor = Compositor(corpus.geometry, colour_match=False)
        pasted = [compositor.composite(frame, corpus.transforms[row], corpus.patches[row],
                                       corpus.landmarks[row]).image
                  for frame, row in zip(frames, rows, strict=True)]
        points = np.asarray(corpus.image_landmarks[recording.first_row:
                                                   recording.first_row + recording.n_frames])
    ratio = (metrics.relative_sharpness(pasted, points)
             / metrics.relative_sharpness(frames, points))
    assert ratio > 0.95


def test_grid_render_is_as_sharp_as_the_recording(small_grid_corpus, tmp_path):
    sharpness = rendered_sharpness(small_grid_corpus, GRID / "video" / f"{HELD_OUT}.mpg",
                                   GRID / "align" / f"{HELD_OUT}.align", tmp_path)
    assert sharpness >= TARGET


def upscale(source: Path, out: Path) -> Path:
    from unitsel.media.encode import encode_video

    frames = (cv2.resize(rgb, None, fx=UPSCALE, fy=UPSCALE, interpolation=cv2.INTER_CUBIC)
              for _, rgb in iter_frames(source))
    encode_video(frames, out, 25.0)
    return out


@pytest.fixture(scope="module")
def upscaled(tmp_path_factory):
    """A corpus of :data:`UPSCALED_CLIPS` upscaled to 900x720, and an upscaled held-out
    sentence (video, alignment)."""
    from corpus_tools.build import RecordingJob, build_corpus

    root = tmp_path_factory.mktemp("hd")
    jobs = [RecordingJob(upscale(GRID / "video" / f"{n}.mpg", root / f"{n}.mp4"),
                         GRID / "align" / f"{n}.align") for n in UPSCALED_CLIPS]
    result = build_corpus(jobs, "en", root / "CORPUS", show_progress=False)
    assert result.ok and result.recordings == len(UPSCALED_CLIPS)
    held = upscale(GRID / "video" / f"{HELD_OUT}.mpg", root / f"{HELD_OUT}.mp4")
    return root / "CORPUS", held, GRID / "align" / f"{HELD_OUT}.align"


def test_patch_resolution_follows_the_face_size_up_to_the_cap(upscaled, small_grid_corpus):
    from unitsel.face.canonical import MAX_PIXELS_PER_UNIT, pixels_per_unit_for

    corpus_path, _, _ = upscaled
    with Corpus.open(small_grid_corpus) as grid, Corpus.open(corpus_path) as hd:
        small = grid.patch_geometry["inter_ocular_pixels"]
        large = hd.patch_geometry["inter_ocular_pixels"]
        assert large == pytest.approx(UPSCALE * small, rel=0.05)
        assert grid.geometry.pixels_per_unit == pixels_per_unit_for(small) < MAX_PIXELS_PER_UNIT
        assert hd.geometry.pixels_per_unit == MAX_PIXELS_PER_UNIT
        assert hd.patch_shape == hd.geometry.shape and hd.patches.shape[1:3] == hd.patch_shape


def test_720p_render_is_as_sharp_as_the_recording(upscaled, tmp_path):
    corpus_path, video, alignment = upscaled
    assert rendered_sharpness(corpus_path, video, alignment, tmp_path) >= TARGET


def test_resampling_compensation_keeps_flat_areas_and_is_off_at_zero():
    from unitsel.render.composite import SHARPEN_AMOUNT, sharpening_kernel

    kernel = sharpening_kernel(SHARPEN_AMOUNT)
    assert kernel.shape == (5, 5) and kernel.sum() == pytest.approx(1.0, abs=1e-6)
    assert kernel[2, 2] > 1 and (np.delete(kernel.ravel(), 12) < 0).all()
    identity = np.zeros((5, 5), np.float32)
    identity[2, 2] = 1
    np.testing.assert_allclose(sharpening_kernel(0.0), identity)


def test_grid_render_keeps_the_detail_of_its_source_frames(small_grid_corpus, tmp_path):
    """Against the corpus frames each output frame shows (the same mouth content,
    :func:`benchmarks.measuring.source_sharpness`): the resampling compensation gives back what
    the cut, the warp and the join morph take."""
    from benchmarks.measuring import measure_reference, render_and_measure
    from unitsel import Synthesizer
    from unitsel.render.composite import Compositor

    reference = measure_reference(GRID / "video" / f"{HELD_OUT}.mpg")
    figures = {}
    with Corpus.open(small_grid_corpus) as corpus:
        synthesizer = Synthesizer(corpus)
        try:
            result = synthesizer.synthesize(alignment=GRID / "align" / f"{HELD_OUT}.align")
            figures["compensated"] = render_and_measure(
                result, reference, tmp_path).metrics["source_sharpness"]
            synthesizer.compositor = Compositor(corpus.geometry, sharpen=0.0)
            figures["plain"] = render_and_measure(
                synthesizer.render(result.utterance, result.selection), reference,
                tmp_path).metrics["source_sharpness"]
        finally:
            synthesizer.close()
    assert figures["plain"] < figures["compensated"], figures
    assert 0.9 <= figures["compensated"] <= 1.25, figures
