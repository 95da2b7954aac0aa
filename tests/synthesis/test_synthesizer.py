"""Synthesis end to end on a small GRID corpus and held-out sentences (unitsel.synthesizer,
``unitsel synth``; DESIGN.md §5, §8, §10): the rendered face is found again with the mouth the
selection chose, the rest of the frame is the background, joins are smooth, the mp4 is right,
and bad input fails clearly without leaving files behind."""

from __future__ import annotations

import argparse
import wave
from pathlib import Path

import av
import cv2
import numpy as np
import pytest

from unitsel.corpus import Corpus
from unitsel.errors import UnitselError
from unitsel.face.canonical import apply_transform, lip_measurements, to_canonical_transform
from unitsel.face.tracker import iter_gray, track_face
from unitsel.media.video import iter_frames

pytestmark = pytest.mark.data  # real recordings or a corpus build: integration tests

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
GRID = DATA / "grid_s1"

if not GRID.is_dir():
    pytest.skip(f"GRID test data not found at {GRID} (see README.md: Getting the test data)",
                allow_module_level=True)

# The corpus is the session's small one (conftest.py); the held-out sentences are not in it.
HELD_OUT = ("bgit5s", "lrbr4n")  # "bin green in t five soon", "lay red by r four now"
PHOTO_SOURCE = "swwc5s"  # a held-out recording: its frame 10 is the still-photo background


def alignment(name: str) -> Path:
    return GRID / "align" / f"{name}.align"


def media(name: str) -> Path:
    return GRID / "video" / f"{name}.mpg"


@pytest.fixture(scope="module")
def corpus(small_grid_corpus):
    with Corpus.open(small_grid_corpus) as opened:
        yield opened


@pytest.fixture(scope="module")
def synthesizer(corpus):
    from unitsel.synthesizer import Synthesizer

    s = Synthesizer(corpus)
    yield s
    s.close()


@pytest.fixture(scope="module")
def rendered(synthesizer, tmp_path_factory):
    """Each held-out sentence synthesised from its alignment and audio, saved as mp4."""
    out = tmp_path_factory.mktemp("rendered")
    results = {}
    for name in HELD_OUT:
        result = synthesizer.synthesize(alignment=alignment(name), audio=media(name))
        path = out / f"{name}.mp4"
        result.save(path)
        results[name] = (result, path)
    return results


def redetect(frames) -> tuple[np.ndarray, np.ndarray]:
    """The 68-point tracker on rendered frames: canonical landmarks and lost flags."""
    track = track_face(iter_gray(frames), 25.0)
    landmarks = track.landmarks.astype(np.float64)
    return apply_transform(to_canonical_transform(landmarks), landmarks), track.lost


def mouth_speed(mouth: np.ndarray) -> np.ndarray:
    """Mean displacement of the 20 mouth points since the previous frame (NaN for frame 0)."""
    return np.r_[np.nan, np.linalg.norm(np.diff(mouth, axis=0), axis=2).mean(axis=1)]


def recording_speed_p95(corpus) -> float:
    """95th percentile of the corpus recordings' own frame-to-frame mouth speeds."""
    speeds = []
    for r in corpus.recordings:
        mouth = np.asarray(corpus.landmarks[r.first_row:r.first_row + r.n_frames, 48:68],
                           dtype=np.float64)
        speeds.append(mouth_speed(mouth)[1:])
    return float(np.nanpercentile(np.concatenate(speeds), 95))


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def decoded(path: Path) -> tuple[list[np.ndarray], float, float | None]:
    """Frames, fps and audio seconds of an mp4 (PyAV)."""
    frames = [rgb for _, rgb in iter_frames(path)]
    with av.open(str(path)) as container:
        fps = float(container.streams.video[0].average_rate)
        seconds = None
        if container.streams.audio:
            stream = container.streams.audio[0]
            samples = sum(f.samples for f in container.decode(stream))
            seconds = samples / stream.codec_context.sample_rate
    return frames, fps, seconds


# --- what the video shows ----------------------------------------------------------------------


@pytest.mark.parametrize("name", HELD_OUT)
def test_face_found_in_every_frame_and_inner_lip_follows_the_selection(rendered, name):
    """The tracker on the rendered frames finds the face everywhere and measures the inner-lip
    height the selected clips have (correlation >= 0.9); on the decoded mp4 too, a little less
    closely (H.264 at CRF 20 softens the lips)."""
    result, path = rendered[name]
    selected = result.cues.lips[:, 1]
    assert np.ptp(selected) > 0.1  # the mouth does open and close
    canonical, lost = redetect(result.frames())
    assert not lost.any(), f"face lost in frames {np.flatnonzero(lost).tolist()}"
    correlation = np.corrcoef(lip_measurements(canonical)[:, 1], selected)[0, 1]
    assert correlation >= 0.9, correlation
    frames, _fps, _audio = decoded(path)
    canonical, lost = redetect(frames)
    assert not lost.any(), f"face lost in mp4 frames {np.flatnonzero(lost).tolist()}"
    correlation = np.corrcoef(lip_measurements(canonical)[:, 1], selected)[0, 1]
    assert correlation >= 0.85, correlation


@pytest.mark.parametrize("name", HELD_OUT)
def test_every_bilabial_closes_to_the_recordings_rest_level(rendered, name):
    """Issue #12: at every b/p/m of the rendered mp4 the re-detected inner-lip height comes
    down to within 0.03 of the real recording's rest level (median over its silent frames):
    the join morph does not dissolve a closure away."""
    result, path = rendered[name]
    times = (np.arange(result.n_frames) + 0.5) / result.fps
    units = result.utterance.units

    def frames_of(unit, pad: float = 0.0) -> np.ndarray:
        return (times >= unit.start - pad) & (times < unit.end + pad)

    real_frames = [rgb for _, rgb in iter_frames(media(name))]
    real_height = lip_measurements(redetect(real_frames)[0])[:, 1]
    silent = np.zeros(len(times), dtype=bool)
    for unit in units:
        if unit.label == "sil":
            silent |= frames_of(unit)
    rest = float(np.median(real_height[silent[:len(real_height)]]))
    frames, _fps, _audio = decoded(path)
    height = lip_measurements(redetect(frames)[0])[:, 1]
    bilabials = [u for u in units if u.label in ("B", "P", "M")]
    assert bilabials
    for unit in bilabials:
        lowest = float(height[frames_of(unit, 1.0 / result.fps)[:len(height)]].min())
        assert lowest - rest <= 0.03, (unit.label, unit.start, lowest, rest)


@pytest.mark.parametrize("name", HELD_OUT)
def test_outside_the_mouth_mask_the_video_is_the_background(rendered, name):
    result, path = rendered[name]
    frames, _fps, _audio = decoded(path)
    outside_rendered, outside_encoded, inside_change = [], [], []
    for k, (layers, background) in enumerate(zip(result.layers(), result.background_frames(),
                                                 strict=True)):
        alpha = layers.alpha_full()
        outside = cv2.dilate((alpha > 0).astype(np.uint8), np.ones((3, 3), np.uint8)) == 0
        assert outside.mean() > 0.8
        outside_rendered.append(psnr(layers.image[outside], background[outside]))
        outside_encoded.append(psnr(frames[k][outside], background[outside]))
        inside_change.append(np.abs(layers.image.astype(int) - background)[alpha > 0.9].mean())
    assert min(outside_rendered) >= 40  # in fact identical
    assert min(outside_encoded) >= 35  # after H.264 at CRF 20
    assert np.mean(inside_change) > 3  # the lower face is not the background's


def test_joins_are_no_faster_than_the_recordings_with_the_morph_only(corpus, synthesizer):
    """Over the joins of both held-out sentences (11 together: per sentence, 5 or 6 re-detected
    speeds moved by a tenth with any small change of the rendering, e.g. the compositor's
    resampling compensation, which put one sentence's cut/morph ratio at 1.19)."""
    from unitsel.synthesizer import Synthesizer

    p95 = recording_speed_p95(corpus)
    hard = Synthesizer(corpus, morph_frames=0)
    speeds: dict[str, list[np.ndarray]] = {"morph": [], "cut": []}
    for name in HELD_OUT:
        for label, synth in (("morph", synthesizer), ("cut", hard)):
            result = synth.synthesize(alignment=alignment(name))
            assert len(result.join_frames) == result.selection.n_joins >= 3
            canonical, lost = redetect(result.frames())
            assert not lost.any()
            speeds[label].append(mouth_speed(canonical[:, 48:68])[result.join_frames])
    hard.close()
    morph, cut = np.concatenate(speeds["morph"]), np.concatenate(speeds["cut"])
    # a join between two short hard units (a closure, a rounded vowel) keeps their frames
    # unblended and may come out a little faster than the recording's 95th percentile (the
    # fastest join of lrbr4n: 1.10 of it without the resampling compensation, 1.18 with it —
    # the re-detection reads the sharper lips a little differently)
    ratio = morph / p95
    assert (ratio <= 1.0).mean() >= 0.8 and ratio.max() <= 1.2, ratio.round(2)
    assert cut.max() > p95, (cut / p95).round(2)
    # (windows shrink beside runs shorter than the window and lean into the softer unit, so
    # the morph slows the joins by a little less than a symmetric window would)
    assert cut.mean() > 1.25 * morph.mean(), (cut.mean() / morph.mean()).round(2)


def test_mouth_track_matches_the_frames(rendered, corpus):
    from unitsel.export.base import check_track

    result, _path = rendered[HELD_OUT[0]]
    track = result.cues
    check_track(track)
    assert track.n_frames == result.n_frames == 75 and track.fps == 25.0
    assert track.mouth.shape == (75, 20, 2) and track.language == "en"
    assert [c.label for c in track.cues] == result.utterance.labels
    # frames outside joins show one corpus frame: the track is its mouth as measured (the
    # shape its pixels show; unitsel.render.frames.NORMALISED_SHAPES)
    single = ~result.warp.morphed
    rows = result.warp.rows[single, 0]
    np.testing.assert_allclose(track.mouth[single], corpus.raw_landmarks[rows, 48:68], atol=1e-5)
    np.testing.assert_allclose(track.lips[single], corpus.raw_lips[rows], atol=1e-5)


def test_render_of_a_given_selection_is_what_synthesize_makes(synthesizer):
    from unitsel.select.lattice import select_units

    result = synthesizer.synthesize(alignment=alignment(HELD_OUT[1]))
    other = select_units(synthesizer.corpus, result.utterance, alpha=0.0, beta=0.0)
    again = synthesizer.render(result.utterance, result.selection)
    np.testing.assert_array_equal(again.warp.rows, result.warp.rows)
    for k in (0, 30, 60):
        np.testing.assert_array_equal(again.renderer.frame(k), result.renderer.frame(k))
    baseline = synthesizer.render(result.utterance, other)
    assert baseline.n_frames == result.n_frames
    assert not np.array_equal(baseline.cues.lips, result.cues.lips)


# --- the file -------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", HELD_OUT)
def test_mp4_frames_rate_and_audio(rendered, name):
    result, path = rendered[name]
    frames, fps, seconds = decoded(path)
    assert len(frames) == result.n_frames and fps == 25.0
    assert frames[0].shape == (288, 360, 3)
    assert result.duration == pytest.approx(result.n_frames / 25.0)
    assert seconds is not None and abs(seconds - result.duration) < 0.05
    assert sorted(p.name for p in path.parent.iterdir()) == sorted(f"{n}.mp4" for n in HELD_OUT)


def test_other_frame_rate_and_frames_dir(corpus, tmp_path):
    from unitsel.synthesizer import Synthesizer

    synth = Synthesizer(corpus, fps=30)
    result = synth.synthesize(alignment=alignment(HELD_OUT[0]), audio=media(HELD_OUT[0]))
    assert result.n_frames == round(result.utterance.end * 30)
    result.save(tmp_path / "thirty.mp4")
    frames, fps, seconds = decoded(tmp_path / "thirty.mp4")
    assert (len(frames), fps) == (result.n_frames, 30.0) and abs(seconds - result.duration) < 0.05
    stats = result.save(frames_dir=tmp_path / "frames")
    assert stats.frames == result.n_frames
    pngs = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert len(pngs) == result.n_frames
    with wave.open(str(tmp_path / "frames" / "audio.wav")) as w:
        assert abs(w.getnframes() / w.getframerate() - result.duration) < 1e-3
    synth.close()


def test_an_interrupted_save_leaves_no_file(synthesizer, tmp_path):
    result = synthesizer.synthesize(alignment=alignment(HELD_OUT[0]))
    out = tmp_path / "out.mp4"
    result.save(out)
    before = out.read_bytes()

    def interrupt(n: int) -> None:
        if n == 20:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        result.save(out, progress=interrupt)
    assert out.read_bytes() == before
    with pytest.raises(KeyboardInterrupt):
        result.save(tmp_path / "other.mp4", progress=interrupt)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]


# --- inputs ------------------------------------------------------------------------------------


def test_text_without_audio_uses_the_duration_model(synthesizer, tmp_path):
    result = synthesizer.synthesize(text="bin blue at f two now", no_audio=True)
    assert result.audio is None and result.utterance.labels[0] == "sil"
    model = synthesizer.corpus.duration_model
    for unit in result.utterance.units[1:-1]:
        assert unit.duration == pytest.approx(model.mean(unit.label, unit.tone))
    result.save(tmp_path / "text.mp4")
    frames, _fps, seconds = decoded(tmp_path / "text.mp4")
    assert len(frames) == result.n_frames and seconds is None


def test_text_is_spoken_when_the_speech_engine_is_there(synthesizer, tmp_path):
    pytest.importorskip("unitsel.speech")
    result = synthesizer.synthesize(text="place red by b one soon")
    assert result.audio is not None
    assert result.audio.duration == pytest.approx(result.utterance.end, abs=1e-3)
    result.save(tmp_path / "spoken.mp4")
    frames, _fps, seconds = decoded(tmp_path / "spoken.mp4")
    assert len(frames) == result.n_frames and abs(seconds - result.duration) < 0.05


def test_a_photo_background_and_a_video_background(corpus, tmp_path):
    from unitsel.synthesizer import Synthesizer

    source = [rgb for _, rgb in iter_frames(media(PHOTO_SOURCE))]
    photo = tmp_path / "photo.png"
    cv2.imwrite(str(photo), cv2.cvtColor(source[10], cv2.COLOR_RGB2BGR))
    for background, expected in ((photo, lambda k: source[10]),
                                 (media(PHOTO_SOURCE), lambda k: source[k])):
        synth = Synthesizer(corpus, background=background)
        result = synth.synthesize(alignment=alignment(HELD_OUT[0]))
        assert result.background.length == (1 if background == photo else len(source))
        layers = list(result.layers())
        _canonical, lost = redetect([lay.image for lay in layers])
        assert not lost.any()
        for k in (0, 30, 60):
            outside = layers[k].alpha_full() == 0
            np.testing.assert_array_equal(layers[k].image[outside], expected(k)[outside])
        synth.close()


def test_bad_input_is_a_clear_error_and_writes_nothing(synthesizer, corpus, tmp_path):
    from unitsel.synthesizer import Synthesizer

    out = tmp_path / "out.mp4"
    held = HELD_OUT[0]
    junk = tmp_path / "speech.wav"
    junk.write_bytes(b"RIFF....WAVEfmt garbage")
    with pytest.raises(UnitselError, match="not a readable audio file"):
        synthesizer.synthesize(alignment=alignment(held), audio=junk)
    second = tmp_path / "one_second.wav"
    with wave.open(str(second), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(np.zeros(16000, "<i2").tobytes())
    with pytest.raises(UnitselError, match=r"2\.00 s shorter.*--fit-audio"):
        synthesizer.synthesize(alignment=alignment(held), audio=second)
    fitted = synthesizer.synthesize(alignment=alignment(held), audio=second, fit_audio=True)
    assert any("padded" in note for note in fitted.notes)
    fitted.save(out)
    _frames, _fps, seconds = decoded(out)
    assert abs(seconds - fitted.duration) < 0.05
    out.unlink()
    with pytest.raises(UnitselError, match="needs the audio's alignment"):
        synthesizer.synthesize(text="bin blue", audio=media(held))
    with pytest.raises(UnitselError, match="nothing to say"):
        synthesizer.synthesize()
    with pytest.raises(UnitselError, match="not text and alignment"):
        synthesizer.synthesize(text="bin blue", alignment=alignment(held))
    wall = tmp_path / "wall.png"
    cv2.imwrite(str(wall), np.full((288, 360, 3), 90, np.uint8))
    with pytest.raises(UnitselError, match="no face found"):
        Synthesizer(corpus, background=wall).synthesize(alignment=alignment(held))
    result = synthesizer.synthesize(alignment=alignment(held))
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(UnitselError, match="not a folder"):
        result.save(tmp_path / "a_file" / "out.mp4")
    with pytest.raises(UnitselError, match="does not exist"):
        result.save(tmp_path / "no" / "out.mp4")
    with pytest.raises(UnitselError, match="either an output file"):
        result.save()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "one_second.wav",
                                                           "speech.wav", "wall.png"]


# --- the command line --------------------------------------------------------------------------


def run_synth(*argv: str) -> int:
    """``unitsel synth ARGS`` as ``unitsel.cli.main.main`` runs it (its own parser here)."""
    from unitsel.cli.synth import add_synth_command

    parser = argparse.ArgumentParser(prog="unitsel")
    add_synth_command(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["synth", *argv])
    return args.run(args)


def test_cli_writes_the_video_and_a_summary(corpus, tmp_path, capsys):
    held = HELD_OUT[1]
    out = tmp_path / "cli.mp4"
    assert run_synth("--alignment", str(alignment(held)), "--audio", str(media(held)),
                     "-c", str(corpus.path), "-o", str(out), "--quiet", "--morph-frames", "1",
                     "--blend", "poisson") == 0
    line = capsys.readouterr().out.strip().splitlines()[0]
    assert "units" in line and "joins" in line and "backoffs" in line and "real time" in line
    frames, fps, seconds = decoded(out)
    assert len(frames) == 75 and fps == 25 and abs(seconds - 3.0) < 0.05
    assert run_synth("bin blue at f two now", "--no-audio", "-c", str(corpus.path),
                     "--frames", str(tmp_path / "pngs"), "--quiet") == 0
    assert len(list((tmp_path / "pngs").glob("frame_*.png"))) > 20


def test_cli_hands_the_mouth_track_to_the_cue_exporters(corpus, tmp_path, capsys):
    held = HELD_OUT[0]
    cues = tmp_path / "cues.tsv"
    assert run_synth("--alignment", str(alignment(held)), "-c", str(corpus.path), "-o",
                     str(tmp_path / "v.mp4"), "--quiet", "--cues", str(cues)) == 0
    assert f"cues -> {cues}" in capsys.readouterr().out
    lines = cues.read_text().strip().splitlines()
    assert len(lines) >= 5 and lines[0].startswith("0.00")


def test_cli_bad_input(corpus, tmp_path):
    held = HELD_OUT[0]
    base = ["-c", str(corpus.path), "--quiet"]
    with pytest.raises(UnitselError, match="give a TEXT"):
        run_synth(*base, "-o", str(tmp_path / "a.mp4"))
    with pytest.raises(UnitselError, match=r"-o OUT\.mp4"):
        run_synth("bin blue", *base)
    with pytest.raises(UnitselError, match="does not exist"):
        run_synth("--alignment", str(alignment(held)), *base, "-o",
                  str(tmp_path / "missing" / "a.mp4"))
    with pytest.raises(UnitselError, match="contradict"):
        run_synth("bin blue", "--no-audio", "--audio", str(media(held)), *base, "-o",
                  str(tmp_path / "a.mp4"))
    with pytest.raises(UnitselError, match="--alpha"):
        run_synth("bin blue", "--alpha", "2", *base, "-o", str(tmp_path / "a.mp4"))
    assert list(tmp_path.iterdir()) == []
