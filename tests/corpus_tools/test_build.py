"""Building corpora from real GRID recordings (corpus_tools.build, the corpus-tools CLI):
frame spans, lip measurements, contiguity, statistics, interrupted and appended builds, and
bad input (DESIGN.md §4, §6)."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from unitsel.corpus import Corpus, recover_interrupted
from unitsel.select.confusion import corpus_trees
from unitsel.select.hardness import corpus_hardness

pytestmark = pytest.mark.data  # real recordings or a corpus build: integration tests

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
GRID = DATA / "grid_s1"

if not GRID.is_dir():
    pytest.skip(f"GRID test data not found at {GRID} (see README.md: Getting the test data)",
                allow_module_level=True)

FPS = 25
TICKS_PER_FRAME = 1000  # GRID .align times are 1/25000 s

# ~18 clips for the statistics: letters m, p and b (so every bilabial has clips of its own),
# plus sentences with other letters.
STATS_CLIPS = ["bbbm1s", "bram5a", "brbm8p", "brim1a", "bwim5s", "lgbm4p", "pbwp6n", "prbp8n",
               "prip2p", "bgwb6p", "sbwb5a", "srab1s", "bbaf3s", "bbal8p", "bbas2p", "bbaz4n",
               "bbie8n", "bbbf6n"]
SMALL_CLIPS = ["bbaf3s", "lgbm4p", "pbwp6n"]


def grid_folder(root: Path, names: list[str]) -> Path:
    """A GRID-layout folder (video/NAME.mpg, align/NAME.align) linking to the shared data."""
    (root / "video").mkdir(parents=True)
    (root / "align").mkdir()
    for name in names:
        (root / "video" / f"{name}.mpg").symlink_to(GRID / "video" / f"{name}.mpg")
        (root / "align" / f"{name}.align").symlink_to(GRID / "align" / f"{name}.align")
    return root


def run_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "corpus_tools", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def tree_hash(path: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(path.iterdir()) if p.is_file()}


def read_align(name: str) -> list[tuple[int, int, str]]:
    lines = (GRID / "align" / f"{name}.align").read_text().split("\n")
    return [(int(a), int(b), w) for a, b, w in (line.split() for line in lines if line.strip())]


@pytest.fixture(scope="module")
def stats_corpus(tmp_path_factory) -> Path:
    from corpus_tools.build import build_corpus, pair_folder

    root = tmp_path_factory.mktemp("stats")
    jobs, failures = pair_folder(grid_folder(root / "in", STATS_CLIPS))
    assert not failures
    result = build_corpus(jobs, "en", root / "CORPUS", show_progress=False)
    assert result.ok and result.recordings == len(STATS_CLIPS)
    return root / "CORPUS"


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> tuple[Path, Path]:
    """(input folder, corpus) of three clips, built through the CLI."""
    root = tmp_path_factory.mktemp("small")
    folder = grid_folder(root / "in", SMALL_CLIPS)
    result = run_cli("build", folder, "--lang", "en", "-o", root / "CORPUS", "-q")
    assert result.returncode == 0, result.stderr
    assert "3 recording(s)" in result.stdout
    return folder, root / "CORPUS"


# --- units -----------------------------------------------------------------------------------


def test_frame_spans_follow_the_align_word_times(stats_corpus):
    with Corpus.open(stats_corpus) as corpus:
        units = corpus.units
        for rec in corpus.recordings:
            name = Path(rec.path).stem
            mine = units[units["recording"] == rec.id]
            for start, end, word in read_align(name):
                # frame k shows the instant (k + 0.5) / 25 s: in ticks, (k + 0.5) * 1000
                expected = {k for k in range(rec.n_frames)
                            if start <= (k + 0.5) * TICKS_PER_FRAME < end}
                inside = mine[(mine["start"] >= start / 25000 - 1e-9)
                              & (mine["end"] <= end / 25000 + 1e-9)]
                if word == "sil":
                    assert inside["label"].tolist() == ["sil"]
                else:
                    assert "sil" not in inside["label"].tolist()
                    assert inside["start"][0] == pytest.approx(start / 25000)
                    assert inside["end"][-1] == pytest.approx(end / 25000)
                covered = set()
                for u in inside[~inside["short"]]:
                    covered |= set(range(u["first_frame"], u["first_frame"] + u["n_frames"]))
                assert covered == expected, (name, word)
                for u in inside[inside["short"]]:  # shorter than a frame: the nearest frame
                    mid = 0.5 * (u["start"] + u["end"]) * FPS
                    assert u["n_frames"] == 1 and abs(u["first_frame"] + 0.5 - mid) <= 0.5


def test_units_tile_each_recording_without_gaps_or_overlaps(stats_corpus):
    with Corpus.open(stats_corpus) as corpus:
        for rec in corpus.recordings:
            u = corpus.units[corpus.units_of(rec.id)]
            assert u["position"].tolist() == list(range(len(u)))
            assert np.allclose(u["start"][1:], u["end"][:-1])
            full = u[~u["short"]]
            assert (full["first_frame"][1:] == full["first_frame"][:-1]
                    + full["n_frames"][:-1]).all()
            assert full["first_frame"][0] == 0


def test_unit_fields(stats_corpus):
    with Corpus.open(stats_corpus) as corpus:
        u = corpus.units
        lips = corpus.lips
        for i in range(0, len(u), 7):
            rows = corpus.frame_rows(i)
            assert u["h_first"][i] == pytest.approx(lips[rows.start, 1])
            assert u["h_last"][i] == pytest.approx(lips[rows.stop - 1, 1])
            assert u["w_mean"][i] == pytest.approx(lips[rows.start:rows.stop, 2].mean(), rel=1e-5)
            assert u["o_mean"][i] == pytest.approx(lips[rows.start:rows.stop, 0].mean(), rel=1e-5)
            assert corpus.context(i)[-1] == (u["label"][i - 1] if u["position"][i] else "sil")
        assert {"B", "P", "M", "sil"} <= set(u["label"].tolist())
        assert (u["kind"][u["label"] == "sil"] == "sil").all()
        assert (u["kind"][u["label"] == "B"] == "consonant").all()
        assert (u["viseme"][u["label"] == "P"] == 3).all()  # Jeffers & Barley b p m
        assert (u["tone"] == 0).all()  # English has no tones
        assert u["usable"].mean() > 0.95


def test_inner_lips_open_in_words_and_close_in_silence(stats_corpus):
    with Corpus.open(stats_corpus) as corpus:
        inner = corpus.raw_lips[:, 1]  # as measured (the tracker, not the normalisation)
        in_words, in_silence = [], []
        for rec in corpus.recordings:
            for start, end, word in read_align(Path(rec.path).stem):
                frames = [rec.first_row + k for k in range(rec.n_frames)
                          if start <= (k + 0.5) * TICKS_PER_FRAME < end]
                (in_silence if word == "sil" else in_words).extend(inner[frames])
        words, silence = np.nanmean(in_words), np.nanmean(in_silence)
        assert words >= 2 * silence, (words, silence)


@pytest.fixture(scope="module")
def measured():
    """A measured GRID recording and its alignment."""
    from corpus_tools.build import RecordingJob, measure, read_recording_alignment

    job = RecordingJob(GRID / "video" / "bbaf3s.mpg", GRID / "align" / "bbaf3s.align")
    return measure(job.video), read_recording_alignment(job, "en"), job


def test_lost_and_unreliable_frames_make_units_unusable(measured):
    from dataclasses import replace

    from corpus_tools.build import unit_clips

    track, utterance, _ = measured
    lost = track.lost.copy()
    lost[30:32] = True
    lips = track.lips.copy()
    lips[30:32] = np.nan
    unreliable = track.unreliable.copy()
    unreliable[50:75] = True
    clips = unit_clips(utterance, replace(track, lost=lost, lips=lips, unreliable=unreliable))
    assert len(clips) == len(utterance)  # kept, not dropped
    for clip in clips:
        frames = set(range(clip.first_frame, clip.first_frame + clip.n_frames))
        if frames & {30, 31}:
            assert not clip.usable and clip.reason.startswith("face lost in")
        elif len(frames & set(range(50, 75))) > clip.n_frames / 2:
            assert not clip.usable and "unreliable" in clip.reason
        else:
            assert clip.usable and clip.reason is None, clip
    assert sum(not c.usable for c in clips) >= 2


def test_frame_centre_rule_and_short_units():
    from corpus_tools.build import frame_span

    centres = (np.arange(10) + 0.5) / 25
    assert frame_span(centres, 0.0, 0.08) == (0, 2, False)  # centres 0.02, 0.06
    assert frame_span(centres, 0.02, 0.06) == (0, 1, False)  # start inclusive, end exclusive
    assert frame_span(centres, 0.061, 0.075) == (1, 1, True)  # no centre inside: nearest
    assert frame_span(centres, 0.081, 0.099) == (2, 1, True)
    assert frame_span(centres, 0.5, 0.6) == (9, 1, True)  # past the last frame


def test_alignment_past_the_video_is_clipped_within_the_tolerance(measured):
    from corpus_tools.build import check_alignment_fits, video_end
    from unitsel.errors import AlignmentError
    from unitsel.synthesis.inputs import AUDIO_TOLERANCE
    from unitsel.text.utterance import Utterance

    track, _, job = measured
    end = video_end(track)
    ok = Utterance.from_labels("en", [("sil", 0.0, end + 0.9 / FPS)])
    assert check_alignment_fits(ok, track, job.alignment) == (ok, None)  # within a frame
    # an audio track 50 ms longer than the video (AAC padding): clipped, with a note
    late = Utterance.from_labels("en", [("sil", 0.0, end - 0.5), ("B", end - 0.5, end - 0.02),
                                        ("sil", end - 0.02, end + 0.05)])
    clipped, note = check_alignment_fits(late, track, job.alignment)
    assert clipped.end == pytest.approx(end) and clipped.labels == late.labels
    assert "clipped" in note and "bbaf3s" in note
    beyond = Utterance.from_labels("en", [("sil", 0.0, end - 0.5), ("B", end - 0.5, end),
                                          ("sil", end, end + 0.05)])
    assert check_alignment_fits(beyond, track, job.alignment)[0].labels == ["sil", "B"]
    far = Utterance.from_labels("en", [("sil", 0.0, end + AUDIO_TOLERANCE + 0.01)])
    with pytest.raises(AlignmentError, match="bbaf3s"):
        check_alignment_fits(far, track, job.alignment)


def _longer_alignment(path: Path, name: str, seconds: float) -> Path:
    """GRID's alignment of ``name`` (a 3 s video) with its last silence ending ``seconds``
    after the video."""
    rows = read_align(name)
    a, _, w = rows[-1]
    rows[-1] = (a, round((3.0 + seconds) * 25000), w)
    path.write_text("".join(f"{a} {b} {w}\n" for a, b, w in rows))
    return path


def test_a_build_clips_an_alignment_50_ms_long_and_refuses_one_2_s_long(tmp_path):
    name = "bbaf3s"
    video = GRID / "video" / f"{name}.mpg"
    short = _longer_alignment(tmp_path / "short.align", name, 0.05)
    result = run_cli("build", video, "--alignment", short, "--lang", "en", "-o",
                     tmp_path / "C", "-q")
    assert result.returncode == 0, result.stderr
    assert "clipped to the video" in result.stderr and "0.050 s after" in result.stderr
    with Corpus.open(tmp_path / "C") as corpus:
        units = corpus.units
        assert units["end"].max() == pytest.approx(3.0)
    long = _longer_alignment(tmp_path / "long.align", name, 2.0)
    result = run_cli("build", video, "--alignment", long, "--lang", "en", "-o",
                     tmp_path / "D", "-q")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "the alignment ends at 5.000 s but the video" in result.stderr
    assert "ends at 3.000 s" in result.stderr
    assert not (tmp_path / "D").exists()


def test_contiguity(stats_corpus):
    with Corpus.open(stats_corpus) as corpus:
        u = corpus.units
        for i in range(len(u) - 1):
            same = u["recording"][i] == u["recording"][i + 1]
            assert corpus.consecutive(i, i + 1) == same
            assert not corpus.consecutive(i + 1, i)
            if same:
                assert corpus.frame_rows(i).stop <= corpus.frame_rows(i + 1).start + 1
        assert not corpus.consecutive(0, 2)


# --- statistics ------------------------------------------------------------------------------


def test_bilabials_are_among_the_hardest_consonants(stats_corpus):
    with Corpus.open(stats_corpus) as corpus:
        h = corpus_hardness(corpus)
        assert {"P", "B", "M"} <= h.estimated
        # Rank among consonants with at least 5 clips: in 18 sentences a label with 3 clips is
        # often one word in one context, which looks alike by construction.
        consonants = sorted((label for label in h.estimated if corpus.coverage[label] >= 5
                             and corpus.units["kind"][corpus.clips_of(label)[0]] == "consonant"),
                            key=lambda label: -h[label])
        assert len(consonants) >= 10, consonants
        ranks = {label: consonants.index(label) for label in ("P", "B", "M")}
        assert max(ranks["P"], ranks["B"]) < 3, (ranks, consonants)
        assert ranks["M"] < len(consonants) / 2, (ranks, consonants)
        others = [h[c] for c in consonants if c not in ranks]
        assert np.mean([h[c] for c in ranks]) > np.mean(others) + 0.1
        assert set(h.estimated) < set(h.values)  # labels without clips keep their defaults
        assert h["HH"] == h.defaults["HH"]


def test_bilabials_merge_together_before_joining_other_consonants(stats_corpus):
    """The bilabials, with the other lip-shaped consonants F and R, form the consonant tree's
    first cluster. (On these 18 recordings, mouth-normalised, B is narrower than P and M by
    ~0.025 against a within-label spread of ~0.03 and joins them only after F and R; on a
    fold corpus of 229 GRID recordings the three merge alone, 0.175 against 0.324.)"""
    with Corpus.open(stats_corpus) as corpus:
        trees = corpus_trees(corpus)
        assert trees.source == "corpus"
        tree = trees.trees["consonants"]
        assert not {"P", "B", "M"} & set(trees.imputed)  # measured, not placed by class
        group = ("P", "B", "M", "F", "R")
        inside = max(tree.distance(a, b) for a in ("P", "B", "M") for b in group)
        outside = min(tree.distance(a, c) for a in ("P", "B", "M") for c in tree.labels
                      if c not in group)
        assert inside < outside, (inside, outside)
        assert tree.distance("P", "M") < min(tree.distance("P", c) for c in tree.labels
                                             if c not in ("P", "M"))
        assert trees.distance("P", "AA") == 1.0  # different trees


def test_shape_ranges_and_coverage(stats_corpus):
    with Corpus.open(stats_corpus) as corpus:
        r = corpus.shape_ranges
        lips = corpus.lips[~corpus.frame_table["lost"]]
        assert r.h_min == pytest.approx(np.nanmin(lips[:, 1]))
        assert r.h_max == pytest.approx(np.nanmax(lips[:, 1]))
        assert r.w_min == pytest.approx(np.nanmin(lips[:, 2]))
        assert r.w_max == pytest.approx(np.nanmax(lips[:, 2]))
        assert 0.3 < r.w_min < r.w_max < 1.2  # canonical units: mouth ~0.6 inter-ocular wide
        assert r.h_max - r.h_min > 0.1
        coverage = corpus.coverage
        assert sum(coverage.values()) == int(corpus.units["usable"].sum())
        assert coverage["M"] >= 3 and "M" not in corpus.few_clips
        assert "ZH" in corpus.few_clips and coverage["ZH"] == 0
        model = corpus.duration_model
        sil = corpus.units["duration"][corpus.units["label"] == "sil"]
        assert model.means["sil"] == pytest.approx(sil.mean())
        assert model.fitted_on == len(corpus.units)


# --- the CLI: build, info, report, workers, append, interruption -----------------------------


def test_info_and_report(small, tmp_path):
    _, corpus = small
    info = run_cli("info", corpus)
    assert info.returncode == 0, info.stderr
    for needle in ("recordings: 3", "frames: 225", "usable clips per label", "fewer than 3",
                   "hardness", "confusion tree consonants", "confusion tree vowels"):
        assert needle in info.stdout
    report = run_cli("report", corpus, "-o", tmp_path / "report")
    assert report.returncode == 0, report.stderr
    pngs = sorted(p.name for p in (tmp_path / "report").glob("*.png"))
    assert pngs == ["hardness.png", "lips_0_bbaf3s.png", "trees.png", "unit_counts.png"]
    for name in pngs:
        data = (tmp_path / "report" / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000
    assert (tmp_path / "report" / "index.html").is_file()


#: Meta keys that say when a corpus was written, not what it holds.
WHEN_WRITTEN = ("created", "updated")


def corpus_content(path: Path) -> dict:
    """Everything a corpus holds: every row of every table of its index (the meta table less
    :data:`WHEN_WRITTEN`) and every array file, byte for byte."""
    import sqlite3

    db = sqlite3.connect(path / "index.sqlite")
    try:
        tables = [name for (name,) in db.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")]
        content: dict = {table: db.execute(f"SELECT * FROM {table} ORDER BY 1").fetchall()
                         for table in tables}
    finally:
        db.close()
    content["meta"] = [row for row in content["meta"] if row[0] not in WHEN_WRITTEN]
    for array in sorted(path.glob("*.npy")):
        content[array.name] = hashlib.sha256(array.read_bytes()).hexdigest()
    return content


def test_two_workers_give_the_same_corpus(small, tmp_path):
    folder, corpus = small
    out = tmp_path / "W2"
    result = run_cli("build", folder, "--lang", "en", "-o", out, "--workers", "2", "-q")
    assert result.returncode == 0, result.stderr
    one, two = corpus_content(corpus), corpus_content(out)
    assert one.keys() == two.keys() and {"patches.npy", "units", "frames"} <= one.keys()
    for name in one:
        assert one[name] == two[name], f"{name} differs between 1 and 2 workers"


def test_a_dask_local_cluster_gives_the_same_corpus(small, tmp_path):
    pytest.importorskip("distributed", reason="Dask distributed (the 'dask' extra) is needed")
    folder, corpus = small
    out = tmp_path / "D"
    result = run_cli("build", folder, "--lang", "en", "-o", out, "--dask", "--workers", "2",
                     "-q")
    assert result.returncode == 0, result.stderr
    assert corpus_content(out) == corpus_content(corpus)
    unreachable = run_cli("build", folder, "--lang", "en", "-o", tmp_path / "E",
                          "--scheduler", "tcp://127.0.0.1:9", "-q", timeout=120)
    assert unreachable.returncode == 2, unreachable.stderr
    assert "Dask scheduler tcp://127.0.0.1:9" in unreachable.stderr
    assert "Traceback" not in unreachable.stderr and not (tmp_path / "E").exists()


def test_pairs_on_the_command_line(tmp_path):
    name = SMALL_CLIPS[1]
    out = tmp_path / "C"
    result = run_cli("build", GRID / "video" / f"{name}.mpg", "--alignment",
                     GRID / "align" / f"{name}.align", GRID / "video" / "bbaf3s.mpg",
                     "--alignment", GRID / "align" / "bbaf3s.align", "--lang", "en", "-o", out,
                     "-q")
    assert result.returncode == 0, result.stderr
    with Corpus.open(out) as corpus:
        assert [Path(r.path).stem for r in corpus.recordings] == [name, "bbaf3s"]
        assert Path(corpus.recordings[0].alignment_path).name == f"{name}.align"
    mismatch = run_cli("build", GRID / "video" / f"{name}.mpg", "--lang", "en", "-o", out)
    assert mismatch.returncode == 2 and "--alignment" in mismatch.stderr
    assert "Traceback" not in mismatch.stderr


def test_killed_build_leaves_the_existing_corpus(small, tmp_path):
    _, corpus = small
    existing = tmp_path / "CORPUS"
    shutil.copytree(corpus, existing)
    before = tree_hash(existing)
    names = sorted(p.stem for p in (GRID / "video").glob("*.mpg"))[:40]
    folder = grid_folder(tmp_path / "in", names)
    proc = subprocess.Popen([sys.executable, "-m", "corpus_tools", "build", str(folder),
                             "--lang", "en", "-o", str(existing), "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 120
        grown = False
        while time.time() < deadline and proc.poll() is None:
            tmp = list(tmp_path.glob(".CORPUS.tmp-*/patches.npy"))
            if tmp and tmp[0].stat().st_size > 4 * 75 * 20_000:  # a few recordings written
                grown = True
                break
            time.sleep(0.05)
        assert grown and proc.poll() is None, "the build finished before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert tree_hash(existing) == before
    Corpus.open(existing).close()
    leftovers = list(tmp_path.glob(".CORPUS.tmp-*"))
    assert leftovers  # the killed build's temporary directory ...
    recover_interrupted(existing)  # ... which the next build tidies away
    assert not list(tmp_path.glob(".CORPUS.tmp-*"))
    assert tree_hash(existing) == before


def test_rebuild_replaces_and_append_extends(small, tmp_path):
    _, corpus = small
    out = tmp_path / "C"
    shutil.copytree(corpus, out)
    name = "sbwb5a"
    extra = grid_folder(tmp_path / "extra", [name])
    result = run_cli("build", extra, "--lang", "en", "-o", out, "--append", "-q")
    assert result.returncode == 0, result.stderr
    with Corpus.open(corpus) as old, Corpus.open(out) as new:
        assert len(new.recordings) == 4 and Path(new.recordings[3].path).stem == name
        assert new.units[: old.n_units].tobytes() == old.units.tobytes()
        assert new.units["id"].tolist() == list(range(new.n_units))
        np.testing.assert_array_equal(new.patches[: old.n_frames], old.patches)
        # the old recordings keep their normalisation; the new one is offset against the
        # reference the corpus already had (corpus_tools.normalise)
        np.testing.assert_array_equal(new.landmarks[: old.n_frames], old.landmarks)
        np.testing.assert_array_equal(new.mouth_reference.rest, old.mouth_reference.rest)
        assert new.recordings[3].rest_source == "silence"
        silent = [r for i in new.units_of(3) if new.units["label"][i] == "sil"
                  for r in new.frame_rows(int(i))]
        rest = new.raw_landmarks[silent, 48:68]
        moved = np.nanmedian(rest - new.mouth_offset(3), axis=0) - old.mouth_reference.rest
        assert np.abs(moved[:, 0]).max() < 0.02 and abs(moved[:, 1].mean()) < 0.01, moved
        assert sum(new.coverage.values()) > sum(old.coverage.values())
        assert not new.consecutive(old.n_units - 1, old.n_units)
    again = run_cli("build", extra, "--lang", "en", "-o", out, "--append", "-q")
    assert again.returncode == 2 and "already in the corpus" in again.stderr
    assert len(list(tmp_path.glob(".C.*"))) == 0
    # A plain build replaces the corpus.
    result = run_cli("build", extra, "--lang", "en", "-o", out, "-q")
    assert result.returncode == 0, result.stderr
    with Corpus.open(out) as new:
        assert len(new.recordings) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["C", "extra"]


# --- bad input -------------------------------------------------------------------------------


def make_faceless_video(path: Path, frames: int = 30) -> None:
    import av

    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=FPS)
        stream.width, stream.height, stream.pix_fmt = 160, 128, "yuv420p"
        rng = np.random.default_rng(0)
        for _ in range(frames):
            image = np.full((128, 160, 3), 128, np.uint8)
            image[::8] = rng.integers(0, 255, (16, 160, 3), dtype=np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


def test_bad_inputs_are_reported_per_recording_and_nothing_is_written(tmp_path):
    good = "bbaf3s"
    inputs = tmp_path / "in"
    inputs.mkdir()
    pairs: list[tuple[Path, Path]] = []

    def add(video: Path, align_text: str | None = None, align_from: str | None = None,
            suffix: str = ".align") -> None:
        align = video.with_suffix(suffix)
        if align_text is not None:
            align.write_text(align_text)
        else:
            shutil.copyfile(GRID / "align" / f"{align_from}.align", align)
        pairs.append((video, align))

    ok = inputs / "good.mpg"
    shutil.copyfile(GRID / "video" / f"{good}.mpg", ok)
    add(ok, align_from=good)
    text = inputs / "notvideo.mpg"
    text.write_text("this is not a video\n" * 100)
    add(text, align_from=good)
    truncated = inputs / "truncated.mpg"
    truncated.write_bytes((GRID / "video" / f"{good}.mpg").read_bytes()[:60_000])
    add(truncated, align_from=good)
    too_long = inputs / "toolong.mpg"
    shutil.copyfile(GRID / "video" / f"{good}.mpg", too_long)
    add(too_long, align_text="0 17750 sil\n17750 22500 bin\n22500 150000 sil\n")
    bad_label = inputs / "badlabel.mpg"
    shutil.copyfile(GRID / "video" / f"{good}.mpg", bad_label)
    add(bad_label, align_text="0 1000000 sil\n1000000 2000000 QQ\n2000000 29000000 sil\n",
        suffix=".lab")
    faceless = inputs / "noface.mp4"
    make_faceless_video(faceless)
    add(faceless, align_text="0 10000 sil\n10000 20000 bin\n20000 25000 sil\n")

    args = []
    for video, align in pairs:
        args += [video, "--alignment", align]
    out = tmp_path / "C"
    result = run_cli("build", *args, "--lang", "en", "-o", out, "-q")
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    # the alignments are read first: the bad label fails the build before any video is read,
    # one failure on one line naming the recording and the reason
    assert lines[0].startswith("corpus-tools build: error: ") and len(lines) == 1, lines
    assert "badlabel.mpg" in lines[0] and "QQ" in lines[0] and "nothing was written" in lines[0]

    def reason(name: str) -> str:
        found = [line for line in lines if name in line]
        assert found, (name, result.stderr)
        return " ".join(found).lower()

    assert not out.exists() and not list(tmp_path.glob(".C.*"))
    # with good alignments, every recording is measured and every failure listed
    args = []
    for video, align in pairs:
        if video.name != "badlabel.mpg":
            args += [video, "--alignment", align]
    result = run_cli("build", *args, "--lang", "en", "-o", out, "-q")
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.splitlines()
    assert lines[0].startswith("corpus-tools build: error: 4 of 5 recordings could not be "
                               "indexed, so nothing was written"), result.stderr
    assert "6.000 s" in reason("toolong") and "ends" in reason("toolong")
    assert "notvideo.mpg" in reason("notvideo")
    assert "truncated.mpg" in reason("truncated")
    assert "face" in reason("noface")
    assert "good.mpg" not in result.stderr
    assert not out.exists() and not list(tmp_path.glob(".C.*"))  # no partial corpus


def test_user_errors_exit_2_without_traceback(tmp_path):
    (tmp_path / "empty").mkdir()
    cases = [
        (("build", tmp_path / "empty", "--lang", "en", "-o", tmp_path / "C"), "no recordings"),
        (("build", tmp_path / "nothing.mp4", "--alignment", tmp_path / "x.align", "--lang",
          "en", "-o", tmp_path / "C"), "nothing.mp4"),
        (("info", tmp_path / "empty"), "not a unitsel corpus"),
        (("report", tmp_path / "missing", "-o", tmp_path / "r"), "no such corpus"),
    ]
    for args, needle in cases:
        result = run_cli(*args)
        assert result.returncode == 2, (args, result.stderr)
        assert "Traceback" not in result.stderr
        assert needle in result.stderr, (args, result.stderr)
        assert result.stderr.startswith(f"corpus-tools {args[0]}: error:")
    assert not (tmp_path / "C").exists()


def test_python_m_corpus_tools_is_the_cli():
    from corpus_tools import cli

    result = run_cli("--help")
    assert result.returncode == 0
    assert cli.build_parser().format_help().split("\n")[0] in result.stdout


def test_stored_paths_are_normalised_and_speaker_chooses_the_tiers(tmp_path):
    # an MFA-style two-speaker TextGrid built from GRID's word alignment, given through a path
    # with "..": the corpus stores /.../rec.mpg, not /.../x/../rec.mpg
    from praatio import textgrid as praat

    from corpus_tools.build import RecordingJob, build_corpus
    from unitsel.alignment import read_alignment

    utterance = read_alignment(GRID / "align" / "bbaf3s.align", "en")
    phones = [(u.start, u.end, u.label) for u in utterance.units if u.label != "sil"]
    grid = praat.Textgrid(0, utterance.end)
    grid.addTier(praat.IntervalTier("S1 - phones", phones, 0, utterance.end))
    grid.addTier(praat.IntervalTier("S2 - phones", phones[:1], 0, utterance.end))
    textgrid = tmp_path / "rec.TextGrid"
    grid.save(str(textgrid), format="long_textgrid", includeBlankSpaces=True)
    (tmp_path / "x").mkdir()
    (tmp_path / "rec.mpg").symlink_to(GRID / "video" / "bbaf3s.mpg")
    job = RecordingJob(tmp_path / "x" / ".." / "rec.mpg", tmp_path / "x" / ".." / textgrid.name,
                       speaker="S1")
    result = build_corpus([job], "en", tmp_path / "CORPUS", show_progress=False)
    assert result.ok
    with Corpus.open(tmp_path / "CORPUS") as corpus:
        (recording,) = corpus.recordings
        assert recording.path == str(tmp_path / "rec.mpg")
        assert corpus.n_units == len(utterance.units)
    done = run_cli("build", tmp_path / "rec.mpg", "--alignment", textgrid, "--lang", "en",
                   "-o", tmp_path / "C2", "-q")
    assert done.returncode == 2 and "--speaker NAME" in done.stderr
    assert "'S1'" in done.stderr and "'S2'" in done.stderr


def test_one_bad_recording_writes_nothing_unless_keep_going(tmp_path):
    args = []
    for name in ("bbaf3s", "lgbm4p"):
        args += [GRID / "video" / f"{name}.mpg", "--alignment", GRID / "align" / f"{name}.align"]
    bad = _longer_alignment(tmp_path / "bad.align", "pbwp6n", 2.0)
    args += [GRID / "video" / "pbwp6n.mpg", "--alignment", bad]
    out = tmp_path / "C"
    result = run_cli("build", *args, "--lang", "en", "-o", out, "-q")
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "pbwp6n.mpg" in result.stderr and "nothing was written" in result.stderr
    assert not out.exists() and not list(tmp_path.glob(".C.*"))

    result = run_cli("build", *args, "--keep-going", "--lang", "en", "-o", out, "-q")
    assert result.returncode == 0, result.stderr
    assert "2 recording(s)" in result.stdout
    assert "1 of 3 recordings could not be indexed" in result.stderr
    assert "pbwp6n.mpg" in result.stderr and "the alignment ends at 5.000 s" in result.stderr
    with Corpus.open(out) as corpus:
        assert sorted(Path(r.path).stem for r in corpus.recordings) == ["bbaf3s", "lgbm4p"]


def test_keep_going_with_nothing_indexable_exits_2(tmp_path):
    bad = _longer_alignment(tmp_path / "bad.align", "pbwp6n", 2.0)
    result = run_cli("build", GRID / "video" / "pbwp6n.mpg", "--alignment", bad, "--keep-going",
                     "--lang", "en", "-o", tmp_path / "C", "-q")
    assert result.returncode == 2 and "nothing was written" in result.stderr, result.stderr
    assert not (tmp_path / "C").exists()


def test_a_mistyped_scheduler_address_is_one_line(small, tmp_path):
    """``http://`` is no Dask address scheme: distributed raises ValueError, not OSError."""
    pytest.importorskip("distributed", reason="Dask distributed (the 'dask' extra) is needed")
    folder, _ = small
    bad = run_cli("build", folder, "--lang", "en", "-o", tmp_path / "E",
                  "--scheduler", "http://127.0.0.1:8786", "-q", timeout=120)
    assert bad.returncode == 2, bad.stderr
    assert "http://127.0.0.1:8786" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "E").exists()
    both = run_cli("build", folder, "--lang", "en", "-o", tmp_path / "F", "--dask",
                   "--scheduler", "tcp://127.0.0.1:9", "-q")
    assert both.returncode == 2 and "not allowed with" in both.stderr, both.stderr
