"""The rendering stages on real GRID data: time-warp, join morph, background track, composite and
encode (unitsel.render.timewarp, .morph, .background, .composite, .encode; DESIGN.md §5)."""

from __future__ import annotations

import threading
import wave
from pathlib import Path

import av
import cv2
import numpy as np
import pytest

from unitsel.corpus import Corpus
from unitsel.errors import UnitselError
from unitsel.face.canonical import apply_transform, warp_patch
from unitsel.media.video import iter_frames

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
GRID = DATA / "grid_s1"

if not GRID.is_dir():
    pytest.skip(f"GRID test data not found at {GRID} (see README.md: Getting the test data)",
                allow_module_level=True)

HELD_OUT = "bgit5s"


@pytest.fixture(scope="module")
def corpus(small_grid_corpus):
    with Corpus.open(small_grid_corpus) as opened:
        yield opened


@pytest.fixture(scope="module")
def recording_frames(corpus):
    """RGB frames of the corpus's first recording."""
    return [rgb for _, rgb in iter_frames(corpus.recordings[0].path)]


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


# --- time-warp ---------------------------------------------------------------------------------


def test_frame_count_rounds_half_up_and_centres_are_mid_frame():
    from unitsel.corpus.clips import frame_centres, output_frame_count

    assert output_frame_count(3.0, 25) == 75
    assert output_frame_count(2.98, 25) == 75  # 74.5 frames: half up, as GRID's 75
    assert output_frame_count(0.0, 25) == 1
    assert output_frame_count(1.0, 30) == 30
    np.testing.assert_allclose(frame_centres(3, 25), [0.02, 0.06, 0.10])
    with pytest.raises(ValueError):
        output_frame_count(1.0, 0)


def test_a_recording_time_warped_onto_its_own_alignment_plays_its_frames(corpus):
    """One run, targets = the clips' own times: output frame k is recording frame k (the
    time-warp and the corpus builder use the same frame-centre rule)."""
    from unitsel.corpus.clips import ClipTimes, output_frame_count
    from unitsel.render.timewarp import time_warp

    for recording in corpus.recordings:
        ids = corpus.units_of(recording.id)
        units = corpus.units[ids]
        n = output_frame_count(units["end"][-1], recording.fps)
        warp = time_warp(units["start"], units["end"], ClipTimes.from_corpus(corpus, ids),
                         np.zeros(len(ids), dtype=int), n, recording.fps, morph_frames=2)
        assert warp.rows.shape[1] == 1 and not warp.morphed.any()
        last = int(units["first_frame"][-1] + units["n_frames"][-1] - 1)  # a frame after the
        expected = recording.first_row + np.minimum(np.arange(n), last)  # alignment: held
        np.testing.assert_array_equal(warp.rows[:, 0], expected)
        np.testing.assert_array_equal(warp.weights[:, 0], 1.0)


def clip_times(rows, lengths, starts, fps=25.0):
    """Clips aligned at ``starts`` (s) whose frames fill their interval exactly."""
    from unitsel.corpus.clips import ClipTimes

    starts = np.asarray(starts, dtype=float)
    lengths = np.asarray(lengths)
    return ClipTimes.of(rows, lengths, starts, starts + lengths / fps, starts + 0.5 / fps, fps)


def test_nearest_frame_stretches_and_squeezes():
    from unitsel.render.timewarp import time_warp

    # a 2-frame clip stretched over 4 frames, then a 4-frame clip squeezed into 2 frames
    clips = clip_times([100, 200], [2, 4], [1.0, 5.0])
    warp = time_warp([0.0, 0.16], [0.16, 0.24], clips, [0, 1], 6, 25, morph_frames=0)
    # stretched: source times 1.01, 1.03, 1.05, 1.07 -> frames centred at 1.02 and 1.06;
    # squeezed: source times 5.04, 5.12 -> of the frames centred at 5.02, 5.06, 5.10, 5.14 the
    # later of the two equally near
    np.testing.assert_array_equal(warp.rows[:, 0], [100, 100, 101, 101, 201, 203])
    np.testing.assert_array_equal(warp.join_frames, [4])
    # a clip whose alignment is shorter than a frame ("short" in the corpus) always shows it
    from unitsel.corpus.clips import ClipTimes

    short = ClipTimes.of([7], [1], [2.0], [2.01], [2.02], 25.0)
    warp = time_warp([0.0], [0.2], short, [0], 5, 25)
    np.testing.assert_array_equal(warp.rows[:, 0], 7)


def test_join_cross_fade_weights():
    from unitsel.render.timewarp import time_warp

    starts, ends = [0.0, 0.4, 0.8], [0.4, 0.8, 1.6]
    clips = clip_times([0, 100, 200], [10, 10, 20], [0.0, 3.0, 6.0])
    warp = time_warp(starts, ends, clips, [0, 1, 2], 40, 25, morph_frames=2)
    np.testing.assert_allclose(warp.weights.sum(axis=1), 1.0)
    assert list(warp.join_frames) == [10, 20]
    # the new run's weight over the four frames around the join at frame 10: 1/8, 3/8, 5/8, 7/8
    new = np.array([warp.weights[k][warp.runs[k] == 1].sum() for k in range(8, 12)])
    np.testing.assert_allclose(new, [0.125, 0.375, 0.625, 0.875])
    # outside the windows one clip, and the held edge frames inside them
    assert np.flatnonzero(warp.morphed).tolist() == [8, 9, 10, 11, 18, 19, 20, 21]
    k9 = dict(zip(warp.runs[9], warp.rows[9], strict=True))
    assert k9[0] == 9 and k9[1] == 100  # run 1 holds its first frame before its start
    k11 = dict(zip(warp.runs[11], warp.rows[11], strict=True))
    assert k11[0] == 9 and k11[1] == 101  # run 0 holds its last frame after its end
    hard = time_warp(starts, ends, clips, [0, 1, 2], 40, 25, morph_frames=0)
    assert hard.rows.shape[1] == 1 and not hard.morphed.any()


def test_short_runs_between_joins_still_sum_to_one():
    from unitsel.render.timewarp import time_warp

    starts = np.arange(8) * 0.04
    clips = clip_times(np.arange(8) * 10, np.ones(8, int), np.arange(8) * 1.0)
    warp = time_warp(starts, starts + 0.04, clips, np.arange(8), 8, 25, morph_frames=2)
    np.testing.assert_allclose(warp.weights.sum(axis=1), 1.0)
    assert (warp.weights >= 0).all() and warp.rows.shape[1] <= 4


def run_weights(warp, run: int) -> np.ndarray:
    return np.array([warp.weights[k][warp.runs[k] == run].sum() for k in range(warp.n_frames)])


def test_a_short_run_between_joins_shows_a_frame_unblended():
    from unitsel.render.timewarp import time_warp

    # a 2-frame closure between two long runs: the symmetric 2-frame windows of both joins
    # would overlap it entirely (peak weight 1/2); it keeps one frame at full weight
    starts, ends = [0.0, 0.4, 0.48], [0.4, 0.48, 1.2]
    clips = clip_times([0, 100, 200], [10, 2, 18], [0.0, 3.0, 6.0])
    warp = time_warp(starts, ends, clips, [0, 1, 2], 30, 25, morph_frames=2)
    np.testing.assert_allclose(warp.weights.sum(axis=1), 1.0)
    closure = run_weights(warp, 1)
    assert closure.max() == pytest.approx(1.0)
    assert (closure > 0).sum() >= 4  # still morphed into and out of, in its neighbours' frames


def test_join_windows_lean_into_the_softer_unit():
    from unitsel.render.timewarp import join_windows, time_warp

    before, after = join_windows(np.array([0.0, 10.0]), 30, 2, np.array([0.8]), np.array([0.2]))
    np.testing.assert_allclose([before[0], after[0]], [3.2, 0.8])  # 2m shared 0.8 : 0.2
    equal = join_windows(np.array([0.0, 10.0]), 30, 2, np.array([0.5]), np.array([0.5]))
    np.testing.assert_allclose(np.ravel(equal), [2.0, 2.0])
    starts, ends = [0.0, 0.4], [0.4, 1.2]
    clips = clip_times([0, 100], [10, 20], [0.0, 3.0])
    soft_then_hard = time_warp(starts, ends, clips, [0, 1], 30, 25, morph_frames=2,
                               hardness=np.array([0.1, 0.9]))
    symmetric = time_warp(starts, ends, clips, [0, 1], 30, 25, morph_frames=2)
    hard = run_weights(soft_then_hard, 1)
    assert (hard[10:] == 1.0).all()  # the hard unit's own frames are not dissolved
    assert run_weights(symmetric, 1)[10] < 1.0 and hard[7] > 0  # the morph moved ahead
    np.testing.assert_allclose(soft_then_hard.weights.sum(axis=1), 1.0)


def test_a_hard_unit_shorter_than_a_frame_is_shown():
    """espeak-ng's /b/ of "red ball": 29 ms between two 25 fps frame centres (0.98 and 1.02 s).
    It takes the frame centre nearest its middle from the vowel after it and shows its clip at
    full weight; a soft unit that short is left between the frames."""
    from unitsel.corpus.clips import visible_times
    from unitsel.render.timewarp import time_warp
    from unitsel.select.hardness import HARD_UNIT

    starts, ends = np.array([0.0, 0.878, 0.987, 1.016]), np.array([0.878, 0.987, 1.016, 1.4])
    hardness = np.array([0.1, 0.3, 0.9, 0.4])
    shown_starts, shown_ends = visible_times(starts, ends, 25, hardness >= HARD_UNIT)
    np.testing.assert_allclose(shown_starts, [0.0, 0.878, 0.987, 1.03])
    np.testing.assert_allclose(shown_ends[:-1], shown_starts[1:])
    clips = clip_times([0, 100, 200, 300], [22, 3, 1, 10], [0.0, 3.0, 6.0, 9.0])
    warp = time_warp(starts, ends, clips, [0, 1, 2, 3], 35, 25, morph_frames=2,
                     hardness=hardness)
    assert warp.units[25] == 2 and run_weights(warp, 2)[25] == pytest.approx(1.0)
    np.testing.assert_allclose(warp.weights.sum(axis=1), 1.0)
    unseen = time_warp(starts, ends, clips, [0, 1, 2, 3], 35, 25, morph_frames=2,
                       hardness=np.where(hardness > HARD_UNIT, 0.5, hardness))
    assert 2 not in unseen.units and run_weights(unseen, 2).max() < 1.0
    # a hard neighbour keeps its only frame centre: two short closures side by side
    pair = ([0.0, 0.99, 1.015, 1.05], [0.99, 1.015, 1.05, 1.4])
    soft_after = visible_times(*pair, 25, np.array([False, True, False, False]))
    np.testing.assert_allclose(soft_after[0], [0.0, 0.99, 1.03, 1.05])  # 1.02 is the nearer
    other_side = visible_times(*pair, 25, np.array([False, True, True, False]))
    np.testing.assert_allclose(other_side[0], [0.0, 0.97, 1.015, 1.05])  # 0.98 then
    boxed_in = visible_times(*pair, 25, np.array([True, True, True, False]))
    np.testing.assert_allclose(boxed_in[0], [0.0, 0.97, 1.015, 1.05])  # 0.98 was not unit 0's only
    boxed_in = visible_times([0.0, 0.97, 0.99, 1.015, 1.05], [0.97, 0.99, 1.015, 1.05, 1.4], 25,
                             np.array([False, True, True, True, False]))
    np.testing.assert_allclose(boxed_in[0], [0.0, 0.97, 0.99, 1.015, 1.05])  # both neighbours'



@pytest.mark.parametrize("fps", [25, 30, 24])
def test_visible_times_give_every_short_hard_unit_a_frame_the_frames_agree_with(fps):
    """On 10 ms grids (MFA, HTK), where boundaries fall on frame centres: a hard unit that
    holds no centre as units_of_frames assigns them gets one, from either side, and no hard
    unit loses its own; the first and the last unit too."""
    from unitsel.corpus.clips import frame_centres, units_of_frames, visible_times

    rng = np.random.default_rng(fps)
    gained = lost = 0
    for _ in range(400):
        bounds = np.r_[0, np.cumsum(rng.integers(2, 15, 10))] / 100
        starts, ends = bounds[:-1], bounds[1:]
        hard = rng.random(10) < 0.4
        times = frame_centres(int(np.floor(ends[-1] * fps + 0.5)), fps)
        before = units_of_frames(times, starts)
        shown_starts, shown_ends = visible_times(starts, ends, fps, hard)
        np.testing.assert_array_equal(shown_starts[1:], shown_ends[:-1])
        assert np.all(shown_ends > shown_starts)
        after = units_of_frames(times, shown_starts)
        for i in np.flatnonzero(hard):
            gained += i in after and i not in before
            lost += i in before and i not in after and i < 9  # the last holds frames past its end
    assert gained > 50 and lost == 0
    # a unit ending exactly on a frame centre does not hold it (the frame is the next unit's)
    centre = 3.5 / fps
    on_centre, _ = visible_times([0.0, centre - 0.03, centre], [centre - 0.03, centre, 1.0], fps,
                                   np.array([False, True, False]))
    assert 1 in units_of_frames(frame_centres(fps, fps), on_centre)
    # the first unit takes a frame from the one after it, the last from the one before
    first = visible_times([0.0, 0.015], [0.015, 1.0], fps, np.array([True, False]))
    assert 0 in units_of_frames(frame_centres(fps, fps), first[0])
    last_start = (np.floor(0.9 * fps) + 0.5) / fps + 0.005
    last = visible_times([0.0, last_start], [last_start, last_start + 0.02], fps,
                         np.array([False, True]))
    assert last[0][1] < last_start


# --- morph -------------------------------------------------------------------------------------


def test_mesh_warp_is_identity_for_the_same_shape(corpus):
    from unitsel.render.morph import MorphMesh

    mesh = MorphMesh.build(corpus.geometry)
    row = corpus.units[5]["row"]
    patch, shape = corpus.patches[row], corpus.raw_landmarks[row]
    np.testing.assert_array_equal(mesh.warp(patch, shape, shape), patch)


def test_mesh_warp_moves_landmarks_onto_the_target_shape(corpus):
    """Dots drawn at one frame's mouth and jaw points land on another frame's points."""
    from unitsel.render.morph import MESH_LANDMARKS, MorphMesh

    mesh = MorphMesh.build(corpus.geometry)
    lips = corpus.lips[:, 1]
    closed, open_ = int(np.nanargmin(lips)), int(np.nanargmax(lips))
    source, target = corpus.raw_landmarks[closed], corpus.raw_landmarks[open_]
    geometry = corpus.geometry
    to_pixels = geometry.canonical_to_patch
    src_px = apply_transform(to_pixels, source)
    dst_px = apply_transform(to_pixels, target)
    ys, xs = np.mgrid[0:geometry.height, 0:geometry.width]

    def moved(index: int, a: np.ndarray, b: np.ndarray) -> float:
        """Distance (patch pixels) between where a dot at ``a``'s point lands and ``b``'s."""
        dots = np.zeros(geometry.shape, dtype=np.uint8)
        centre_a = apply_transform(to_pixels, a)[index]
        cv2.circle(dots, tuple(round(float(v) * 4) for v in centre_a), 4, 255, -1,
                   lineType=cv2.LINE_AA, shift=2)
        warped = mesh.warp(dots, a, b).astype(np.float64)
        centre = np.array([(warped * xs).sum(), (warped * ys).sum()]) / warped.sum()
        return float(np.linalg.norm(centre - apply_transform(to_pixels, b)[index]))

    # outer lip, corners and jaw both ways; the inner lip from open to closed (a closed
    # mouth's inner lip points coincide, so a dot there belongs to both lips)
    errors = [moved(i, source, target) for i in (48, 51, 54, 57, 5, 8, 11)]
    errors += [moved(i, target, source) for i in (48, 51, 54, 57, 8)]
    inner = [moved(i, target, source) for i in (62, 66)]
    assert all(i in MESH_LANDMARKS for i in (5, 8, 11, 48, 51, 54, 57, 62, 66))
    scale = geometry.pixels_per_unit / 40.0  # tolerances in pixels of a 40 px/unit patch
    assert max(errors) < 1.0 * scale, errors
    assert max(inner) < 1.5 * scale, inner  # the closed mouth squeezes the dot against the lip
    assert np.linalg.norm(src_px[66] - dst_px[66]) > 4 * scale  # the shapes do differ


def test_morph_layers_blend_shape_and_images(corpus):
    from unitsel.render.morph import MorphMesh, morph_layers

    mesh = MorphMesh.build(corpus.geometry)
    rows = np.array([corpus.units[3]["row"], corpus.units[40]["row"]])
    patches, shapes = corpus.patches[rows], corpus.raw_landmarks[rows]
    patch, shape = morph_layers(mesh, patches, shapes, np.array([1.0, 0.0]))
    np.testing.assert_allclose(shape, shapes[0], atol=1e-6)
    assert np.abs(patch.astype(int) - patches[0]).max() <= 1
    patch, shape = morph_layers(mesh, patches, shapes, np.array([1.0, 1.0]))
    np.testing.assert_allclose(shape, shapes.astype(np.float64).mean(axis=0), atol=1e-6)
    # the in-between image lies between the two warped images
    a = mesh.warp(patches[0], shapes[0], shape).astype(int)
    b = mesh.warp(patches[1], shapes[1], shape).astype(int)
    assert (patch >= np.minimum(a, b) - 1).all() and (patch <= np.maximum(a, b) + 1).all()


# --- background --------------------------------------------------------------------------------


def test_join_dissolve_keeps_the_heavier_runs_detail(corpus):
    """The fine band of a join comes (almost) from the heavier run: the in-between patch has
    about its Laplacian variance, where a plain cross-dissolve averages detail away."""
    from unitsel.render.morph import MorphMesh, morph_layers

    mesh = MorphMesh.build(corpus.geometry)
    rows = np.array([corpus.units[3]["row"], corpus.units[40]["row"]])
    patches, shapes = corpus.patches[rows], corpus.landmarks[rows]
    weights = np.array([0.75, 0.25])
    patch, shape = morph_layers(mesh, patches, shapes, weights)
    a, b = (mesh.warp(patches[k], shapes[k], shape).astype(np.float32) for k in range(2))
    plain = weights[0] * a + weights[1] * b

    def detail(image):
        grey = cv2.cvtColor(np.asarray(image, dtype=np.float32), cv2.COLOR_RGB2GRAY)
        return float(cv2.Laplacian(grey, cv2.CV_32F).var())

    assert detail(patch) > 1.2 * detail(plain)
    assert detail(patch) > 0.8 * detail(a)
    # the coarse band is still the weighted blend
    coarse = np.abs(cv2.GaussianBlur(patch.astype(np.float32), (0, 0), 4.0)
                    - cv2.GaussianBlur(plain, (0, 0), 4.0))
    assert coarse.mean() < 1.0 and coarse.max() < 8.0


def test_ping_pong_plays_forward_and_back():
    from unitsel.render.background import ping_pong

    np.testing.assert_array_equal(ping_pong(np.arange(12), 25, 25, 4),
                                  [0, 1, 2, 3, 2, 1, 0, 1, 2, 3, 2, 1])
    np.testing.assert_array_equal(ping_pong(np.arange(5), 25, 25, 1), 0)
    # 50 fps output of a 25 fps stretch: every source frame twice (nearest centre)
    assert ping_pong(np.arange(6), 50, 25, 10).tolist() == [0, 0, 1, 1, 2, 2]


def test_video_frames_random_access_matches_sequential_decode(corpus, recording_frames,
                                                              monkeypatch):
    import unitsel.media.video as video

    monkeypatch.setattr(video, "CACHE_BYTES", 1)  # two blocks: seeks back every time
    path = corpus.recordings[0].path
    frames = video.VideoFrames(path, n_frames=len(recording_frames))
    order = [70, 3, 50, 20, 74, 0, 33, 16, 15, 60, 59, 58, 2]
    for index in order + list(range(len(recording_frames) - 1, -1, -9)):
        np.testing.assert_array_equal(frames.frame(index), recording_frames[index])
    assert not frames.frame(0).flags.writeable
    frames.close()


def test_default_background_is_a_closed_steady_stretch(corpus):
    from unitsel.render.background import choose_background_stretch, corpus_background, frame_scores

    stretch = choose_background_stretch(corpus, seconds=1.0)
    recording = corpus.recordings_by_id[stretch.recording]
    assert stretch.n_frames == 25
    rows = slice(recording.first_row + stretch.first_frame,
                 recording.first_row + stretch.first_frame + stretch.n_frames)
    table = corpus.frame_table[rows]
    assert not table["lost"].any() and not table["unreliable"].any()
    # mouth closer to closed than most of the corpus, and the lowest mean score of any window
    assert np.nanmedian(corpus.lips[rows, 1]) < np.nanmedian(corpus.lips[:, 1])
    opens = np.concatenate([frame_scores(corpus, r)[0] for r in corpus.recordings])
    speeds = np.concatenate([frame_scores(corpus, r)[1] for r in corpus.recordings])
    scale_o, scale_s = np.median(opens), np.median(speeds)
    for r in corpus.recordings:
        o, s, bad = frame_scores(corpus, r)
        score = np.where(bad, np.inf, o / scale_o + s / scale_s)
        means = np.convolve(score, np.ones(25) / 25, mode="valid")
        assert means.min() >= stretch.score - 1e-9
    track = corpus_background(corpus, fps=25, stretch=stretch)
    frames = [rgb for _, rgb in iter_frames(recording.path)]
    for k in (0, 24, 25, 30, 48, 49, 60):
        bg = track.frame(k)
        j = track.source_index(k)
        np.testing.assert_array_equal(bg.image, frames[stretch.first_frame + j])
        np.testing.assert_allclose(bg.to_canonical, corpus.transforms[rows][j], atol=1e-6)
    assert track.source_index(24) == 24 and track.source_index(25) == 23
    track.close()


def test_background_photo_without_a_face_is_an_error(tmp_path):
    from unitsel.render.background import file_background

    blank = tmp_path / "wall.png"
    cv2.imwrite(str(blank), np.full((288, 360, 3), 128, np.uint8))
    with pytest.raises(UnitselError, match="no face found"):
        file_background(blank, 25)
    with pytest.raises(UnitselError, match="no such background"):
        file_background(tmp_path / "missing.png", 25)
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(b"not a jpeg")
    with pytest.raises(UnitselError, match="not a readable image"):
        file_background(broken, 25)


def test_background_photo_is_tracked(tmp_path, recording_frames, corpus):
    from unitsel.render.background import file_background

    still = tmp_path / "still.png"
    cv2.imwrite(str(still), cv2.cvtColor(recording_frames[10], cv2.COLOR_RGB2BGR))
    track = file_background(still, 25)
    assert track.length == 1 and (track.width, track.height) == (360, 288)
    bg = track.frame(40)
    np.testing.assert_array_equal(bg.image, recording_frames[10])
    # the photo's pose: the tracker's landmarks of the same frame give the corpus's transform
    row = corpus.recordings[0].first_row + 10
    np.testing.assert_allclose(apply_transform(bg.to_canonical, corpus.image_landmarks[row]),
                               corpus.raw_landmarks[row], atol=0.05)


# --- composite ---------------------------------------------------------------------------------


def test_a_frames_own_patch_goes_back_where_it_came_from(corpus, recording_frames):
    """Pasting a frame's patch into the same frame with its pose changes almost nothing:
    the canonical → image placement inverts the corpus's image → canonical cut."""
    from unitsel.render.composite import Compositor

    compositor = Compositor(corpus.geometry)
    for k in (5, 30, 55):
        row = corpus.recordings[0].first_row + k
        frame = recording_frames[k]
        layers = compositor.composite(frame, corpus.transforms[row], corpus.patches[row],
                                      corpus.raw_landmarks[row], corpus.patches[row],
                                      corpus.raw_landmarks[row])
        inside = layers.alpha_full() > 0.5
        assert inside.sum() > 2000
        assert psnr(layers.image[inside], frame[inside]) > 33
        np.testing.assert_allclose(layers.gain, 1.0, atol=0.02)
        np.testing.assert_allclose(layers.offset, 0.0, atol=3.0)


def test_composite_leaves_everything_outside_the_mask_alone(corpus, recording_frames):
    from unitsel.render.composite import Compositor, composite_shape

    k, source = 40, int(corpus.units[60]["row"])
    row = corpus.recordings[0].first_row + k
    frame = recording_frames[k]
    for blend in ("feather", "poisson"):
        layers = Compositor(corpus.geometry, blend=blend).composite(
            frame, corpus.transforms[row], corpus.patches[source], corpus.raw_landmarks[source],
            corpus.patches[row], corpus.raw_landmarks[row])
        alpha = layers.alpha_full()
        outside = alpha == 0
        if blend == "feather":  # exactly the background
            assert psnr(layers.image[outside], frame[outside]) == float("inf")
        else:  # seamlessClone retouches its box by a grey level here and there
            assert psnr(layers.image[outside], frame[outside]) > 40
        x0, y0, x1, y1 = layers.box
        beyond = np.ones(alpha.shape, bool)
        beyond[y0:y1, x0:x1] = False
        np.testing.assert_array_equal(layers.image[beyond], frame[beyond])
        assert np.abs(layers.image.astype(int) - frame)[alpha > 0.9].mean() > 2
    # the mask's cheek edge stays inside the narrower face
    shape = composite_shape(corpus.raw_landmarks[source], corpus.raw_landmarks[row])
    for j in (2, 3, 4, 12, 13, 14):
        inner = min(abs(corpus.raw_landmarks[source][j, 0]), abs(corpus.raw_landmarks[row][j, 0]))
        assert abs(shape[j, 0]) <= inner - 0.1 + 1e-6
    assert shape[8, 1] == max(corpus.raw_landmarks[source][8, 1], corpus.raw_landmarks[row][8, 1])


def test_shape_maps_move_the_mouth_within_the_one_resampling(corpus, recording_frames):
    """A patch composited with the mesh maps from its measured shape to another shape (the
    mouth normalisation's way, unitsel.render.frames) shows a dot at the other shape's mouth
    corner in the frame, and the same picture as warping the patch first (two resamplings)."""
    from unitsel.face.canonical import invert_transform
    from unitsel.render.composite import Compositor
    from unitsel.render.morph import MorphMesh

    geometry = corpus.geometry
    mesh, compositor = MorphMesh.build(geometry), Compositor(geometry, colour_match=False)
    row = corpus.recordings[0].first_row + 30
    measured = corpus.raw_landmarks[row].astype(np.float64)
    shown = measured.copy()
    shown[48:68] += [0.08, -0.05]  # two to three frame pixels on GRID
    shown[48:68, 0] *= 1.06  # and a wider mouth
    transform = corpus.transforms[row].astype(np.float64)
    frame = np.zeros_like(recording_frames[30])
    to_pixels = geometry.canonical_to_patch
    dot = np.zeros((*geometry.shape, 3), np.uint8)
    corner = apply_transform(to_pixels, measured[54])
    cv2.circle(dot, tuple(round(float(v) * 4) for v in corner), 6, (255, 255, 255), -1,
               lineType=cv2.LINE_AA, shift=2)

    def centre(image: np.ndarray) -> np.ndarray:
        weight = image[..., 0].astype(np.float64)
        ys, xs = np.mgrid[0:image.shape[0], 0:image.shape[1]]
        return np.array([(weight * xs).sum(), (weight * ys).sum()]) / weight.sum()

    def where(points: np.ndarray) -> np.ndarray:  # canonical -> frame pixels
        return apply_transform(invert_transform(transform), points)

    maps = mesh.warp_maps(measured, shown)
    moved = compositor.composite(frame, transform, dot, shown, shape_maps=maps).image
    still = compositor.composite(frame, transform, dot, shown).image
    assert np.linalg.norm(centre(moved) - where(shown[54])) < 0.5  # half a frame pixel
    assert np.linalg.norm(centre(still) - where(shown[54])) > 2.0
    # the same picture as a patch warped first (two resamplings), on a real patch
    patch = corpus.patches[row]
    once = compositor.composite(recording_frames[30], transform, patch, shown, shape_maps=maps)
    twice = compositor.composite(recording_frames[30], transform,
                                 mesh.warp(patch, measured, shown), shown)
    plain = compositor.composite(recording_frames[30], transform, patch, shown)
    inside = once.alpha_full() > 0.5
    same, moved_away = (psnr(once.image[inside], other.image[inside]) for other in (twice, plain))
    print(f"PSNR once vs twice {same:.1f} dB, vs unwarped {moved_away:.1f} dB")
    assert same > 36 and moved_away < same - 6


def test_frame_renderer_shows_measured_or_normalised_shapes(corpus):
    """By default a frame shows its clip's measured shape (no shape warp); with
    normalised_shapes it shows the normalised shape in the background recording's mouth offset,
    with the shape maps for clips of other recordings and none for the background's own."""
    from unitsel.render.frames import FrameRenderer
    from unitsel.synthesizer import Synthesizer

    synth = Synthesizer(corpus)
    result = synth.synthesize(alignment=GRID / "align" / f"{HELD_OUT}.align", no_audio=True)
    warp, background = result.warp, result.background
    shown = FrameRenderer(corpus, warp, background, synth.mesh, synth.compositor,
                          normalised_shapes=True)
    offset = background.mouth_offset
    assert offset is not None and np.abs(offset).max() > 0.002
    background_recording = synth.background_stretch.recording
    kinds = set()
    for k in np.flatnonzero(~warp.morphed):
        row = warp.rows[k, 0]
        _, measured_shape, maps = result.renderer.patch(k)
        np.testing.assert_allclose(measured_shape, corpus.raw_landmarks[row], atol=1e-6)
        assert maps is None
        _, shape, maps = shown.patch(k)
        expected = corpus.landmarks[row].astype(np.float64)
        expected[48:68] += offset
        np.testing.assert_allclose(shape, expected, atol=1e-6)
        own = corpus.frame_table["recording"][row] == background_recording
        assert (maps is None) == bool(own)
        kinds.add(bool(own))
    assert False in kinds
    synth.close()


def test_colour_match_undoes_a_brightness_change(corpus):
    from unitsel.render.composite import Compositor

    compositor = Compositor(corpus.geometry)
    row = int(corpus.units[30]["row"])
    patch, shape = corpus.patches[row], corpus.raw_landmarks[row]
    darker = np.clip(patch.astype(np.float64) * 0.85 - 6, 0, 255).astype(np.uint8)
    gain, offset = compositor.colour_correction(darker, patch, compositor.mask(shape))
    restored = darker.astype(np.float64) * gain + offset
    inside = compositor.mask(shape) > 200
    assert np.abs(restored[inside] - patch[inside]).mean() < 3
    assert np.abs(darker.astype(int)[inside] - patch[inside]).mean() > 15


def test_composite_of_a_face_half_outside_the_frame(corpus, recording_frames):
    from unitsel.render.composite import Compositor

    row = corpus.recordings[0].first_row
    shifted = corpus.transforms[row].astype(np.float64).copy()
    frame = recording_frames[0]
    # move the face so that its lower half is below the frame's bottom edge
    shifted[1, 2] -= 150 * np.hypot(shifted[0, 0], shifted[1, 0])
    compositor = Compositor(corpus.geometry)
    layers = compositor.composite(frame, shifted, corpus.patches[row], corpus.raw_landmarks[row])
    assert layers.image.shape == frame.shape
    gone = corpus.transforms[row].astype(np.float64).copy()
    gone[0, 2] += 50.0  # far outside: nothing to paste
    layers = compositor.composite(frame, gone, corpus.patches[row], corpus.raw_landmarks[row])
    np.testing.assert_array_equal(layers.image, frame)


# --- encode ------------------------------------------------------------------------------------


def _decode(path: Path) -> tuple[int, float, float | None]:
    """(video frames, fps, audio seconds or None) of an mp4, decoded with PyAV."""
    with av.open(str(path)) as container:
        video = container.streams.video[0]
        fps = float(video.average_rate)
        frames = sum(1 for _ in container.decode(video))
    audio_seconds = None
    with av.open(str(path)) as container:
        if container.streams.audio:
            samples = rate = 0
            for frame in container.decode(container.streams.audio[0]):
                samples += frame.samples
                rate = frame.sample_rate
            audio_seconds = samples / rate
    return frames, fps, audio_seconds


def test_mp4_has_the_frames_rate_and_fitted_audio(tmp_path, recording_frames, corpus):
    from unitsel.media.audio import AudioTrack
    from unitsel.media.encode import encode_video

    audio = AudioTrack.from_file(corpus.recordings[0].path)
    assert 2.9 < audio.duration < 3.1 and audio.channels in (1, 2)
    out = tmp_path / "clip.mp4"
    stats = encode_video(iter(recording_frames[:50]), out, 25, audio)
    assert stats.frames == 50 and out.is_file()
    frames, fps, seconds = _decode(out)
    assert (frames, fps) == (50, 25.0)
    assert abs(seconds - 2.0) < 0.05  # cut to the video (AAC frames are 21 ms)
    short = AudioTrack.from_samples(np.sin(np.arange(8000) / 5.0) * 0.1, 16000)
    encode_video(iter(recording_frames[:30]), out, 30, short)  # 0.5 s of sound, 1 s of video
    frames, fps, seconds = _decode(out)
    assert (frames, fps) == (30, 30.0) and abs(seconds - 1.0) < 0.05
    encode_video(iter(recording_frames[:10]), out, 29.97)
    frames, fps, seconds = _decode(out)
    assert frames == 10 and abs(fps - 30000 / 1001) < 1e-6 and seconds is None
    decoded = [f for _, f in iter_frames(out)]
    assert psnr(decoded[5], recording_frames[5]) > 33  # CRF 20


def test_odd_sized_frames_are_cropped_to_even(tmp_path):
    from unitsel.media.encode import encode_video

    frames = (np.full((101, 77, 3), v, np.uint8) for v in (10, 200, 90))
    encode_video(frames, tmp_path / "odd.mp4", 25)
    with av.open(str(tmp_path / "odd.mp4")) as container:
        stream = container.streams.video[0]
        assert (stream.width, stream.height) == (76, 100)


def test_large_frames_get_the_fast_analysis_small_ones_keep_veryfast(tmp_path):
    """x264 writes its settings into the stream (an SEI): 720p gets FAST_ANALYSIS (diamond
    search, subme 1), GRID's 360x288 veryfast's own hexagon search and subme 2."""
    from unitsel.media.encode import encode_video

    rng = np.random.default_rng(5)
    settings = {}
    for width, height in ((1280, 720), (360, 288)):
        frames = (rng.integers(0, 255, (height, width, 3), dtype=np.uint8) for _ in range(3))
        out = tmp_path / f"{width}.mp4"
        encode_video(frames, out, 25)
        data = out.read_bytes()
        start = data.index(b"x264 - core")
        settings[width] = data[start:data.index(b"\0", start)].decode("ascii")
    assert " me=dia " in settings[1280] and " subme=1 " in settings[1280]
    assert " mbtree=1 " in settings[1280] and " rc_lookahead=10 " in settings[1280]
    assert " me=hex " in settings[360] and " subme=2 " in settings[360]


def test_frames_dir_has_pngs_and_wav(tmp_path, recording_frames, corpus):
    from unitsel.media.audio import AudioTrack
    from unitsel.media.encode import FRAME_PATTERN, write_frames

    folder = tmp_path / "frames"
    audio = AudioTrack.from_file(corpus.recordings[0].path)
    write_frames(iter(recording_frames[:12]), folder, 25, audio)
    names = sorted(p.name for p in folder.iterdir())
    assert names == sorted([FRAME_PATTERN.format(k) for k in range(12)] + ["audio.wav"])
    png = cv2.imread(str(folder / FRAME_PATTERN.format(3)))[..., ::-1]
    np.testing.assert_array_equal(png, recording_frames[3])
    with wave.open(str(folder / "audio.wav")) as w:
        assert abs(w.getnframes() / w.getframerate() - 12 / 25) < 1e-3
    write_frames(iter(recording_frames[:4]), folder, 25)  # a rerun replaces the old frames
    assert len(list(folder.iterdir())) == 4
    (folder / "notes.txt").write_text("mine")
    with pytest.raises(UnitselError, match="holds other files"):
        write_frames(iter(recording_frames[:4]), folder, 25)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_an_interrupted_encode_leaves_nothing_behind(tmp_path, recording_frames):
    from unitsel.media.encode import encode_video

    out = tmp_path / "out.mp4"
    encode_video(iter(recording_frames[:5]), out, 25)
    before = out.read_bytes()

    def interrupted():
        yield from recording_frames[:8]
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        encode_video(interrupted(), out, 25)
    assert out.read_bytes() == before  # the old file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]
    with pytest.raises(KeyboardInterrupt):
        encode_video(interrupted(), tmp_path / "new.mp4", 25)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]


def test_bad_outputs_and_audio_are_clear_errors(tmp_path, recording_frames):
    from unitsel.media.audio import AudioTrack
    from unitsel.media.encode import encode_video

    frames = recording_frames[:3]
    with pytest.raises(UnitselError, match="does not exist"):
        encode_video(iter(frames), tmp_path / "missing" / "out.mp4", 25)
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(UnitselError, match="not a folder"):
        encode_video(iter(frames), tmp_path / "file.txt" / "out.mp4", 25)
    (tmp_path / "dir.mp4").mkdir()
    with pytest.raises(UnitselError, match="is a folder"):
        encode_video(iter(frames), tmp_path / "dir.mp4", 25)
    with pytest.raises(UnitselError, match=r"must be an \.mp4"):
        encode_video(iter(frames), tmp_path / "out.avi", 25)
    with pytest.raises(UnitselError, match="no frames"):
        encode_video(iter([]), tmp_path / "empty.mp4", 25)
    fake = tmp_path / "speech.wav"
    fake.write_text("this is not audio")
    with pytest.raises(UnitselError, match="not a readable audio file"):
        AudioTrack.from_file(fake)
    picture = tmp_path / "face.png"
    cv2.imwrite(str(picture), frames[0])
    with pytest.raises(UnitselError, match="no audio stream"):
        AudioTrack.from_file(picture)
    with pytest.raises(UnitselError, match="no such audio file"):
        AudioTrack.from_file(tmp_path / "gone.wav")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.mp4", "face.png", "file.txt",
                                                           "speech.wav"]


def test_render_ahead_passes_frames_errors_and_stops_early():
    from unitsel.media.encode import render_ahead

    assert list(render_ahead(iter(range(10)), depth=2)) == list(range(10))

    def failing():
        yield 1
        raise ValueError("frame 2 failed")

    frames = render_ahead(failing())
    assert next(frames) == 1
    with pytest.raises(ValueError, match="frame 2 failed"):
        next(frames)
    produced = []

    def endless():
        k = 0
        while True:
            produced.append(k)
            yield k
            k += 1

    frames = render_ahead(endless(), depth=3)
    assert [next(frames) for _ in range(5)] == [0, 1, 2, 3, 4]
    frames.close()
    count = len(produced)
    assert count <= 5 + 3 + 2  # the worker stopped a few frames ahead at most
    assert not any(t.name == "unitsel-render" and t.is_alive() for t in threading.enumerate())


def test_warp_patch_round_trip_geometry(corpus, recording_frames):
    """The corpus's stored patch is the frame cut with its stored transform (what the
    compositor inverts)."""
    row = corpus.recordings[0].first_row + 20
    cut = warp_patch(recording_frames[20], corpus.transforms[row], corpus.geometry)
    assert psnr(cut, corpus.patches[row]) > 40
