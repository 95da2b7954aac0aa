"""Measuring recordings: decoding, face track, pose, lips, patches (corpus_tools, DESIGN.md §6).

Most tests run on real GRID clips from ``../shared/data/grid_s1`` and skip when it is absent.
"""

from __future__ import annotations

import math
from pathlib import Path

import av
import cv2
import numpy as np
import pytest

from corpus_tools import measure
from corpus_tools.recording import AudioRef, RecordingTrack
from unitsel.errors import UnitselError
from unitsel.face import canonical
from unitsel.face import tracker as face
from unitsel.media import video

pytestmark = pytest.mark.data  # real recordings or a corpus build: integration tests

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "grid_s1"
# Clips with clear articulation (words open the mouth at least twice as wide, on average, as
# the silences do — true of ~77 % of GRID's speaker 1; the rest speak with small openings),
# with "bin" and "place" for the bilabial closures.
CLIPS = ("bwbh1a", "bgau1a", "bbie8n", "pbbi8n")
LOST_AT_START = "bwwuzn"  # its first 12 frames are grey or broken (a missing I-frame)


def clip(name: str) -> Path:
    path = DATA / "video" / f"{name}.mpg"
    if not path.is_file():
        pytest.skip(f"GRID data not found at {DATA} (see README.md: Getting the test data)")
    return path


def word_frames(name: str, n_frames: int) -> np.ndarray:
    """True in the frames of spoken words, False in silences (GRID: frame = time / 1000)."""
    words = np.zeros(n_frames, dtype=bool)
    for line in (DATA / "align" / f"{name}.align").read_text().split("\n"):
        if line.strip():
            start, end, word = line.split()
            if word != "sil":
                words[int(start) // 1000:int(end) // 1000] = True
    return words


def word_onsets(name: str, words: tuple[str, ...]) -> list[int]:
    onsets = []
    for line in (DATA / "align" / f"{name}.align").read_text().split("\n"):
        if line.strip() and line.split()[2] in words:
            onsets.append(int(line.split()[0]) // 1000)
    return onsets


@pytest.fixture(scope="module")
def models() -> face.FaceModels:
    return face.load_face_models()


@pytest.fixture(scope="module")
def tracks(models) -> dict[str, RecordingTrack]:
    return {name: measure.measure_recording(clip(name), models=models) for name in CLIPS}


@pytest.fixture(scope="module")
def grid_frames() -> list[np.ndarray]:
    return [rgb for _, rgb in video.iter_frames(clip(CLIPS[0]))]


def write_video(path: Path, frames: list[np.ndarray], codec: str = "libx264", fps: int = 25,
                audio: bool = False, rotation: int = 0) -> Path:
    """Encode RGB frames (and a 1 s sine tone) with PyAV."""
    with av.open(str(path), "w") as out:
        stream = out.add_stream(codec, rate=fps)
        stream.height, stream.width = frames[0].shape[:2]
        stream.pix_fmt = "yuv420p"
        if rotation:
            stream.set_display_rotation(rotation)
        tone = None
        if audio:
            tone = out.add_stream("aac" if path.suffix != ".webm" else "libopus", rate=48000,
                                  layout="mono")
        for rgb in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)
        if tone is not None:
            t = np.arange(48000) / 48000
            samples = (0.2 * np.sin(2 * np.pi * 440 * t)).astype(np.float32)[None]
            frame = av.AudioFrame.from_ndarray(samples, format="flt", layout="mono")
            frame.sample_rate = 48000
            resampler = av.AudioResampler(format=tone.format.name, layout="mono", rate=48000)
            for chunk in [*resampler.resample(frame), *resampler.resample(None)]:
                for packet in tone.encode(chunk):
                    out.mux(packet)
            for packet in tone.encode():
                out.mux(packet)
    return path


# --- video ----------------------------------------------------------------------------------


def test_probe_grid_clip():
    info = video.probe(clip(CLIPS[0]))
    assert info.fps == 25.0
    assert (info.width, info.height) == (360, 288)
    assert info.n_frames in (74, 75)
    assert info.duration == pytest.approx(3.0, abs=0.05)
    assert info.codec == "mpeg1video"
    assert info.rotation == 0
    assert isinstance(info.audio, AudioRef)
    assert info.audio.path == str(clip(CLIPS[0]))
    assert info.audio.stream_index == 1
    assert info.audio.sample_rate == 44100 and info.audio.channels >= 1
    assert abs(info.audio.offset) < 0.1


def test_iter_frames_grid_clip(grid_frames):
    times = np.array([t for t, _ in video.iter_frames(clip(CLIPS[0]))])
    assert len(times) in (74, 75) and len(grid_frames) == len(times)
    assert times[0] == 0.0
    assert np.allclose(np.diff(times), 0.04)
    assert all(f.shape == (288, 360, 3) and f.dtype == np.uint8 for f in grid_frames)


@pytest.mark.parametrize("suffix, codec", [(".mp4", "libx264"), (".mov", "libx264"),
                                           (".mkv", "libx264"), (".webm", "libvpx"),
                                           (".avi", "mpeg4")])
def test_common_containers(tmp_path, grid_frames, suffix, codec):
    path = write_video(tmp_path / f"clip{suffix}", grid_frames[:20], codec, audio=True)
    info = video.probe(path)
    frames = list(video.iter_frames(path))
    assert len(frames) == 20 and info.fps == 25.0
    assert [round(t, 3) for t, _ in frames[:3]] == [0.0, 0.04, 0.08]
    assert np.abs(frames[5][1].astype(int) - grid_frames[5]).mean() < 6  # lossy, but the same
    assert info.audio is not None and info.audio.sample_rate == 48000
    assert info.audio.channels == 1 and abs(info.audio.offset) < 0.1


@pytest.mark.parametrize("degrees", [90, -90, 180])
def test_display_rotation_is_applied(tmp_path, grid_frames, degrees):
    # stored sideways, displayed upright: what a phone writes
    stored = [np.ascontiguousarray(np.rot90(f, -round(degrees / 90))) for f in grid_frames[:5]]
    path = write_video(tmp_path / "phone.mp4", stored, rotation=degrees)
    info = video.probe(path)
    assert (info.width, info.height, info.rotation) == (360, 288, degrees % 360)
    frame = next(video.iter_frames(path))[1]
    assert frame.shape == (288, 360, 3)
    assert np.abs(frame.astype(int) - grid_frames[0]).mean() < 6


def test_missing_and_non_video_files(tmp_path):
    random_bytes = tmp_path / "noise.mp4"
    random_bytes.write_bytes(np.random.default_rng(0).bytes(20000))
    text = tmp_path / "notes.mpg"
    text.write_text("this is not a video\n" * 50)
    for path in (random_bytes, text, tmp_path / "missing.mp4", tmp_path):
        with pytest.raises(UnitselError, match=str(path.name)):
            video.probe(path)
        with pytest.raises(UnitselError, match=str(path.name)):
            list(video.iter_frames(path))


def test_audio_only_file_is_not_a_video(tmp_path):
    path = tmp_path / "speech.wav"
    with av.open(str(path), "w") as out:
        stream = out.add_stream("pcm_s16le", rate=16000, layout="mono")
        frame = av.AudioFrame.from_ndarray(np.zeros((1, 16000), np.int16), format="s16",
                                           layout="mono")
        frame.sample_rate = 16000
        for packet in [*stream.encode(frame), *stream.encode()]:
            out.mux(packet)
    with pytest.raises(UnitselError, match=r"speech\.wav.*no video stream"):
        video.probe(path)


@pytest.mark.parametrize("fraction", [0.3, 0.6, 0.95])
def test_truncated_grid_clip(tmp_path, fraction, capfd):
    data = clip(CLIPS[0]).read_bytes()
    path = tmp_path / "cut.mpg"
    path.write_bytes(data[:int(len(data) * fraction)])
    with pytest.raises(UnitselError, match=r"cut\.mpg.*truncated"):
        list(video.iter_frames(path))
    with pytest.raises(UnitselError, match=r"cut\.mpg"):
        measure.measure_recording(path)
    # FFmpeg's own complaints are captured, never printed, and its log level is restored
    printed = capfd.readouterr()
    assert "corrupt" not in (printed.err + printed.out).lower()
    assert "ac-tex" not in printed.err + printed.out
    assert av.logging.get_level() is None


def test_truncated_mkv(tmp_path, grid_frames):
    path = write_video(tmp_path / "clip.mkv", grid_frames[:40])
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    with pytest.raises(UnitselError, match=r"clip\.mkv.*truncated"):
        list(video.iter_frames(path))


def test_overlapping_readers_share_the_log_capture():
    first = video.iter_frames(clip(CLIPS[0]))
    next(first)
    assert len(list(video.iter_frames(clip(CLIPS[1])))) in (74, 75)
    assert sum(1 for _ in first) in (73, 74)
    assert av.logging.get_level() is None


# --- canonical ------------------------------------------------------------------------------


def random_similarity(rng) -> np.ndarray:
    angle, scale = rng.uniform(-0.6, 0.6), rng.uniform(20, 80)
    c, s = scale * math.cos(angle), scale * math.sin(angle)
    return np.array([[c, -s, rng.uniform(0, 300)], [s, c, rng.uniform(0, 200)]])


def test_pose_fit_undoes_a_similarity():
    rng = np.random.default_rng(1)
    transforms = np.stack([random_similarity(rng) for _ in range(5)])
    image = canonical.apply_transform(transforms, np.broadcast_to(canonical.MEAN_SHAPE,
                                                                  (5, 68, 2)))
    to_canonical = canonical.to_canonical_transform(image)
    assert np.allclose(canonical.apply_transform(to_canonical, image), canonical.MEAN_SHAPE)
    assert np.allclose(canonical.compose(to_canonical, transforms)[..., :2], np.eye(2))
    assert np.allclose(canonical.invert_transform(to_canonical), transforms)
    # the compiled per-frame fit of the tracker is the same fit
    assert np.allclose(face._similarity(image[0]), [to_canonical[0, 0, 0], to_canonical[0, 1, 0],
                                                    to_canonical[0, 0, 2], to_canonical[0, 1, 2]])
    lost = image.copy()
    lost[2] = np.nan
    assert np.isnan(canonical.to_canonical_transform(lost)[2]).all()
    assert np.isfinite(canonical.to_canonical_transform(lost)[[0, 1, 3, 4]]).all()


def test_template_units():
    shape = canonical.MEAN_SHAPE
    right_eye, left_eye = (shape[36] + shape[39]) / 2, (shape[42] + shape[45]) / 2
    assert np.allclose(right_eye, [-0.5, 0], atol=2e-3)
    assert np.allclose(left_eye, [0.5, 0], atol=2e-3)
    assert np.allclose(shape[[27, 28, 29, 30, 33, 51, 57, 62, 66, 8], 0], 0)  # the midline
    lips = canonical.lip_measurements(shape)
    assert lips[1] > 0 and 0.8 < lips[2] < 1.0


def test_patch_geometry():
    geometry = canonical.LOWER_FACE
    assert (canonical.PATCH_HEIGHT, canonical.PATCH_WIDTH) == geometry.shape == (74, 100)
    assert geometry.size == (100, 74)
    corners = canonical.apply_transform(
        geometry.canonical_to_patch,
        np.array([[geometry.left, geometry.top], [geometry.right, geometry.bottom]]))
    assert np.allclose(corners, [[-0.5, -0.5], [geometry.width - 0.5, geometry.height - 0.5]])
    to_canonical = random_similarity(np.random.default_rng(2))
    there_and_back = canonical.compose(geometry.patch_to_image(to_canonical),
                                       geometry.image_to_patch(to_canonical))
    assert np.allclose(there_and_back, [[1, 0, 0], [0, 1, 0]])
    assert canonical.PatchGeometry.from_dict(canonical.patch_geometry()) == geometry
    # the patch spans nose tip to below the chin and the jaw's width, with room to spare
    shape = canonical.MEAN_SHAPE
    assert geometry.top <= shape[30, 1] and geometry.bottom > shape[8, 1] + 0.3
    assert geometry.left < shape[2:15, 0].min() - 0.1 and geometry.right > shape[2:15, 0].max()


def test_patch_resolution_follows_the_face_size_within_its_limits():
    pick = canonical.pixels_per_unit_for
    assert pick(45.5) == round(canonical.PATCH_OVERSAMPLING * 45.5) == 57
    assert pick(10.0) == pick(float("nan")) == pick(-3.0) == canonical.MIN_PIXELS_PER_UNIT
    assert pick(114.0) == pick(400.0) == canonical.MAX_PIXELS_PER_UNIT
    geometry = canonical.LOWER_FACE.with_pixels_per_unit(pick(45.5))
    assert geometry.shape == (round(1.85 * 57), round(2.5 * 57))
    assert canonical.PatchGeometry.from_dict(canonical.patch_geometry(geometry)) == geometry
    # the memory cap: a capped patch (RGB + mask) stays within 120 KB a frame
    big = canonical.LOWER_FACE.with_pixels_per_unit(canonical.MAX_PIXELS_PER_UNIT)
    assert big.height * big.width * 4 <= 120_000
    to_canonical = random_similarity(np.random.default_rng(3))
    assert np.isclose(canonical.source_pixels_per_unit(to_canonical),
                      1 / np.sqrt(abs(np.linalg.det(to_canonical[:, :2]))))


def test_patch_cut_is_lanczos_unless_the_patch_is_coarser_than_the_frame(grid_frames):
    """A face at or below the patch resolution (GRID: 47 image pixels per unit cut to 57) is
    cut with Lanczos, as every corpus was; a face above it (720p: ~117 cut to the 80-pixel
    cap) bicubically (DOWNSCALE_CUT_INTERPOLATION)."""
    frame = grid_frames[10]
    geometry = canonical.LOWER_FACE.with_pixels_per_unit(canonical.MAX_PIXELS_PER_UNIT)
    centre = np.array([[1.0, 0.0, -180.0], [0.0, 1.0, -170.0]])
    for pixels_per_unit, flags in ((60.0, cv2.INTER_LANCZOS4), (117.0, cv2.INTER_CUBIC)):
        to_canonical = centre / pixels_per_unit
        to_patch = geometry.image_to_patch(to_canonical)
        cut = canonical.warp_patch(frame, to_canonical, geometry)
        expected = cv2.warpAffine(frame, to_patch, geometry.size, flags=flags,
                                  borderMode=cv2.BORDER_REPLICATE)
        other = cv2.warpAffine(frame, to_patch, geometry.size, borderMode=cv2.BORDER_REPLICATE,
                               flags=cv2.INTER_CUBIC + cv2.INTER_LANCZOS4 - flags)
        assert np.array_equal(cut, expected) and not np.array_equal(cut, other)


def test_a_face_hovering_at_the_patch_resolution_is_cut_one_way_throughout(grid_frames):
    """Frame by frame the cut would switch between Lanczos and bicubic as the face's size
    crosses the patch's (0.3 grey levels and ~7 % of the mouth's detail apart); a recording
    takes one cut, the one most of its frames would (frames without a face left out)."""
    frame = grid_frames[10]
    geometry = canonical.LOWER_FACE.with_pixels_per_unit(canonical.MAX_PIXELS_PER_UNIT)
    centre = np.array([[1.0, 0.0, -180.0], [0.0, 1.0, -170.0]])
    sizes = canonical.MAX_PIXELS_PER_UNIT * np.array([0.99, 1.01, 0.98, 1.02, 1.01])
    to_patches = np.stack([geometry.image_to_patch(centre / size) for size in sizes])
    assert canonical.is_downscale(to_patches).tolist() == [False, True, False, True, True]
    lost = np.full((1, 2, 3), np.nan)
    assert canonical.recording_downscale(np.concatenate([to_patches, lost, lost, lost]))
    assert not canonical.recording_downscale(to_patches[:3])
    for to_patch in to_patches:
        cut = canonical.warp_to_patch(frame, to_patch, geometry, downscale=True)
        assert np.array_equal(cut, cv2.warpAffine(frame, to_patch, geometry.size,
                                                  flags=cv2.INTER_CUBIC,
                                                  borderMode=cv2.BORDER_REPLICATE))


def test_a_recording_whose_face_hovers_at_the_patch_resolution_is_cut_one_way(
        tracks, models, monkeypatch):
    """The real measurement: a GRID clip cut at its own median face size, so that frame by
    frame the face is a little larger or smaller than the patch, takes one cut throughout."""
    track = tracks[CLIPS[0]]
    found = np.isfinite(track.to_canonical).all(axis=(1, 2))
    sizes = canonical.source_pixels_per_unit(track.to_canonical[found].astype(np.float64))
    geometry = canonical.LOWER_FACE.with_pixels_per_unit(float(np.median(sizes)))
    per_frame = canonical.is_downscale(geometry.image_to_patch(
        track.to_canonical[found].astype(np.float64)))
    assert 0.2 < per_frame.mean() < 0.8  # cut frame by frame, it would switch
    cuts = []
    cut = measure.warp_to_patch

    def recording(frame, to_patch, geometry, downscale=None):
        cuts.append(downscale)
        return cut(frame, to_patch, geometry, downscale)

    monkeypatch.setattr(measure, "warp_to_patch", recording)
    measure.measure_recording(clip(CLIPS[0]), models=models, geometry=geometry)
    assert len(cuts) == found.sum() and len(set(cuts)) == 1 and None not in cuts


def test_mask_is_bounded_by_the_jaw():
    geometry = canonical.LOWER_FACE
    mask = canonical.lower_face_mask(canonical.MEAN_SHAPE)
    assert mask.shape == geometry.shape and mask.dtype == np.uint8

    def at(point):
        col, row = np.round(canonical.apply_transform(geometry.canonical_to_patch,
                                                      np.asarray(point, float))).astype(int)
        return int(mask[row, col])

    shape = canonical.MEAN_SHAPE
    assert at(shape[62]) == 255 and at(shape[51]) == 255 and at(shape[57]) == 255
    assert at(shape[8] + [0, 0.15]) < 8  # below the chin
    assert at(shape[3] - [0.15, 0]) < 8  # beyond the cheek
    assert at(shape[30]) == 0  # the nose stays the background's
    assert not canonical.lower_face_mask(np.full((68, 2), np.nan)).any()


# --- face track -----------------------------------------------------------------------------


def test_predictor_model_is_found_without_importing_its_package():
    path = face.shape_predictor_path()
    assert path.name == "shape_predictor_68_face_landmarks.dat" and path.is_file()


def test_streaming_smoother_equals_offline_smoothing():
    rng = np.random.default_rng(3)
    n = 80
    raw = rng.normal(100, 5, (n, 68, 2))
    raw[[10, 11, 30, 37, 38, 39, 40, 41, 42, 50, 52]] = np.nan  # runs of 10, 18, 1, 7, 1, ...
    new_run = np.zeros(n, dtype=bool)
    new_run[[20, 60, 62]] = True  # jumps: runs of 2 and others
    for window in (5, 7):
        offline = face.smooth_landmarks(raw, window, new_run=new_run)
        streaming = np.full_like(raw, np.nan)
        smoother = face.LandmarkSmoother(window)
        out = []
        for i in range(n):
            landmarks = None if np.isnan(raw[i]).any() else raw[i]
            out += smoother.push(i, landmarks, new_run=bool(new_run[i]))
            assert len(smoother._keys) <= window  # a frame waits at most a window
        out += smoother.flush()
        assert [key for key, _ in out] == list(range(n))  # every frame once, in order
        for key, landmarks in out:
            if landmarks is not None:
                streaming[key] = landmarks
        assert np.allclose(streaming, offline, equal_nan=True)
        assert np.isnan(offline[[10, 30, 50]]).all()
        # smoothing reduces jitter inside a long run
        assert np.std(np.diff(offline[60:], axis=0)) < 0.8 * np.std(np.diff(raw[60:], axis=0))


def test_jump_flags():
    speed = np.full(50, 0.01)
    speed[0] = np.nan
    speed[20] = 0.2
    speed[30] = 0.05  # fast, but within the track's range of speeds
    assert np.flatnonzero(face.jump_flags(speed)).tolist() == [20]


def sequence(frames: list[np.ndarray]) -> tuple[list[face.FaceObservation], face.FaceTracker]:
    tracker = face.FaceTracker()
    return [tracker.update(gray) for gray in face.iter_gray(frames)], tracker


def test_tracker_detects_once_on_a_steady_clip(grid_frames):
    observations, tracker = sequence(grid_frames)
    assert [o.detected for o in observations].count(True) == 1 and observations[0].detected
    assert tracker.detector_runs == 1 and not tracker.check_failures
    assert all(o.landmarks is not None and not o.unreliable for o in observations)


def test_tracker_loses_and_finds_the_face(grid_frames):
    blank = np.full_like(grid_frames[0], 128)
    frames = grid_frames[:20] + [blank] * 4 + grid_frames[20:40]
    observations, _ = sequence(frames)
    lost = [i for i, o in enumerate(observations) if o.landmarks is None]
    assert lost == [20, 21, 22, 23]
    assert observations[20].failed_check is not None  # the predictor still gave a "face"
    assert observations[24].detected and observations[24].new_run
    assert not any(o.unreliable for o in observations)


def test_tracker_follows_a_jump_and_flags_it(grid_frames):
    shifted = [np.ascontiguousarray(np.roll(f, 90, axis=1)) for f in grid_frames[20:30]]
    observations, _ = sequence(grid_frames[:20] + shifted)
    assert all(o.landmarks is not None for o in observations)
    assert observations[20].detected and observations[20].unreliable
    assert observations[20].new_run and observations[20].failed_check is not None
    jump = observations[20].landmarks[:, 0].mean() - observations[19].landmarks[:, 0].mean()
    assert jump == pytest.approx(90, abs=6)
    assert not any(o.detected for o in observations[21:])


def test_several_faces_largest_kept(grid_frames):
    def two_faces(frame):
        small = cv2.resize(frame, None, fx=0.8, fy=0.8, interpolation=cv2.INTER_AREA)
        canvas = np.full((288, 360 + 300, 3), 120, np.uint8)
        canvas[:, :360] = frame
        canvas[30:30 + small.shape[0], 360:360 + small.shape[1] - 60] = small[:, 30:-30]
        return canvas

    frames = [two_faces(f) for f in grid_frames[:8]]
    observations, tracker = sequence(frames)
    assert all(o.landmarks is not None for o in observations)
    assert all(o.landmarks[:, 0].max() < 360 for o in observations)  # the larger, left face
    notes = tracker.notes(25.0)
    assert len(notes) == 1 and "several faces" in notes[0] and "frame 0" in notes[0]


class _SearchLog:
    """The real HOG detector, recording the size and upsampling of every search it runs."""

    def __init__(self, detector):
        self.detector, self.searches = detector, []

    def run(self, image, upsample, threshold):
        self.searches.append((min(image.shape[:2]), upsample))
        return self.detector.run(image, upsample, threshold)


def _search_before_the_face(models, frames) -> tuple[list[face.FaceObservation], list]:
    log = _SearchLog(models.detector)
    tracker = face.FaceTracker(face.FaceModels(log, models.predictor))
    observations = [tracker.update(gray) for gray in face.iter_gray(frames)]
    return observations, log.searches


def test_large_frames_are_searched_sparingly_before_the_first_face(models):
    """bwwuzn's 12 grey or broken first frames: at GRID's size every search frame tries the
    full size and every 5th the upsampled level; the same clip at 720p (scaled 2.5x into a
    1280x720 frame, as benchmarks/bench_hd.py does) never upsamples and tries the full size on
    every 5th search only, and still finds the face at frame 12."""
    small = [rgb for _, rgb in video.iter_frames(clip(LOST_AT_START))][:16]

    def hd(rgb):
        big = cv2.resize(rgb, None, fx=2.5, fy=2.5, interpolation=cv2.INTER_CUBIC)
        top, left = (720 - big.shape[0]) // 2, (1280 - big.shape[1]) // 2
        return cv2.copyMakeBorder(big, top, 720 - big.shape[0] - top, left,
                                  1280 - big.shape[1] - left, cv2.BORDER_REPLICATE)

    observations, searches = _search_before_the_face(models, small)
    assert [o.landmarks is not None for o in observations].index(True) == 12
    assert (288, 1) in searches and searches.count((288, 0)) >= 9
    observations, searches = _search_before_the_face(models, [hd(f) for f in small])
    assert [o.landmarks is not None for o in observations].index(True) == 12
    assert not any(upsample for _, upsample in searches)
    full = searches.count((720, 0))
    assert 1 <= full <= 3 and len(searches) - full >= 10  # the coarse level on every frame

def test_a_grid_sized_face_in_a_720p_frame_is_found_at_full_size(models):
    """A face of GRID's size (~45 px between the eyes, a ~90 px detector box: the smallest
    that large frames find, since they skip the upsampled level) in the corner of a 1280x720
    frame: found on every frame, with the landmarks of the same frames at GRID's size (a
    different detector box starts the predictor elsewhere: within 3 pixels)."""
    small = [rgb for _, rgb in video.iter_frames(clip(CLIPS[0]))][:8]
    canvas = [cv2.copyMakeBorder(rgb, 400, 720 - 288 - 400, 900, 1280 - 360 - 900,
                                 cv2.BORDER_CONSTANT, value=(90, 90, 90)) for rgb in small]
    tracker = face.FaceTracker(models)
    at_grid = [tracker.update(gray).landmarks for gray in face.iter_gray(small)]
    tracker = face.FaceTracker(models)
    in_hd = [tracker.update(gray).landmarks for gray in face.iter_gray(canvas)]
    assert all(marks is not None for marks in in_hd)
    for a, b in zip(at_grid, in_hd, strict=True):  # dlib's points are whole pixels
        shift = np.abs(b - (900, 400) - a)
        assert shift.max() <= 3.0 and shift.mean() < 1.0


# --- measure_recording ----------------------------------------------------------------------


def test_track_shapes(tracks):
    for name, track in tracks.items():
        n = track.n_frames
        assert n in (74, 75), name
        assert track.fps == 25.0 and (track.width, track.height) == (360, 288)
        assert track.path == str(clip(name))
        assert track.times.shape == (n,) and track.times[0] == 0.0
        assert track.landmarks.shape == (n, 68, 2) and track.landmarks.dtype == np.float32
        assert track.to_canonical.shape == (n, 2, 3) and track.to_canonical.dtype == np.float32
        assert track.canonical.shape == (n, 68, 2) and track.canonical.dtype == np.float32
        assert track.lips.shape == (n, 3) and track.lips.dtype == np.float32
        assert track.lost.shape == track.unreliable.shape == (n,)
        assert track.patches.shape == (n, *canonical.LOWER_FACE.shape, 3)
        assert track.patches.dtype == np.uint8
        assert track.masks.shape == (n, *canonical.LOWER_FACE.shape)
        assert isinstance(track.audio, AudioRef) and track.audio.sample_rate == 44100


def test_face_found_in_every_frame(tracks):
    for name, track in tracks.items():
        assert not track.lost.any(), name
        assert not track.unreliable.any(), name
        assert np.isfinite(track.landmarks).all() and np.isfinite(track.lips).all(), name
        assert track.notes == [], name
        # landmarks inside the frame, face of GRID's size
        assert (track.landmarks >= 0).all() and (track.landmarks[..., 0] < 360).all()
        eyes = np.linalg.norm(track.landmarks[:, 42] + track.landmarks[:, 45]
                              - track.landmarks[:, 36] - track.landmarks[:, 39], axis=1) / 2
        assert eyes.min() > 35 and eyes.max() < 60, name


def test_canonical_frame(tracks):
    for track in tracks.values():
        c = track.canonical.astype(float)
        assert np.allclose(c, canonical.apply_transform(track.to_canonical, track.landmarks),
                           atol=1e-4)
        eyes = np.linalg.norm((c[:, 42] + c[:, 45] - c[:, 36] - c[:, 39]) / 2, axis=1)
        assert np.allclose(eyes, 1.0, atol=0.06)  # inter-ocular distance 1
        stable = c[:, list(canonical.STABLE_POINTS)]
        assert np.abs(stable - canonical.TEMPLATE).max() < 0.12
        assert np.abs(c[:, 51, 0]).max() < 0.15 and np.abs(c[:, 8, 0]).max() < 0.25  # upright


def test_lip_measurements_are_sane(tracks):
    for name, track in tracks.items():
        outer, inner, width = track.lips.T
        assert inner.min() > -0.01, name  # the lips never overlap by more than ~half a pixel
        assert (outer > inner).all(), name
        assert width.min() > 0.6 and width.max() < 1.2, name  # 0.69–1.04 over all of GRID s1
        assert inner.max() > 0.15, name  # the mouth opens
        assert np.allclose(track.lips, canonical.lip_measurements(track.canonical))


def test_mouth_opens_in_words_not_in_silences(tracks):
    for name, track in tracks.items():
        words = word_frames(name, track.n_frames)
        inner = track.lips[:, 1]
        ratio = inner[words].mean() / inner[~words].mean()
        assert ratio >= 2.0, f"{name}: words/silence inner-lip height ratio {ratio:.2f}"


def test_smoothing_keeps_bilabial_closures(tracks, models):
    """At b/p onsets of bin/place/blue/please the smoothed inner-lip minimum stays at the raw
    one (the raw track: the same landmarks unsmoothed, in the same canonical frames)."""
    checked = 0
    for name, track in tracks.items():
        tracker = face.FaceTracker(models)
        raw = np.stack([tracker.update(g).landmarks
                        for g in face.iter_gray(f for _, f in video.iter_frames(clip(name)))])
        raw_inner = canonical.lip_measurements(
            canonical.apply_transform(track.to_canonical, raw))[:, 1]
        for onset in word_onsets(name, ("bin", "place", "blue", "please")):
            window = slice(max(0, onset - 3), onset + 3)
            smoothed_min, raw_min = track.lips[window, 1].min(), raw_inner[window].min()
            assert smoothed_min - raw_min < 0.02, (name, onset)
            assert smoothed_min < 0.07, (name, onset)
            checked += 1
    assert checked >= 5


def test_patches_and_masks(tracks, tmp_path):
    geometry = canonical.LOWER_FACE
    for track in tracks.values():
        assert (track.masks.max(axis=(1, 2)) == 255).all()
        assert (track.masks.reshape(track.n_frames, -1) > 128).mean(axis=1).min() > 0.25
        assert (track.patches.reshape(track.n_frames, -1).std(axis=1) > 10).all()
        # the mouth is centred and level in the patch
        mouth = canonical.apply_transform(geometry.canonical_to_patch,
                                          track.canonical[:, 48:68].astype(float))
        assert np.abs(mouth[..., 0].mean(axis=1) - (geometry.width - 1) / 2).max() < 6
        assert np.abs(mouth[:, 6, 1] - mouth[:, 0, 1]).max() < 4  # corners 48, 54 level
        # patch pixels are the frame's pixels, warped
        back = geometry.patch_to_image(track.to_canonical[10].astype(float))
        frame = next(f for i, (_, f) in enumerate(video.iter_frames(track.path)) if i == 10)
        col, row = 50, 40
        x, y = canonical.apply_transform(back, np.array([float(col), float(row)]))
        assert np.abs(frame[round(y), round(x)].astype(int)
                      - track.patches[10, row, col]).max() < 40


def test_lost_frames_at_the_start(models):
    track = measure.measure_recording(clip(LOST_AT_START), models=models)
    assert track.lost[:12].all() and not track.lost[12:].any()
    assert np.isnan(track.landmarks[:12]).all() and np.isnan(track.lips[:12]).all()
    assert np.isnan(track.to_canonical[:12]).all()
    assert not track.patches[:12].any() and not track.masks[:12].any()
    assert not track.unreliable[:12].any()
    assert np.isfinite(track.lips[12:]).all()
    assert any("face lost in 12 of" in note for note in track.notes)


def test_no_face_at_all(tmp_path):
    frames = [np.full((120, 160, 3), 90 + i, np.uint8) for i in range(10)]
    path = write_video(tmp_path / "wall.mp4", frames)
    with pytest.raises(UnitselError, match=r"wall\.mp4.*no face"):
        measure.measure_recording(path)


def test_progress(models):
    calls = []
    track = measure.measure_recording(clip(CLIPS[0]), progress=lambda done, total:
                                      calls.append((done, total)), models=models)
    assert calls[-1][0] == track.n_frames and calls[0][1] in (74, 75)

    class Bar:
        total = None
        n = 0

        def update(self, n):
            self.n += n

    bar = Bar()
    measure.measure_recording(clip(CLIPS[0]), progress=bar, models=models)
    assert bar.n == track.n_frames and bar.total in (74, 75)
