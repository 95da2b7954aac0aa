"""The demo speaker, corpus design and the demo corpus (DESIGN.md §6, §7).

The demo corpus is built once (3 short designed sentences) through the normal indexer and checked
against the renderer's ground truth.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from conftest import DEMO_TEXTS

from corpus_tools import demo_corpus, design
from corpus_tools.cli.demo import add_demo_corpus_command
from corpus_tools.cli.design import add_design_command
from unitsel import text_to_utterance
from unitsel.corpus import Corpus
from unitsel.errors import UnitselError
from unitsel.face import canonical
from unitsel.parametric.demo_speaker import DemoSpeaker
from unitsel.parametric.dvm import (
    ENGLISH_PHONEME_TARGETS,
    ENGLISH_TARGETS,
    MANDARIN_TARGETS,
    DynamicVisemeModel,
)
from unitsel.parametric.mouth_geometry import ground_truth_lips
from unitsel.parametric.photo import FRAME_SIZE

ALL_TARGETS = [np.array(v.target) for v in (*MANDARIN_TARGETS.values(), *ENGLISH_TARGETS.values(),
                                            *ENGLISH_PHONEME_TARGETS.values())]
OPEN = np.array(MANDARIN_TARGETS[8].target)  # a
CLOSED = np.array(MANDARIN_TARGETS[1].target)  # b p m


@pytest.fixture(scope="module")
def speaker() -> DemoSpeaker:
    return DemoSpeaker(seed=0)


def run_command(add, argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="corpus-tools")
    add(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.run(args)


# --- the demo speaker -----------------------------------------------------------------------


def test_landmarks_measure_exactly_the_parameters(speaker):
    motion = speaker.motion(100, 25, seed=3)
    for k, params in enumerate(ALL_TARGETS):
        pose, blink = motion.poses[(7 * k) % 100], float(k % 3) / 2
        landmarks = speaker.landmarks_for(params, pose, blink)
        np.testing.assert_allclose(ground_truth_lips(landmarks), params[[2, 1, 3]], atol=1e-5)
        # the jaw parameter is the chin's drop in canonical units
        chin = canonical.apply_transform(canonical.to_canonical_transform(landmarks), landmarks)[8]
        rest = speaker.canonical_landmarks(params * [0, 1, 1, 1, 1])[8]
        assert chin[1] - rest[1] == pytest.approx(params[0], abs=1e-6)


def test_eye_corners_and_nose_do_not_move(speaker):
    """The pose points never move with the mouth or a blink: measurements stay exact."""
    rest = speaker.landmarks_for(OPEN * 0 + MANDARIN_TARGETS[0].target)
    moved = speaker.landmarks_for(OPEN, blink=1.0)
    stable = list(canonical.STABLE_POINTS)
    np.testing.assert_allclose(moved[stable], rest[stable], atol=1e-9)
    gap = moved[[41, 40, 47, 46], 1] - moved[[37, 38, 43, 44], 1]
    assert (gap < 0.15 * (rest[[41, 40, 47, 46], 1] - rest[[37, 38, 43, 44], 1])).all()


def test_mesh_never_folds(speaker):
    """No triangle of the warp mesh turns over for any viseme target, blink or head pose."""

    def signed_areas(points: np.ndarray) -> np.ndarray:
        t = points[speaker.triangles]
        a, b = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]

    reference = np.sign(signed_areas(speaker.mesh_points()))
    assert (reference != 0).all()
    extremes = [np.array([0.35, 0.5, 0.75, 1.05, 0.0]), np.array([0.0, 0.0, 0.15, 0.6, 1.0])]
    poses = speaker.motion(300, 25, seed=1).poses[::30]
    for params in [*ALL_TARGETS, *extremes]:
        for blink in (0.0, 1.0):
            for pose in poses:
                areas = signed_areas(speaker.mesh_points(params, pose, blink))
                folded = (np.sign(areas) != reference) & (np.abs(areas) > 1e-9)
                assert not folded.any(), (params, blink)


def test_open_mouth_shows_teeth_and_closed_lips_do_not(speaker):
    open_frame, open_marks = speaker.frame(OPEN)
    closed_frame, closed_marks = speaker.frame(CLOSED)
    assert open_frame.shape == (FRAME_SIZE[1], FRAME_SIZE[0], 3)
    assert open_frame.dtype == np.uint8

    def mouth_pixels(frame: np.ndarray, marks: np.ndarray) -> np.ndarray:
        import cv2

        mask = np.zeros(frame.shape[:2], np.uint8)
        cv2.fillPoly(mask, [np.round(marks[48:60]).astype(np.int32)], 255)
        return frame[mask > 0].astype(float)

    open_px, closed_px = mouth_pixels(open_frame, open_marks), mouth_pixels(closed_frame,
                                                                          closed_marks)
    brightness = lambda px: px.mean(axis=1)  # noqa: E731
    # teeth: bright and unsaturated; cavity: dark
    teeth = lambda px: (brightness(px) > 180) & (px.max(axis=1) - px.min(axis=1) < 45)  # noqa: E731
    assert teeth(open_px).sum() > 15
    assert (brightness(open_px) < 50).sum() > 30
    assert teeth(closed_px).sum() == 0
    assert (brightness(closed_px) < 50).sum() == 0


def test_render_is_seeded_and_leaves_the_background(speaker):
    track = DynamicVisemeModel("zh").track(text_to_utterance("你好"), fps=25)
    frames = list(speaker.render(track))
    assert len(frames) == track.n_frames
    again = list(DemoSpeaker(seed=0).render(track))
    np.testing.assert_array_equal(frames[10], again[10])
    other = list(speaker.render(track, seed=5))
    assert np.abs(other[10].astype(int) - frames[10]).max() > 0
    # the frame's edges (background, suit) stay the photo's
    still = speaker.frame(MANDARIN_TARGETS[0].target)[0].astype(int)
    edges = (np.s_[:8], np.s_[-8:], np.s_[:, :8], np.s_[:, -8:])
    for frame in frames:
        for edge in edges:
            assert np.abs(frame[edge].astype(int) - still[edge]).mean() < 1.0


def test_motion_has_blinks_and_small_head_motion(speaker):
    motion = speaker.motion(500, 25)  # 20 s
    closed = motion.blinks > 0.9
    onsets = np.flatnonzero(closed[1:] & ~closed[:-1])
    assert 3 <= len(onsets) <= 11  # one every 2-5.5 s
    assert closed.mean() < 0.1
    centre = speaker.rest_landmarks[30]
    moved = np.array([canonical.apply_transform(p, centre) for p in motion.poses])
    assert 0.3 < np.abs(moved - centre).max() < 4.0  # pixels
    still = DemoSpeaker(head_motion=False, blinks=False).motion(50, 25)
    np.testing.assert_array_equal(still.poses, np.tile(np.eye(2, 3), (50, 1, 1)))
    assert not still.blinks.any()


# --- corpus design --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pool() -> list[design.Candidate]:
    candidates, skipped = design.read_pool(design.BUILTIN, "zh", size=800, seed=0)
    assert len(candidates) > 700 and not skipped
    return candidates


def test_greedy_beats_random(pool):
    for n in (10, 40):
        greedy = design.coverage(pool, design.select_greedy(pool, n), "zh").n_covered
        for seed in range(3):
            random = design.coverage(pool, design.select_random(pool, n, seed), "zh").n_covered
            assert greedy > 1.2 * random, (n, seed)


def test_builtin_pool_sentences(pool):
    for candidate in pool[:50]:
        syllables = sum(label in design.get_language("zh").labels("finals") and label != "sil"
                        for label in candidate.labels)
        assert design.MIN_SYLLABLES <= syllables <= design.MAX_SYLLABLES + 1  # erhua adds one
    english = design.builtin_pool("en", 50, seed=2)
    assert len(set(english)) == 50
    grid, everyday = english[::2], english[1::2]  # the two grammars in turn
    assert all(len(s.split()) == 6 and s.split()[0] in design.GRID_GRAMMAR[0] for s in grid)
    assert all(any(s.startswith(p + " ") for p in design.EVERYDAY_GRAMMAR[0]) for s in everyday)


def test_the_english_pool_holds_every_english_phone():
    """GRID's vocabulary has no HH, NG, SH, ZH, ER, OY or UH; the everyday grammar has them,
    and so does the English demo's designed script."""
    from unitsel.text.inventory import get_language

    labels = set(get_language("en").labels())
    pool, _ = design.make_candidates(design.builtin_pool("en", 400, seed=0), "en")
    assert {x for c in pool for x in c.labels} == labels
    script, _ = design.make_candidates(
        demo_corpus.shipped_script("en", demo_corpus.default_sentences("en"), 0), "en")
    assert {x for c in script for x in c.labels} == labels


def test_design_is_deterministic():
    a = design.design_script(design.BUILTIN, 8, "zh", seed=1, pool_size=300)
    b = design.design_script(design.BUILTIN, 8, "zh", seed=1, pool_size=300)
    c = design.design_script(design.BUILTIN, 8, "zh", seed=2, pool_size=300)
    assert a.sentences == b.sentences and len(a.sentences) == 8
    assert a.sentences != c.sentences
    assert a.coverage.n_covered <= a.coverage.n_reachable <= a.coverage.n_possible
    assert "coverage:" in a.coverage.summary()


def test_selection_goes_on_after_full_coverage():
    candidates, _ = design.make_candidates(["妈妈", "妈妈。", "你好", "你好！"], "zh")
    chosen = design.select_greedy(candidates, 4)
    assert sorted(chosen) == [0, 1, 2, 3]
    assert set(chosen[:2]) in ({0, 2}, {1, 3}, {0, 3}, {1, 2})  # one of each first


def test_pool_file_and_errors(tmp_path):
    path = tmp_path / "pool.txt"
    path.write_text("# a comment\n你好\n\n他是老师。\nhello 你好\n你好\n", encoding="utf-8")
    candidates, skipped = design.read_pool(path, "zh")
    assert [c.text for c in candidates] == ["你好", "他是老师。"]
    assert len(skipped) == 1 and "line 5" in skipped[0] and str(path) in skipped[0]
    with pytest.raises(UnitselError, match="no such pool file"):
        design.read_pool(tmp_path / "missing.txt", "zh")
    bad = tmp_path / "bad.txt"
    bad.write_text("hello\n", encoding="utf-8")
    with pytest.raises(UnitselError, match="no sentence"):
        design.read_pool(bad, "zh")


def test_design_command(tmp_path, capsys):
    out = tmp_path / "script.txt"
    assert run_command(add_design_command, ["design-script", "builtin", "-n", "5", "-o",
                                                   str(out), "--pool-size", "200",
                                                   "--per-label"]) == 0
    assert len(out.read_text(encoding="utf-8").splitlines()) == 5
    printed = capsys.readouterr().out
    assert "coverage:" in printed and "per label" in printed
    assert run_command(add_design_command, ["design-script", "builtin", "-n", "3",
                                                   "--lang", "en", "--pool-size", "100"]) == 0
    captured = capsys.readouterr()
    assert len(captured.out.splitlines()) == 3 and "coverage:" in captured.err


# --- the demo corpus ------------------------------------------------------------------------


# the ``demo`` fixture (DEMO_TEXTS through the normal indexer) is in tests/conftest.py


@pytest.mark.data
def test_demo_corpus_files(demo):
    assert demo.build.recordings == len(DEMO_TEXTS) and not demo.build.failures
    assert (demo.recordings_folder / "script.txt").read_text(encoding="utf-8").splitlines() == [
        r.text for r in demo.recordings]
    from unitsel.alignment import read_alignment
    from unitsel.media.video import probe

    for recording in demo.recordings:
        info = probe(recording.video)
        assert (info.width, info.height, info.fps) == (*FRAME_SIZE, 25.0)
        assert info.n_frames == recording.n_frames
        assert (info.audio is not None) == demo.speech == demo_corpus.speech_available()
        utterance = read_alignment(recording.alignment, "zh")
        assert utterance.labels[0] == utterance.labels[-1] == "sil"
        truth = demo_corpus.read_ground_truth(recording.ground_truth)
        assert len(truth["frame"]) == recording.n_frames
        assert truth["inner_height"].min() < 0.02 < 0.15 < truth["inner_height"].max()


@pytest.mark.data
def test_demo_speech_does_not_depend_on_how_many_workers_render(demo, tmp_path):
    """espeak-ng's wave generator keeps state between syntheses, which the binding resets by
    loading the library afresh every time (unitsel.speech.binding): built in this process,
    after other tests spoke (the ``demo`` fixture, no pool), and on a pool of 3 workers that
    share the sentences out, the demo corpus has the same unit times."""
    from unitsel.alignment import read_alignment

    if not demo.speech:
        pytest.skip("espeak-ng speech is not available: the demo corpus is timed without it")
    other = demo_corpus.build_demo_corpus(tmp_path / "corpus", "zh", texts=list(DEMO_TEXTS),
                                          seed=0, workers=3)

    def unit_ends(result) -> list[list[float]]:
        return [[u.end for u in read_alignment(r.alignment, "zh").units]
                for r in result.recordings]

    assert unit_ends(other) == unit_ends(demo)


@pytest.mark.data
def test_indexer_finds_the_face_and_measures_the_ground_truth(demo):
    with Corpus.open(demo.output) as corpus:
        lips = corpus.lips
        found = ~corpus.frame_table["lost"].astype(bool)
        assert found.mean() >= 0.99
        measured, truth = [], []
        for info, recording in zip(corpus.recordings, demo.recordings, strict=True):
            gt = demo_corpus.read_ground_truth(recording.ground_truth)
            truth.append(np.stack([gt["outer_height"], gt["inner_height"], gt["width"]], 1))
            measured.append(lips[info.rows])
        measured, truth = np.concatenate(measured), np.concatenate(truth)
        ok = np.isfinite(measured).all(axis=1)
        assert ok.mean() >= 0.99
        for column, name in enumerate(canonical.LIP_COLUMNS):
            r = np.corrcoef(measured[ok, column], truth[ok, column])[0, 1]
            assert r >= 0.9, (name, r)
        n_units = sum(len(demo_corpus.timed_units(r.text, "zh", False)[0]) for r in
                      demo.recordings)
        assert len(corpus.units) == n_units


def test_demo_recording_without_speech(tmp_path, speaker):
    recording = demo_corpus.render_recording("妈妈", tmp_path / "mama", "zh", 0, False,
                                             speaker)
    from unitsel.media.video import probe

    info = probe(recording.video)
    assert info.audio is None and not recording.has_audio
    expected = text_to_utterance("妈妈")
    assert recording.n_frames == int(np.ceil(expected.end * 25 - 1e-9))


@pytest.mark.data
def test_demo_corpus_command(tmp_path, capsys):
    output = tmp_path / "demo"
    code = run_command(add_demo_corpus_command,
                       ["demo-corpus", "-o", str(output), "--sentences", "1", "--no-speech",
                        "-q"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "1 recording(s)" in printed and "no audio" in printed and "took" in printed
    assert (output / "index.sqlite").is_file()
    assert demo_corpus.recordings_folder(output).is_dir()
    with pytest.raises(UnitselError, match="at least 1"):
        demo_corpus.build_demo_corpus(tmp_path / "x", sentences=0)


def test_recordings_folder_is_next_to_the_corpus():
    assert demo_corpus.recordings_folder(Path("/a/b/demo")) == Path("/a/b/demo.recordings")


def test_background_is_the_speaker_at_rest(speaker):
    shots = list(speaker.background(30, seed=4))
    assert len(shots) == 30
    lips = ground_truth_lips(np.array([marks for _, marks in shots]))
    np.testing.assert_allclose(lips, np.tile(np.array(MANDARIN_TARGETS[0].target)[[2, 1, 3]],
                                             (30, 1)), atol=1e-5)


def test_demo_corpus_refuses_foreign_folders(tmp_path):
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("mine", encoding="utf-8")
    with pytest.raises(UnitselError, match="not a unitsel corpus"):
        demo_corpus.build_demo_corpus(taken, sentences=1, speech=False)
    folder = demo_corpus.recordings_folder(tmp_path / "new")
    folder.mkdir()
    (folder / "holiday.mp4").write_bytes(b"")
    with pytest.raises(UnitselError, match=r"holiday\.mp4"):
        demo_corpus.build_demo_corpus(tmp_path / "new", sentences=1, speech=False)
    assert (folder / "holiday.mp4").exists()


@pytest.mark.data  # the design runs the front end over the 3000 sentences of the pool (~20 s)
@pytest.mark.parametrize("language", ["zh", "en"])
def test_the_shipped_demo_scripts_are_what_the_design_chooses(language):
    from corpus_tools.design import design_script

    shipped = demo_corpus.shipped_script(language, demo_corpus.default_sentences(language), 0)
    designed = design_script("builtin", demo_corpus.default_sentences(language), language, 0)
    assert shipped == designed.sentences, (
        f"regenerate corpus_tools/data/demo_script_{language}.txt with design_script('builtin', "
        f"{demo_corpus.default_sentences(language)}, {language!r}, 0).write(PATH)")
    assert demo_corpus.shipped_script(language, 12, 0) is None
    assert demo_corpus.shipped_script(language, demo_corpus.default_sentences(language), 1) is None


def test_nearly_closed_lips_show_no_specks(speaker):
    """Closing lips squash the mesh's inner-lip triangles; their maps must not sample the photo
    far away (unitsel.render.mesh.MAX_MAGNIFICATION): a newcomer saw dark and orange specks
    flicker along the lips at rest. With no inner mouth painted (opening under 0.004), no pixel
    of the lips' box may be near-black (the closed-lip seam is drawn at 0.45 of the lip colour);
    the unbounded maps left 86 such pixels over these 44 frames."""
    import cv2

    model = DynamicVisemeModel("zh")
    closed = 0
    for seed, text in enumerate(["妈妈不怕，宝宝慢慢吃饭。", "爸爸买了一本书。我们都爱读书。",
                                 "不要把帽子放在门口。"]):
        track = model.track(text_to_utterance(text, "zh"), fps=25)
        motion = speaker.motion(track.n_frames, 25, seed=seed)
        for k in np.flatnonzero(track.values[:, 1] < 0.004):
            image, points = speaker.frame(track.values[k], motion.poses[k], motion.blinks[k])
            (x0, y0), (x1, y1) = points[48:60].min(0).astype(int) - 2, points[48:60].max(
                0).astype(int) + 3
            grey = cv2.cvtColor(image[y0:y1, x0:x1], cv2.COLOR_RGB2GRAY)
            assert (grey < 45).sum() == 0, (text, int(k))
            closed += 1
    assert closed >= 30
