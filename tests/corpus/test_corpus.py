"""The corpus format (unitsel.corpus): writer/reader round trip, read-only access from several
processes, schema versions and damaged corpora (DESIGN.md §6)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from unitsel.corpus import (
    INDEX_FILE,
    PATCHES_FILE,
    SCHEMA_VERSION,
    AudioSource,
    Corpus,
    CorpusWriter,
    UnitClip,
    recover_interrupted,
)
from unitsel.errors import UnitselError
from unitsel.select.confusion import corpus_trees
from unitsel.select.hardness import corpus_hardness

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
GRID = DATA / "grid_s1"
PATCH = (6, 8)


# --- a small written corpus (exact arrays, no video needed) -----------------------------------


@dataclass
class Track:
    """A measured recording with known values (what corpus_tools.measure hands the writer)."""

    path: str
    n: int
    seed: int
    fps: float = 25.0
    width: int = 360
    height: int = 288
    audio: AudioSource | None = None
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        n = self.n
        self.times = np.arange(n) / self.fps
        self.landmarks = rng.uniform(0, 300, (n, 68, 2)).astype(np.float32)
        self.canonical = rng.normal(0, 1, (n, 68, 2)).astype(np.float32)
        self.to_canonical = rng.normal(0, 1, (n, 2, 3)).astype(np.float32)
        self.lips = rng.uniform(0, 0.3, (n, 3)).astype(np.float32)
        self.lost = np.zeros(n, bool)
        self.lost[2] = True
        self.lips[2] = np.nan
        self.unreliable = np.zeros(n, bool)
        self.unreliable[3] = True
        self.patches = rng.integers(0, 256, (n, *PATCH, 3), dtype=np.uint8)
        self.masks = rng.integers(0, 256, (n, *PATCH), dtype=np.uint8)


def clips_for(track: Track, labels: list[str]) -> list[UnitClip]:
    """Units of two frames each, context from the label list."""
    out = []
    padded = ["sil", "sil", *labels, "sil", "sil"]
    for i, label in enumerate(labels):
        f = 2 * i
        inner = track.lips[f:f + 2, 1]
        out.append(UnitClip(
            position=i, label=label, kind="sil" if label == "sil" else "consonant",
            viseme=0, tone=None, context=(padded[i], padded[i + 1], padded[i + 3],
                                          padded[i + 4]),
            start=f / 25, end=(f + 2) / 25, first_frame=f, n_frames=2, short=False,
            h_first=float(inner[0]), h_last=float(inner[1]), h_mean=float(np.mean(inner)),
            w_first=0.6, w_last=0.6, w_mean=0.6, o_first=0.2, o_last=0.2, o_mean=0.2,
            usable=f != 2, reason=None if f != 2 else "face lost"))
    return out


def tree_hash(path: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(path.iterdir()) if p.is_file()}


def write_corpus(out: Path, tracks, label_lists, append: bool = False) -> Path:
    from corpus_tools.stats import corpus_statistics

    with CorpusWriter(out, "en", PATCH, {"pixels_per_unit": 40.0}, append=append) as writer:
        for track, labels in zip(tracks, label_lists, strict=True):
            writer.add_recording(track, clips_for(track, labels), alignment_path="a.align")
        partial = writer.open_partial()
        writer.write_stats(corpus_statistics(partial))
        partial.close()
        writer.commit()
    return out


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> tuple[Path, list[Track]]:
    out = tmp_path_factory.mktemp("format") / "CORPUS"
    tracks = [Track("rec0.mp4", 10, 0, audio=AudioSource("rec0.mp4", 1, 0.02, 44100, 1),
                    notes=["one note"]),
              Track("rec1.mp4", 8, 1)]
    write_corpus(out, tracks, [["sil", "B", "P", "M", "sil"], ["sil", "M", "B", "sil"]])
    return out, tracks


def test_round_trip_is_exact(small):
    path, tracks = small
    with Corpus.open(path) as corpus:
        assert corpus.language == "en"
        assert corpus.schema_version == SCHEMA_VERSION
        assert corpus.patch_shape == PATCH
        assert corpus.patch_geometry == {"pixels_per_unit": 40.0}
        assert [r.path for r in corpus.recordings] == ["rec0.mp4", "rec1.mp4"]
        r0, r1 = corpus.recordings
        assert (r0.first_row, r0.n_frames, r1.first_row, r1.n_frames) == (0, 10, 10, 8)
        assert r0.audio == AudioSource("rec0.mp4", 1, 0.02, 44100, 1) and r1.audio is None
        assert r0.notes == ("one note",) and r0.alignment_path == "a.align"
        assert corpus.n_frames == 18
        np.testing.assert_array_equal(corpus.patches[:10], tracks[0].patches)
        np.testing.assert_array_equal(corpus.patches[10:], tracks[1].patches)
        np.testing.assert_array_equal(corpus.masks[10:], tracks[1].masks)
        np.testing.assert_array_equal(corpus.landmarks[:10], tracks[0].canonical)
        np.testing.assert_array_equal(corpus.raw_landmarks[10:], tracks[1].canonical)
        # not normalised (written without offsets): zero offset, raw lips = lips
        assert [r.rest_source for r in corpus.recordings] == ["none", "none"]
        assert not corpus.mouth_offsets.any() and corpus.mouth_reference is None
        np.testing.assert_array_equal(corpus.raw_lips, corpus.lips)
        np.testing.assert_array_equal(corpus.image_landmarks[10:], tracks[1].landmarks)
        np.testing.assert_allclose(corpus.transforms[:10], tracks[0].to_canonical)
        lips = corpus.lips
        assert np.isnan(lips[2]).all()  # a lost frame: NULL in SQLite, NaN again here
        np.testing.assert_allclose(np.delete(lips[:10], 2, axis=0),
                                   np.delete(tracks[0].lips, 2, axis=0))
        table = corpus.frame_table
        assert table["lost"].tolist() == [k == 2 for k in range(10)] + [k == 2 for k in range(8)]
        assert table["unreliable"][3] and table["unreliable"][13]
        assert table["unreliable"].sum() == 2
        np.testing.assert_allclose(table["time"][10:], tracks[1].times)

        units = corpus.units
        assert units["label"].tolist() == ["sil", "B", "P", "M", "sil", "sil", "M", "B", "sil"]
        assert units["id"].tolist() == list(range(9))
        assert units["recording"].tolist() == [0] * 5 + [1] * 4
        assert units["position"].tolist() == [0, 1, 2, 3, 4, 0, 1, 2, 3]
        assert units["row"].tolist() == [0, 2, 4, 6, 8, 10, 12, 14, 16]
        assert corpus.context(1) == {-2: "sil", -1: "sil", 1: "P", 2: "M"}
        assert corpus.context(8) == {-2: "M", -1: "B", 1: "sil", 2: "sil"}
        assert corpus.reasons == {1: "face lost", 6: "face lost"}
        assert not units["usable"][1] and not units["usable"][6]
        assert corpus.clips_of("B").tolist() == [7]  # unit 1 is unusable
        assert corpus.clips_of("B", usable_only=False).tolist() == [1, 7]
        assert corpus.clips_of("ZH").tolist() == []


def test_arrays_are_read_only_memory_maps_without_pickle(small):
    path, _ = small
    with Corpus.open(path) as corpus:
        for array in (corpus.patches, corpus.masks, corpus.landmarks, corpus.image_landmarks):
            assert isinstance(array, np.memmap) and array.mode == "r"
            assert array.dtype != object
            with pytest.raises(ValueError):
                array[0] = 0
    for name in ("patches.npy", "masks.npy", "landmarks.npy", "image_landmarks.npy"):
        np.load(path / name, allow_pickle=False)  # plain arrays, loadable without pickle
    assert not any(p.suffix in (".pkl", ".pickle") for p in path.iterdir())


def test_clip_frames_and_consecutive(small):
    path, tracks = small
    with Corpus.open(path) as corpus:
        clip = corpus.frames(7)
        assert clip.rows == range(14, 16) and len(clip) == 2
        np.testing.assert_array_equal(clip.patches, tracks[1].patches[4:6])
        np.testing.assert_array_equal(clip.mouth, tracks[1].canonical[4:6, 48:68])
        np.testing.assert_allclose(clip.times, tracks[1].times[4:6])
        assert corpus.consecutive(0, 1) and corpus.consecutive(7, 8)
        assert not corpus.consecutive(4, 5)  # the last unit of one recording, the first of next
        assert not corpus.consecutive(1, 0) and not corpus.consecutive(0, 2)
        assert not corpus.consecutive(8, 9)


def test_statistics_are_stored_with_the_corpus(small):
    path, _ = small
    with Corpus.open(path) as corpus:
        assert corpus.coverage["M"] == 1 and corpus.coverage["B"] == 1
        assert corpus.coverage["ZH"] == 0 and "ZH" in corpus.few_clips
        assert "sil" not in corpus.few_clips  # 4 usable silences
        assert corpus_hardness(corpus).estimated == {"sil"}  # the only label with 3 clips
        assert corpus_hardness(corpus)["B"] == corpus_hardness(corpus).defaults["B"]
        ranges = corpus.shape_ranges
        lips = corpus.lips
        assert ranges.h_min == pytest.approx(float(np.nanmin(lips[:, 1])))
        assert ranges.w_max == pytest.approx(float(np.nanmax(lips[:, 2])))
        assert corpus.duration_model.language == "en"
        assert corpus.duration_model.means["sil"] == pytest.approx(0.08)
        assert set(corpus_trees(corpus).trees) == {"consonants", "vowels"}
        assert corpus.stats["counts"]["lost_frames"] == 2


def test_corpus_opens_in_two_processes_at_once(small, tmp_path):
    path, _ = small
    script = textwrap.dedent("""
        import sys, time
        from pathlib import Path
        from unitsel.corpus import Corpus
        corpus = Corpus.open(sys.argv[1])
        Path(sys.argv[2]).write_text("open")
        deadline = time.time() + 60
        while not Path(sys.argv[3]).exists() and time.time() < deadline:
            time.sleep(0.02)
        print(int(corpus.patches.sum()), corpus.n_units, int(corpus.frame_table["row"].sum()))
        corpus.close()
    """)
    a, b = tmp_path / "a", tmp_path / "b"
    procs = [subprocess.Popen([sys.executable, "-c", script, str(path), str(me), str(other)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for me, other in ((a, b), (b, a))]
    results = [p.communicate(timeout=120) for p in procs]
    for p, (_, err) in zip(procs, results, strict=True):
        assert p.returncode == 0, err
    assert results[0][0] == results[1][0] and results[0][0].strip()
    with Corpus.open(path) as corpus:
        assert results[0][0].split()[0] == str(int(corpus.patches.sum()))


def test_reader_never_writes(small):
    path, _ = small
    before = tree_hash(path)
    with Corpus.open(path) as corpus, pytest.raises(sqlite3.OperationalError, match="readonly"):
        corpus._db.execute("UPDATE meta SET value = 'x' WHERE key = 'language'")
    assert tree_hash(path) == before


@pytest.mark.parametrize("version", [SCHEMA_VERSION + 1, SCHEMA_VERSION - 1])
def test_schema_version_mismatch_says_what_to_do(small, tmp_path, version):
    path, _ = small
    copy = tmp_path / "old"
    shutil.copytree(path, copy)
    with sqlite3.connect(copy / INDEX_FILE) as db:
        db.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(version),))
    with pytest.raises(UnitselError) as info:
        Corpus.open(copy)
    message = str(info.value)
    assert f"schema version {version}" in message
    assert f"reads schema version {SCHEMA_VERSION}" in message
    assert "rebuild" in message and str(copy) in message
    assert ("newer" if version > SCHEMA_VERSION else "older") in message


def test_not_a_corpus_and_damaged_corpora(small, tmp_path):
    path, _ = small
    with pytest.raises(UnitselError, match="no such corpus"):
        Corpus.open(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(UnitselError, match="not a unitsel corpus"):
        Corpus.open(tmp_path / "empty")
    (tmp_path / "file").write_text("x")
    with pytest.raises(UnitselError, match="is a file"):
        Corpus.open(tmp_path / "file")
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / INDEX_FILE).write_text("this is not sqlite " * 100)
    with pytest.raises(UnitselError, match="cannot read the corpus index"):
        Corpus.open(junk)

    no_patches = tmp_path / "no_patches"
    shutil.copytree(path, no_patches)
    (no_patches / PATCHES_FILE).unlink()
    with pytest.raises(UnitselError, match=r"patches\.npy is missing"):
        Corpus.open(no_patches)

    truncated = tmp_path / "truncated"
    shutil.copytree(path, truncated)
    data = (truncated / PATCHES_FILE).read_bytes()
    (truncated / PATCHES_FILE).write_bytes(data[: len(data) // 2])
    with pytest.raises(UnitselError, match=r"patches\.npy"):
        Corpus.open(truncated)

    pickled = tmp_path / "pickled"
    shutil.copytree(path, pickled)
    np.save(pickled / PATCHES_FILE, np.array([{"x": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(UnitselError, match=r"patches\.npy"):
        Corpus.open(pickled)  # an object array is refused, never unpickled


def test_writer_refuses_to_replace_something_that_is_not_a_corpus(tmp_path):
    precious = tmp_path / "precious"
    precious.mkdir()
    (precious / "thesis.tex").write_text("do not delete")
    with pytest.raises(UnitselError, match="not a unitsel corpus"):
        CorpusWriter(precious, "en", PATCH)
    assert (precious / "thesis.tex").read_text() == "do not delete"
    assert not list(tmp_path.glob(".precious.tmp-*"))
    with pytest.raises(UnitselError, match="no corpus to append to"):
        CorpusWriter(tmp_path / "nothing", "en", PATCH, append=True)


def test_failed_write_leaves_the_existing_corpus(small, tmp_path):
    path, tracks = small
    copy = tmp_path / "C"
    shutil.copytree(path, copy)
    before = tree_hash(copy)
    with pytest.raises(RuntimeError), CorpusWriter(copy, "en", PATCH) as writer:
        writer.add_recording(tracks[0], clips_for(tracks[0], ["sil", "B"]))
        raise RuntimeError("killed")
    assert tree_hash(copy) == before
    assert not list(tmp_path.glob(".C.tmp-*"))


def test_append_keeps_old_rows_and_continues_ids(small, tmp_path):
    path, _ = small
    copy = tmp_path / "C"
    shutil.copytree(path, copy)
    extra = Track("rec2.mp4", 6, 2)
    write_corpus(copy, [extra], [["sil", "sil", "P"]], append=True)
    with Corpus.open(path) as old, Corpus.open(copy) as new:
        assert [r.path for r in new.recordings] == ["rec0.mp4", "rec1.mp4", "rec2.mp4"]
        assert new.recordings[2].first_row == 18 and new.n_frames == 24
        assert new.units[:9].tobytes() == old.units.tobytes()  # (NaN-safe comparison)
        assert new.units["id"][9:].tolist() == [9, 10, 11]
        np.testing.assert_array_equal(new.patches[:18], old.patches)
        np.testing.assert_array_equal(new.patches[18:], extra.patches)
        assert new.coverage["P"] == old.coverage["P"] + 1
        assert new.consecutive(9, 10) and not new.consecutive(8, 9)
    with pytest.raises(UnitselError, match="already in the corpus"):
        write_corpus(copy, [extra], [["sil"]], append=True)


def test_recover_interrupted_build(small, tmp_path):
    path, _ = small
    out = tmp_path / "C"
    shutil.copytree(path, out)
    stale = tmp_path / ".C.tmp-dead"
    stale.mkdir()
    (stale / "BUILDING").write_text("999999999\n")  # no such process
    running = tmp_path / ".C.tmp-live"
    running.mkdir()
    (running / "BUILDING").write_text(f"{os.getppid()}\n")  # a live process: left alone
    done = recover_interrupted(out)
    assert not stale.exists() and running.exists()
    assert any("interrupted build" in line for line in done)
    # Killed between "old corpus aside" and "new corpus in": the old one comes back.
    aside = tmp_path / ".C.old-1234"
    os.replace(out, aside)
    with pytest.raises(UnitselError, match="interrupted"):
        Corpus.open(out)
    recover_interrupted(out)
    assert out.is_dir() and not aside.exists()
    Corpus.open(out).close()


def test_mandarin_units_keep_tone_and_kind(tmp_path):
    from corpus_tools.stats import corpus_statistics

    track = Track("zh.mp4", 8, 5)
    items = [("sil", "sil", None), ("n", "initial", None), ("i", "final", 3),
             ("h", "initial", None)]
    clips = []
    for i, (label, kind, tone) in enumerate(items):
        ctx = tuple(items[j][0] if 0 <= j < len(items) else "sil" for j in (i - 2, i - 1,
                                                                             i + 1, i + 2))
        clips.append(UnitClip(i, label, kind, 0, tone, ctx, 2 * i / 25, (2 * i + 2) / 25, 2 * i,
                              2, False, 0.1, 0.1, 0.1, 0.6, 0.6, 0.6, 0.2, 0.2, 0.2))
    with CorpusWriter(tmp_path / "ZH", "zh", PATCH) as writer:
        writer.add_recording(track, clips)
        partial = writer.open_partial()
        writer.write_stats(corpus_statistics(partial))
        partial.close()
        writer.commit()
    with Corpus.open(tmp_path / "ZH") as corpus:
        assert corpus.language == "zh"
        assert corpus.units["tone"].tolist() == [0, 0, 3, 0]
        assert corpus.units["kind"].tolist() == ["sil", "initial", "final", "initial"]
        assert corpus.context(2) == {-2: "sil", -1: "n", 1: "h", 2: "sil"}
        assert set(corpus_trees(corpus).trees) == {"initials", "finals"}
        assert corpus.coverage["zh"] == 0 and "iii" in corpus.few_clips
    with pytest.raises(UnitselError, match="'zh' corpus"):
        CorpusWriter(tmp_path / "ZH", "en", PATCH, append=True)


def test_normalise_offsets_the_mouth_and_keeps_the_measured_values(tmp_path):
    """CorpusWriter.normalise: landmarks 48–67 minus the recording's offset, lips and unit lip
    summaries recomputed from them, measured values kept, offset and reference stored."""
    from corpus_tools.stats import corpus_statistics
    from unitsel.corpus import MouthOffset, MouthReference
    from unitsel.face.canonical import lip_measurements

    tracks = [Track("a.mp4", 10, 3), Track("b.mp4", 8, 4)]
    for track in tracks:  # lips that agree with the landmarks, as the builder's do
        track.canonical[2] = np.nan  # the lost frame
        track.lips = lip_measurements(track.canonical)
    offset = np.random.default_rng(9).normal(0, 0.02, (20, 2))
    reference = MouthReference(np.ones((20, 2)), None, 2)
    out = tmp_path / "N"
    with CorpusWriter(out, "en", PATCH) as writer:
        for track, labels in zip(tracks, [["sil", "B", "P", "M", "sil"], ["sil", "M", "B",
                                                                           "sil"]], strict=True):
            writer.add_recording(track, clips_for(track, labels))
        assert writer.pending_recordings == [0, 1]
        with pytest.raises(ValueError, match="not pending"):
            writer.normalise({7: MouthOffset(offset, "silence", 4)})
        writer.normalise({0: MouthOffset(offset, "silence", 4)}, reference)
        assert writer.pending_recordings == []
        partial = writer.open_partial()
        writer.write_stats(corpus_statistics(partial))
        partial.close()
        writer.commit()
    with Corpus.open(out) as corpus:
        expected = tracks[0].canonical.astype(np.float64).copy()
        expected[:, 48:68] -= offset
        np.testing.assert_allclose(corpus.landmarks[:10], expected, atol=1e-6)
        np.testing.assert_array_equal(corpus.landmarks[:10, :48], tracks[0].canonical[:, :48])
        np.testing.assert_array_equal(corpus.raw_landmarks[:10], tracks[0].canonical)
        np.testing.assert_array_equal(corpus.landmarks[10:], tracks[1].canonical)  # no offset
        shift = corpus.raw_landmarks[:10, 48:68] - corpus.landmarks[:10, 48:68]
        np.testing.assert_allclose(np.delete(shift, 2, 0), np.broadcast_to(offset, (9, 20, 2)),
                                   atol=1e-6)
        lips = corpus.lips
        np.testing.assert_allclose(np.delete(lips[:10], 2, 0),
                                   np.delete(lip_measurements(expected), 2, 0), atol=1e-6)
        assert np.isnan(lips[2]).all()
        assert not np.allclose(np.delete(lips[:10], 2, 0), np.delete(tracks[0].lips, 2, 0))
        np.testing.assert_allclose(np.delete(corpus.raw_lips[:10], 2, 0),
                                   np.delete(tracks[0].lips, 2, 0), atol=1e-6)
        np.testing.assert_allclose(np.delete(lips[10:], 2, 0), np.delete(tracks[1].lips, 2, 0),
                                   atol=1e-6)
        for u in corpus.units[corpus.units["recording"] == 0]:  # summaries of the frames
            rows = lips[u["row"]:u["row"] + u["n_frames"]]
            np.testing.assert_allclose([u["h_first"], u["w_last"], u["o_first"]],
                                       [rows[0, 1], rows[-1, 2], rows[0, 0]], atol=1e-6)
        np.testing.assert_allclose(corpus.mouth_offset(0), offset, atol=1e-6)
        assert not corpus.mouth_offset(1).any()
        assert [(r.rest_source, r.rest_frames) for r in corpus.recordings] == [
            ("silence", 4), ("none", 0)]
        assert corpus.mouth_reference.recordings == 2
        np.testing.assert_array_equal(corpus.mouth_reference.rest, np.ones((20, 2)))
        assert corpus.mouth_reference.overall is None
        clip = corpus.frames(1)
        np.testing.assert_array_equal(clip.raw_landmarks, corpus.raw_landmarks[2:4])
    # appending keeps the stored reference (the new recordings are normalised against it)
    with CorpusWriter(out, "en", PATCH, append=True) as writer:
        np.testing.assert_array_equal(writer.reference.rest, reference.rest)
    with pytest.raises(ValueError, match="20 finite"):
        MouthOffset(np.zeros((19, 2)), "silence", 1)


def test_a_corpus_of_schema_version_1_asks_for_a_rebuild(small, tmp_path):
    """A corpus built before the mouth normalisation (schema 1) is refused with what to do."""
    path, _ = small
    copy = tmp_path / "v1"
    shutil.copytree(path, copy)
    with sqlite3.connect(copy / INDEX_FILE) as db:
        db.execute("UPDATE meta SET value = '1' WHERE key = 'schema_version'")
        db.execute("UPDATE meta SET value = '0.1.0' WHERE key = 'unitsel_version'")
    with pytest.raises(UnitselError) as info:
        Corpus.open(copy)
    message = str(info.value)
    assert message.startswith(f"{copy} was built by an older unitsel (unitsel 0.1.0, corpus "
                              "schema version 1;")
    assert "mouth normalisation" in message
    assert message.endswith("rebuild it from its recordings with `corpus-tools build`")


def test_stats_json_has_no_nan(small):
    path, _ = small
    with sqlite3.connect(f"{(path / INDEX_FILE).resolve().as_uri()}?mode=ro", uri=True) as db:
        for name, text in db.execute("SELECT name, json FROM stats"):
            constants: list[str] = []
            json.loads(text, parse_constant=constants.append)
            assert not constants, name


# --- a real GRID corpus --------------------------------------------------------------------


@pytest.fixture(scope="module")
def grid_corpus(tmp_path_factory) -> Path:
    if not GRID.is_dir():
        pytest.skip(f"GRID test data not found at {GRID} (see README.md: Getting the test data)")
    from corpus_tools.build import RecordingJob, build_corpus

    names = ["bbaf3s", "lgbm4p", "pbwp6n"]
    jobs = [RecordingJob(GRID / "video" / f"{n}.mpg", GRID / "align" / f"{n}.align")
            for n in names]
    out = tmp_path_factory.mktemp("grid") / "CORPUS"
    build_corpus(jobs, "en", out, show_progress=False)
    return out


def test_grid_corpus_api(grid_corpus):
    from unitsel.face.canonical import LOWER_FACE, pixels_per_unit_for

    with Corpus.open(grid_corpus) as corpus:
        # the patch resolution follows the corpus's face size (GRID: ~45 px between the eyes)
        geometry = corpus.geometry
        inter_ocular = corpus.patch_geometry["inter_ocular_pixels"]
        assert 40 < inter_ocular < 50
        assert geometry.pixels_per_unit == pixels_per_unit_for(inter_ocular) > 50
        assert geometry == LOWER_FACE.with_pixels_per_unit(geometry.pixels_per_unit)
        PATCH_HEIGHT, PATCH_WIDTH = geometry.shape
        assert corpus.patch_shape == (PATCH_HEIGHT, PATCH_WIDTH)
        assert corpus.patches.shape == (corpus.n_frames, PATCH_HEIGHT, PATCH_WIDTH, 3)
        assert [r.n_frames for r in corpus.recordings] == [75, 75, 75]
        assert all(r.fps == 25 for r in corpus.recordings)
        u = corpus.units
        for field_name in ("label", "ctx_m2", "ctx_m1", "ctx_p1", "ctx_p2", "h_first", "h_last",
                           "w_first", "w_last", "duration", "recording", "position", "usable"):
            assert field_name in u.dtype.names
        assert u["label"][0] == "sil" and u["ctx_m1"][0] == "sil" and u["ctx_m2"][0] == "sil"
        assert set(corpus.clips_of("B")) <= set(np.flatnonzero(u["label"] == "B"))
        clip = corpus.frames(int(corpus.clips_of("M")[0]))
        assert clip.patches.shape[1:] == (PATCH_HEIGHT, PATCH_WIDTH, 3)
        assert clip.patches.any() and clip.masks.max() == 255
        assert np.isfinite(clip.mouth).all() and clip.mouth.shape[1:] == (20, 2)
        # the patch holds a face: the mouth region is darker than its surroundings somewhere
        assert clip.patches.std() > 5
