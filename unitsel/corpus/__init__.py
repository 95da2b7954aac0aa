"""The corpus format: schema, writer and the one reader (DESIGN.md §6).

A corpus is one directory::

    CORPUS/
      index.sqlite       meta, recordings, frames, units, stats (JSON) tables
      patches.npy        (N, H, W, 3) uint8   canonical lower-face patch of every frame
      masks.npy          (N, H, W)    uint8   its blend mask
      landmarks.npy      (N, 68, 2)   float32 canonical landmarks (mouth = rows 48–67)
      image_landmarks.npy (N, 68, 2)  float32 the same landmarks in image pixels

``N`` is the number of frames of all recordings; a frame's ``row`` (in the ``frames`` table)
indexes the arrays. The arrays are plain ``.npy`` files opened with ``np.load(mmap_mode="r",
allow_pickle=False)``; nothing in a corpus is ever unpickled, so a corpus from someone else cannot
run code.

Tables of ``index.sqlite``:

``meta(key, value)``
    ``schema_version``, ``language``, ``unitsel_version``, ``created``, ``updated``,
    ``patch_height``, ``patch_width``, ``patch_geometry`` (JSON of
    ``unitsel.face.canonical.PatchGeometry``).
``recordings``
    ``id, path, fps, width, height, n_frames, first_row, n_units``, the audio track
    (``audio_path, audio_stream, audio_offset, audio_rate, audio_channels``, NULL without
    audio), ``notes`` (JSON list) and ``alignment_path``. Paths are absolute.
``frames``
    ``row`` (into the arrays), ``recording, frame_index, time, lost, unreliable``, lip outer
    height, inner height and width (``lip_outer, lip_inner, lip_width``, canonical units, NULL
    where the face is lost) and the image → canonical similarity ``m00 … m12`` (2x3, row-major).
``units``
    ``id, recording, position`` (index in the recording), ``label, kind, viseme, tone`` (NULL
    for units without one), context ``ctx_m2, ctx_m1, ctx_p1, ctx_p2`` (``sil`` past the edges),
    alignment ``start, end`` (s), frames ``first_frame, n_frames`` (recording frame indices,
    frame-centre rule of ``corpus_tools.build``), ``short`` (shorter than a frame: given the
    nearest frame), first/last/mean inner height ``h_*``, width ``w_*`` and outer height
    ``o_*``, and ``usable, reason`` (why a unit is not usable, e.g. face lost).
``stats(name, json)``
    ``duration_model``, ``hardness``, ``trees``, ``shape_ranges``, ``coverage``, ``features``,
    ``counts`` (see ``corpus_tools.stats``).

Units (clips) keep the recording and their position in it: unit ids are numbered in recording
order, so clip ``i + 1`` follows clip ``i`` when both have the same recording
(:meth:`Corpus.consecutive`).

:class:`CorpusWriter` writes a corpus into a temporary directory next to the output and renames it
into place only when complete (an existing corpus is replaced at the very end), so a killed build
never damages an existing corpus. :meth:`Corpus.open` is the only reader.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import secrets
import shutil
import sqlite3
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from unitsel.errors import UnitselError
from unitsel.select import costs
from unitsel.text.inventory import get_language
from unitsel.text.utterance import CONTEXT_OFFSETS

#: Version of the on-disk layout. Bump it whenever a table, column or array changes.
SCHEMA_VERSION = 1

INDEX_FILE = "index.sqlite"
PATCHES_FILE = "patches.npy"
MASKS_FILE = "masks.npy"
LANDMARKS_FILE = "landmarks.npy"
IMAGE_LANDMARKS_FILE = "image_landmarks.npy"
ARRAY_FILES = (PATCHES_FILE, MASKS_FILE, LANDMARKS_FILE, IMAGE_LANDMARKS_FILE)
_BUILD_MARK = "BUILDING"  # present only in a temporary directory while a build writes it

#: The SQLite schema (DESIGN.md §6): meta, recordings, frames, units, stats.
_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE recordings (
    id INTEGER PRIMARY KEY, path TEXT NOT NULL, fps REAL NOT NULL,
    width INTEGER NOT NULL, height INTEGER NOT NULL, n_frames INTEGER NOT NULL,
    first_row INTEGER NOT NULL, n_units INTEGER NOT NULL,
    audio_path TEXT, audio_stream INTEGER, audio_offset REAL, audio_rate INTEGER,
    audio_channels INTEGER, notes TEXT NOT NULL, alignment_path TEXT
);
CREATE TABLE frames (
    row INTEGER PRIMARY KEY, recording INTEGER NOT NULL REFERENCES recordings(id),
    frame_index INTEGER NOT NULL, time REAL NOT NULL,
    lost INTEGER NOT NULL, unreliable INTEGER NOT NULL,
    lip_outer REAL, lip_inner REAL, lip_width REAL,
    m00 REAL, m01 REAL, m02 REAL, m10 REAL, m11 REAL, m12 REAL,
    UNIQUE (recording, frame_index)
);
CREATE TABLE units (
    id INTEGER PRIMARY KEY, recording INTEGER NOT NULL REFERENCES recordings(id),
    position INTEGER NOT NULL, label TEXT NOT NULL, kind TEXT NOT NULL,
    viseme INTEGER NOT NULL, tone INTEGER,
    ctx_m2 TEXT NOT NULL, ctx_m1 TEXT NOT NULL, ctx_p1 TEXT NOT NULL, ctx_p2 TEXT NOT NULL,
    start REAL NOT NULL, "end" REAL NOT NULL, first_frame INTEGER NOT NULL,
    n_frames INTEGER NOT NULL, short INTEGER NOT NULL,
    h_first REAL, h_last REAL, h_mean REAL, w_first REAL, w_last REAL, w_mean REAL,
    o_first REAL, o_last REAL, o_mean REAL,
    usable INTEGER NOT NULL, reason TEXT,
    UNIQUE (recording, position)
);
CREATE INDEX units_by_label ON units (label);
CREATE TABLE stats (name TEXT PRIMARY KEY, json TEXT NOT NULL);
"""

_UNIT_COLUMNS = ("id", "recording", "position", "label", "kind", "viseme", "tone", "ctx_m2",
                 "ctx_m1", "ctx_p1", "ctx_p2", "start", "end", "first_frame", "n_frames", "short",
                 "h_first", "h_last", "h_mean", "w_first", "w_last", "w_mean", "o_first",
                 "o_last", "o_mean", "usable", "reason")

#: dtype of :attr:`Corpus.units`. ``tone`` is 0 where a unit has none; ``row`` is the patch-array
#: row of the unit's first frame; ``duration = end - start`` (alignment seconds).
UNIT_DTYPE = np.dtype([
    ("id", "i4"), ("recording", "i4"), ("position", "i4"), ("label", "U8"), ("kind", "U10"),
    ("viseme", "i2"), ("tone", "i1"),
    ("ctx_m2", "U8"), ("ctx_m1", "U8"), ("ctx_p1", "U8"), ("ctx_p2", "U8"),
    ("start", "f8"), ("end", "f8"), ("duration", "f8"),
    ("first_frame", "i4"), ("n_frames", "i4"), ("row", "i8"), ("short", "?"),
    ("h_first", "f4"), ("h_last", "f4"), ("h_mean", "f4"),
    ("w_first", "f4"), ("w_last", "f4"), ("w_mean", "f4"),
    ("o_first", "f4"), ("o_last", "f4"), ("o_mean", "f4"),
    ("usable", "?"),
])

#: dtype of :attr:`Corpus.frame_table` (one row per frame of every recording).
FRAME_DTYPE = np.dtype([
    ("row", "i8"), ("recording", "i4"), ("frame_index", "i4"), ("time", "f8"),
    ("lost", "?"), ("unreliable", "?"),
    ("lip_outer", "f4"), ("lip_inner", "f4"), ("lip_width", "f4"),
])

CONTEXT_FIELDS = ("ctx_m2", "ctx_m1", "ctx_p1", "ctx_p2")  # offsets −2, −1, +1, +2


# --- records the writer takes and the reader gives --------------------------------------------


@dataclass(frozen=True)
class AudioSource:
    """Where a recording's audio is: media file, stream index, offset (s) from the first video
    frame, sample rate and channels."""

    path: str
    stream_index: int
    offset: float
    sample_rate: int
    channels: int


@dataclass(frozen=True)
class RecordingInfo:
    """One recording of a corpus (a row of the ``recordings`` table).

    ``first_row`` is the array row of its frame 0: frame ``k`` is row ``first_row + k``.
    """

    id: int
    path: str
    fps: float
    width: int
    height: int
    n_frames: int
    first_row: int
    n_units: int
    audio: AudioSource | None
    notes: tuple[str, ...]
    alignment_path: str | None

    @property
    def rows(self) -> range:
        return range(self.first_row, self.first_row + self.n_frames)


@dataclass(frozen=True)
class UnitClip:
    """One aligned unit of a recording, ready to be written (see ``corpus_tools.build``).

    ``first_frame`` and ``n_frames`` are recording frame indices; ``context`` holds the labels at
    offsets −2, −1, +1, +2. Lip fields are canonical units (NaN when unknown).
    """

    position: int
    label: str
    kind: str
    viseme: int
    tone: int | None
    context: tuple[str, str, str, str]
    start: float
    end: float
    first_frame: int
    n_frames: int
    short: bool
    h_first: float
    h_last: float
    h_mean: float
    w_first: float
    w_last: float
    w_mean: float
    o_first: float
    o_last: float
    o_mean: float
    usable: bool = True
    reason: str | None = None


class RecordingLike(Protocol):
    """What the writer needs of a measured recording (``corpus_tools.recording.RecordingTrack``
    has it)."""

    path: str
    fps: float
    width: int
    height: int
    times: np.ndarray
    landmarks: np.ndarray
    to_canonical: np.ndarray
    canonical: np.ndarray
    lips: np.ndarray
    lost: np.ndarray
    unreliable: np.ndarray
    patches: np.ndarray
    masks: np.ndarray
    audio: Any
    notes: list[str]


@dataclass(frozen=True)
class CorpusShapeRanges:
    """Ranges of the lip measures over the corpus as stored with it (inner height ``h``, width
    ``w``, outer height ``o``); :meth:`shape_distance_ranges` gives the SD normalisers."""

    h_min: float
    h_max: float
    w_min: float
    w_max: float
    o_min: float
    o_max: float

    def shape_distance_ranges(self) -> costs.ShapeRanges:
        """The normalisers of SD (DESIGN.md §4): inner-lip height and lip width ranges."""
        return costs.ShapeRanges(self.h_min, self.h_max, self.w_min, self.w_max)

    def to_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in
                ("h_min", "h_max", "w_min", "w_max", "o_min", "o_max")}

    @classmethod
    def from_dict(cls, data: Mapping) -> CorpusShapeRanges:
        return cls(**{k: float(data[k]) for k in
                      ("h_min", "h_max", "w_min", "w_max", "o_min", "o_max")})


@dataclass
class ClipFrames:
    """The frames of one clip: views into the memory-mapped arrays (do not write to them).

    Attributes
    ----------
    rows : range
        Array rows of the clip's frames.
    patches : ndarray, (n, H, W, 3) uint8
    masks : ndarray, (n, H, W) uint8
    landmarks : ndarray, (n, 68, 2) float32
        Canonical landmarks; ``mouth`` gives rows 48–67.
    lips : ndarray, (n, 3) float32
        Outer height, inner height, width per frame.
    times : ndarray, (n,)
        Frame times in the recording (s).
    """

    rows: range
    patches: np.ndarray
    masks: np.ndarray
    landmarks: np.ndarray
    lips: np.ndarray
    times: np.ndarray

    @property
    def mouth(self) -> np.ndarray:
        return self.landmarks[:, 48:68]

    def __len__(self) -> int:
        return len(self.rows)


# --- growable .npy files --------------------------------------------------------------------

_NPY_HEADER_BYTES = 128  # fixed header length, room for a 15-digit frame count


def _npy_header(dtype: np.dtype, shape: tuple[int, ...]) -> bytes:
    """A version 1.0 ``.npy`` header padded to exactly ``_NPY_HEADER_BYTES`` bytes."""
    text = (f"{{'descr': {np.lib.format.dtype_to_descr(dtype)!r}, 'fortran_order': False, "
            f"'shape': {tuple(int(s) for s in shape)!r}, }}")
    body_len = _NPY_HEADER_BYTES - 10
    if len(text) + 1 > body_len:
        raise ValueError(f"array header too long for shape {shape}")
    body = text.ljust(body_len - 1) + "\n"
    return b"\x93NUMPY\x01\x00" + body_len.to_bytes(2, "little") + body.encode("latin1")


def _read_npy_header(f, path: Path) -> tuple[tuple[int, ...], bool, np.dtype]:
    version = np.lib.format.read_magic(f)
    if version == (1, 0):
        return np.lib.format.read_array_header_1_0(f)
    if version == (2, 0):
        return np.lib.format.read_array_header_2_0(f)
    raise UnitselError(f"{path}: unsupported .npy version {version}; rebuild the corpus")


class _GrowingArray:
    """An ``.npy`` file written frame by frame: data appended, header rewritten with the final
    length on :meth:`close` (no pickle, loadable by ``np.load(mmap_mode="r")``)."""

    def __init__(self, path: Path, dtype: np.dtype, item_shape: tuple[int, ...],
                 existing: bool = False):
        self.path = path
        self.dtype = np.dtype(dtype)
        self.item_shape = tuple(int(s) for s in item_shape)
        if existing:
            rows = self._adopt()
        else:
            self._file = open(path, "wb")  # noqa: SIM115 - closed in close()
            self._file.write(_npy_header(self.dtype, (0, *self.item_shape)))
            rows = 0
        self.rows = rows

    def _adopt(self) -> int:
        """Open an existing file for appending; rewrite it with our header if it differs."""
        with open(self.path, "rb") as f:
            shape, fortran, dtype = _read_npy_header(f, self.path)
            offset = f.tell()
        if fortran or np.dtype(dtype) != self.dtype or tuple(shape[1:]) != self.item_shape:
            raise UnitselError(f"{self.path}: array has shape {shape} and type {dtype}, expected "
                               f"(N, {', '.join(map(str, self.item_shape))}) {self.dtype}; "
                               "rebuild the corpus")
        if offset != _NPY_HEADER_BYTES:  # not written by us: rewrite once with our header
            data = np.load(self.path, mmap_mode="r", allow_pickle=False)
            tmp = self.path.with_suffix(".npy.part")
            with open(tmp, "wb") as out:
                out.write(_npy_header(self.dtype, data.shape))
                for start in range(0, data.shape[0], 4096):
                    out.write(np.ascontiguousarray(data[start:start + 4096]).tobytes())
            del data
            os.replace(tmp, self.path)
        self._file = open(self.path, "r+b")  # noqa: SIM115 - closed in close()
        self._file.seek(0, os.SEEK_END)
        return int(shape[0])

    def append(self, values: np.ndarray) -> None:
        values = np.asarray(values)
        if values.shape[1:] != self.item_shape:
            raise ValueError(f"{self.path.name}: expected items of shape {self.item_shape}, "
                             f"got {values.shape[1:]}")
        self._file.write(np.ascontiguousarray(values, dtype=self.dtype).tobytes())
        self.rows += values.shape[0]

    def close(self) -> None:
        if self._file.closed:
            return
        self._file.seek(0)
        self._file.write(_npy_header(self.dtype, (self.rows, *self.item_shape)))
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()


# --- writer ---------------------------------------------------------------------------------


def _nan_to_none(value: float) -> float | None:
    value = float(value)
    return None if not np.isfinite(value) else value


def _temp_name(output: Path, kind: str) -> Path:
    return output.parent / f".{output.name}.{kind}-{secrets.token_hex(4)}"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def recover_interrupted(output: Path) -> list[str]:
    """Tidy what an interrupted build left next to ``output``; return what was done.

    Temporary build directories whose builder is no longer running are deleted. If a build was
    killed between moving the old corpus aside and moving the new one in, the old corpus is moved
    back; an old corpus left behind after a completed swap is deleted.
    """
    output = Path(output)
    done: list[str] = []
    if not output.parent.is_dir():
        return done
    for tmp in sorted(output.parent.glob(f".{output.name}.tmp-*")):
        mark = tmp / _BUILD_MARK
        try:
            pid = int(mark.read_text().split()[0])
        except (OSError, ValueError, IndexError):
            pid = -1
        if pid > 0 and _pid_alive(pid):
            continue
        shutil.rmtree(tmp, ignore_errors=True)
        done.append(f"removed the temporary directory {tmp} of an interrupted build")
    for old in sorted(output.parent.glob(f".{output.name}.old-*")):
        if not output.exists() and (old / INDEX_FILE).exists():
            os.replace(old, output)
            done.append(f"restored {output} from {old} (a build was interrupted while "
                        "replacing it)")
        else:
            shutil.rmtree(old, ignore_errors=True)
            done.append(f"removed {old}, left over from a replaced corpus")
    return done


def is_corpus(path: Path) -> bool:
    """Whether ``path`` looks like a corpus directory (has an ``index.sqlite``)."""
    path = Path(path)
    return path.is_dir() and (path / INDEX_FILE).is_file()


class CorpusWriter:
    """Write a corpus into a temporary directory next to ``output``; :meth:`commit` renames it
    into place.

    Parameters
    ----------
    output : path
        The corpus directory to create (or replace, or extend with ``append=True``).
    language : {"zh", "en"}
    patch_shape : (H, W)
        Size of every canonical patch.
    patch_geometry : mapping, optional
        How patches are cut from the canonical frame (stored as JSON, for the renderer).
    append : bool
        Start from a copy of the existing corpus at ``output`` and add recordings to it.

    Use as a context manager: leaving the block with an exception deletes the temporary
    directory and leaves ``output`` untouched.
    """

    def __init__(self, output: Path | str, language: str, patch_shape: tuple[int, int],
                 patch_geometry: Mapping | None = None, append: bool = False):
        self.output = Path(output)
        self.language = get_language(language).code
        self.patch_shape = (int(patch_shape[0]), int(patch_shape[1]))
        self.patch_geometry = dict(patch_geometry or {})
        self.append = append
        self.notes = recover_interrupted(self.output)
        if not self.output.parent.is_dir():
            raise UnitselError(f"{self.output}: the folder {self.output.parent} does not exist")
        empty_dir = self.output.is_dir() and not any(self.output.iterdir())
        if self.output.exists() and not is_corpus(self.output) and not empty_dir:
            raise UnitselError(
                f"{self.output} exists and is not a unitsel corpus; choose another output "
                "path (it is not replaced)")
        if append and not is_corpus(self.output):
            raise UnitselError(f"{self.output}: no corpus to append to; build it first "
                               "(without --append)")
        self.tmp = _temp_name(self.output, "tmp")
        self.tmp.mkdir()
        (self.tmp / _BUILD_MARK).write_text(f"{os.getpid()}\n")
        try:
            if append:
                self._start_from_existing()
            else:
                self._start_empty()
        except BaseException:
            self.abort()
            raise
        self._committed = False

    # --- set-up ---

    def _arrays(self, existing: bool) -> None:
        h, w = self.patch_shape
        self._patches = _GrowingArray(self.tmp / PATCHES_FILE, np.uint8, (h, w, 3), existing)
        self._masks = _GrowingArray(self.tmp / MASKS_FILE, np.uint8, (h, w), existing)
        self._landmarks = _GrowingArray(self.tmp / LANDMARKS_FILE, np.float32, (68, 2), existing)
        self._image_landmarks = _GrowingArray(self.tmp / IMAGE_LANDMARKS_FILE, np.float32,
                                              (68, 2), existing)

    def _connect(self) -> None:
        self.db = sqlite3.connect(self.tmp / INDEX_FILE)
        self.db.execute("PRAGMA synchronous = OFF")  # a temporary file: a crash discards it

    def _start_empty(self) -> None:
        self._connect()
        self.db.executescript(_SCHEMA)
        now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        from unitsel import __version__

        meta = {"schema_version": str(SCHEMA_VERSION), "language": self.language,
                "unitsel_version": __version__, "created": now, "updated": now,
                "patch_height": str(self.patch_shape[0]),
                "patch_width": str(self.patch_shape[1]),
                "patch_geometry": json.dumps(self.patch_geometry, sort_keys=True)}
        self.db.executemany("INSERT INTO meta VALUES (?, ?)", meta.items())
        self.db.commit()
        self._arrays(existing=False)
        self.n_rows = 0
        self.next_recording = 0
        self.next_unit = 0
        self.paths: set[str] = set()

    def _start_from_existing(self) -> None:
        existing = Corpus.open(self.output)  # checks the schema version and the files
        try:
            if existing.language != self.language:
                raise UnitselError(
                    f"{self.output} is a {existing.language!r} corpus; cannot append "
                    f"{self.language!r} recordings to it")
            if existing.patch_shape != self.patch_shape:
                raise UnitselError(
                    f"{self.output} has {existing.patch_shape} patches, this build makes "
                    f"{self.patch_shape}; rebuild the corpus instead of appending")
            self.paths = {r.path for r in existing.recordings}
            self.next_recording = max((r.id for r in existing.recordings), default=-1) + 1
            self.next_unit = int(existing.units["id"].max()) + 1 if len(existing.units) else 0
            self.n_rows = existing.n_frames
        finally:
            existing.close()
        for name in (INDEX_FILE, *ARRAY_FILES):
            shutil.copyfile(self.output / name, self.tmp / name)
        self._connect()
        now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        self.db.execute("UPDATE meta SET value = ? WHERE key = 'updated'", (now,))
        self.db.commit()
        self._arrays(existing=True)

    # --- writing ---

    def has_recording(self, path: str) -> bool:
        return str(path) in self.paths

    def add_recording(self, track: RecordingLike, units: Sequence[UnitClip],
                      alignment_path: str | None = None) -> int:
        """Write one measured recording and its unit clips; return its recording id."""
        n = int(track.times.shape[0])
        h, w = self.patch_shape
        if track.patches.shape != (n, h, w, 3) or track.masks.shape != (n, h, w):
            raise ValueError(f"{track.path}: patches {track.patches.shape} / masks "
                             f"{track.masks.shape} do not match {n} frames of {h}x{w}")
        if str(track.path) in self.paths:
            raise UnitselError(f"{track.path} is already in the corpus {self.output}; rebuild "
                               "the corpus to replace a recording")
        inventory = get_language(self.language)
        rec_id = self.next_recording
        first_row = self.n_rows
        audio = track.audio
        self.db.execute(
            "INSERT INTO recordings VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
            (rec_id, str(track.path), float(track.fps), int(track.width), int(track.height), n,
             first_row, len(units),
             None if audio is None else str(audio.path),
             None if audio is None else int(audio.stream_index),
             None if audio is None else float(audio.offset),
             None if audio is None else int(audio.sample_rate),
             None if audio is None else int(audio.channels),
             json.dumps(list(track.notes), ensure_ascii=False),
             None if alignment_path is None else str(alignment_path)))
        values = np.column_stack([
            np.arange(first_row, first_row + n), np.full(n, rec_id), np.arange(n),
            np.asarray(track.times, dtype=np.float64),
            np.asarray(track.lost, dtype=bool), np.asarray(track.unreliable, dtype=bool),
            np.asarray(track.lips, dtype=np.float64),
            np.asarray(track.to_canonical, dtype=np.float64).reshape(n, 6)]).astype(object)
        values[:, :3] = values[:, :3].astype(np.int64)  # integers stay integers
        values[:, 4:6] = values[:, 4:6].astype(np.int64)
        values[:, 6:][~np.isfinite(values[:, 6:].astype(np.float64))] = None  # NaN -> NULL
        self.db.executemany("INSERT INTO frames VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                            values.tolist())
        rows = []
        for i, u in enumerate(units):
            if u.position != i:
                raise ValueError(f"{track.path}: unit {i} has position {u.position}")
            if u.label not in inventory or any(c not in inventory for c in u.context):
                raise ValueError(f"{track.path}: unit {i} label {u.label!r} not in inventory")
            if not (u.first_frame >= 0 and u.first_frame + u.n_frames <= n and u.n_frames > 0):
                raise ValueError(f"{track.path}: unit {i} frames {u.first_frame}+{u.n_frames} "
                                 f"outside 0..{n}")
            rows.append((self.next_unit + i, rec_id, i, u.label, str(u.kind), int(u.viseme),
                         u.tone, *u.context, float(u.start), float(u.end), int(u.first_frame),
                         int(u.n_frames), int(u.short),
                         *(_nan_to_none(getattr(u, f)) for f in
                           ("h_first", "h_last", "h_mean", "w_first", "w_last", "w_mean",
                            "o_first", "o_last", "o_mean")),
                         int(u.usable), u.reason))
        placeholders = ",".join("?" * len(_UNIT_COLUMNS))
        self.db.executemany(f"INSERT INTO units VALUES ({placeholders})", rows)
        self._patches.append(track.patches)
        self._masks.append(track.masks)
        self._landmarks.append(np.asarray(track.canonical, dtype=np.float32))
        self._image_landmarks.append(np.asarray(track.landmarks, dtype=np.float32))
        self.db.commit()
        self.n_rows += n
        self.next_recording += 1
        self.next_unit += len(units)
        self.paths.add(str(track.path))
        return rec_id

    def flush_arrays(self) -> None:
        """Finish the arrays (write their final headers) so the corpus can be read."""
        for array in (self._patches, self._masks, self._landmarks, self._image_landmarks):
            array.close()

    def open_partial(self) -> Corpus:
        """Read the corpus written so far (for computing statistics); arrays are finished."""
        self.flush_arrays()
        self.db.commit()
        return Corpus._open(self.tmp, require_stats=False)

    def write_stats(self, stats: Mapping[str, Any]) -> None:
        """Store corpus statistics as JSON (replacing any of the same name)."""
        self.db.executemany(
            "INSERT OR REPLACE INTO stats VALUES (?, ?)",
            ((name, json.dumps(value, ensure_ascii=False, sort_keys=True, allow_nan=False))
             for name, value in stats.items()))
        self.db.commit()

    # --- finishing ---

    def commit(self) -> Path:
        """Finish the files and move the corpus into place; an existing corpus is replaced
        only now (old moved aside, new moved in, old deleted)."""
        self.flush_arrays()
        self.db.commit()
        self.db.close()
        fd = os.open(self.tmp / INDEX_FILE, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        (self.tmp / _BUILD_MARK).unlink()
        old = None
        if self.output.exists():
            old = _temp_name(self.output, "old")
            os.replace(self.output, old)
        os.replace(self.tmp, self.output)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        self._committed = True
        return self.output

    def abort(self) -> None:
        """Discard the temporary directory (the output is left as it was)."""
        db = getattr(self, "db", None)
        if db is not None:
            with contextlib.suppress(sqlite3.Error):
                db.close()
        for name in ("_patches", "_masks", "_landmarks", "_image_landmarks"):
            array = getattr(self, name, None)
            if array is not None:
                with contextlib.suppress(OSError, ValueError):
                    array._file.close()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self) -> CorpusWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None or not self._committed:
            self.abort()


# --- reader ---------------------------------------------------------------------------------


def _connect_read_only(index: Path) -> sqlite3.Connection:
    uri = index.resolve().as_uri() + "?mode=ro"
    return sqlite3.connect(uri, uri=True, check_same_thread=False)


class Corpus:
    """A corpus opened read-only (many processes can open one at once).

    Open with :meth:`Corpus.open`. Arrays are memory-mapped; the ``units`` table is loaded as a
    numpy structured array (:data:`UNIT_DTYPE`).

    Attributes
    ----------
    path : Path
    language : str
    units : ndarray of UNIT_DTYPE
        One row per clip, indexed by unit id.
    recordings : list of RecordingInfo
    patches, masks, landmarks, image_landmarks : ndarray (memory-mapped)
        Per-frame arrays indexed by frame row.
    """

    def __init__(self, path: Path, db: sqlite3.Connection, require_stats: bool = True):
        self.path = path
        self._db = db
        meta = dict(db.execute("SELECT key, value FROM meta"))
        self.meta = meta
        self.schema_version = int(meta["schema_version"])
        self.language = meta["language"]
        self.unitsel_version = meta.get("unitsel_version", "?")
        self.created = meta.get("created", "")
        self.patch_shape = (int(meta["patch_height"]), int(meta["patch_width"]))
        self.patch_geometry: dict = json.loads(meta.get("patch_geometry", "{}"))
        self.recordings = self._read_recordings()
        self.n_frames = sum(r.n_frames for r in self.recordings)
        self.units = self._read_units()
        self.reasons: dict[int, str] = {
            int(i): r for i, r in db.execute(
                "SELECT id, reason FROM units WHERE usable = 0 ORDER BY id")}
        self.stats: dict[str, Any] = {
            name: json.loads(text) for name, text in db.execute("SELECT name, json FROM stats")}
        if require_stats:
            missing = [k for k in ("duration_model", "hardness", "trees", "shape_ranges",
                                   "coverage") if k not in self.stats]
            if missing:
                raise UnitselError(f"{path}: the corpus has no {', '.join(missing)} statistics "
                                   "(its build did not finish); rebuild it")
        self.patches = self._load(PATCHES_FILE, (*self.patch_shape, 3), np.uint8)
        self.masks = self._load(MASKS_FILE, self.patch_shape, np.uint8)
        self.landmarks = self._load(LANDMARKS_FILE, (68, 2), np.float32)
        self.image_landmarks = self._load(IMAGE_LANDMARKS_FILE, (68, 2), np.float32)
        self._by_label: dict[str, np.ndarray] | None = None

    # --- opening ---

    @classmethod
    def open(cls, path: Path | str) -> Corpus:
        """Open the corpus directory at ``path`` read-only.

        Raises
        ------
        UnitselError
            When ``path`` is not a corpus, files are missing or damaged, or the corpus was
            written with a different schema version (the message says which, and to rebuild).
        """
        return cls._open(Path(path), require_stats=True)

    @classmethod
    def _open(cls, path: Path, require_stats: bool) -> Corpus:
        if not path.exists():
            hint = ""
            if any(path.parent.glob(f".{path.name}.old-*")):
                hint = (" (a build was interrupted while replacing it; run the build again, "
                        "or corpus-tools build restores the old corpus)")
            raise UnitselError(f"{path}: no such corpus{hint}; build one with "
                               "`corpus-tools build`")
        if not path.is_dir():
            raise UnitselError(f"{path} is a file, not a corpus directory; a corpus is the "
                               "folder that `corpus-tools build -o` writes")
        index = path / INDEX_FILE
        if not index.is_file():
            raise UnitselError(f"{path} is not a unitsel corpus (it has no {INDEX_FILE}); build "
                               "one with `corpus-tools build`")
        try:
            db = _connect_read_only(index)
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master "
                                               "WHERE type = 'table'")}
            if "meta" not in tables:
                raise UnitselError(f"{index} is not a unitsel corpus index (no meta table)")
            row = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
            if row is None:
                raise UnitselError(f"{index} has no schema version; it is not a unitsel corpus")
            version = int(row[0])
            if version != SCHEMA_VERSION:
                from unitsel import __version__

                age = "newer" if version > SCHEMA_VERSION else "older"
                raise UnitselError(
                    f"{path} has corpus schema version {version} ({age} than this unitsel "
                    f"{__version__}, which reads schema version {SCHEMA_VERSION}); rebuild the "
                    "corpus from its recordings with `corpus-tools build`"
                    + (", or upgrade unitsel" if version > SCHEMA_VERSION else ""))
            return cls(path, db, require_stats)
        except sqlite3.DatabaseError as error:
            raise UnitselError(f"{index}: cannot read the corpus index ({error}); rebuild the "
                               "corpus") from None

    def _load(self, name: str, item_shape: tuple[int, ...], dtype) -> np.ndarray:
        file = self.path / name
        if not file.is_file():
            raise UnitselError(f"{self.path}: {name} is missing; the corpus is incomplete, "
                               "rebuild it")
        try:
            array = np.load(file, mmap_mode="r", allow_pickle=False)
        except (ValueError, OSError, SyntaxError) as error:
            raise UnitselError(f"{file}: not a readable array ({error}); rebuild the "
                               "corpus") from None
        expected = (self.n_frames, *item_shape)
        if array.shape != expected or array.dtype != np.dtype(dtype):
            raise UnitselError(f"{file}: shape {array.shape} {array.dtype}, the index expects "
                               f"{expected} {np.dtype(dtype)}; the corpus is damaged, rebuild it")
        return array

    def _read_recordings(self) -> list[RecordingInfo]:
        out = []
        for row in self._db.execute(
                "SELECT id, path, fps, width, height, n_frames, first_row, n_units, audio_path, "
                "audio_stream, audio_offset, audio_rate, audio_channels, notes, alignment_path "
                "FROM recordings ORDER BY id"):
            (rid, path, fps, width, height, n, first, n_units, a_path, a_stream, a_off,
             a_rate, a_ch, notes, alignment) = row
            audio = (None if a_path is None else
                     AudioSource(a_path, int(a_stream), float(a_off), int(a_rate), int(a_ch)))
            out.append(RecordingInfo(int(rid), path, float(fps), int(width), int(height), int(n),
                                     int(first), int(n_units), audio, tuple(json.loads(notes)),
                                     alignment))
        return out

    def _read_units(self) -> np.ndarray:
        cols = [c for c in _UNIT_COLUMNS if c != "reason"]
        sql = ", ".join(f'u."{c}"' for c in cols)
        rows = self._db.execute(
            f"SELECT {sql}, r.first_row FROM units u JOIN recordings r ON u.recording = r.id "
            "ORDER BY u.id").fetchall()
        units = np.zeros(len(rows), dtype=UNIT_DTYPE)
        if not rows:
            return units
        columns = list(zip(*rows, strict=True))
        for name, values in zip(cols, columns[:-1], strict=True):
            if name == "tone":
                values = [0 if v is None else v for v in values]
            kind = units.dtype[name].kind
            units[name] = np.array(values, dtype=float if kind == "f" else None)
        units["duration"] = units["end"] - units["start"]
        units["row"] = np.asarray(columns[-1], dtype=np.int64) + units["first_frame"]
        if not np.array_equal(units["id"], np.arange(len(units))):
            raise UnitselError(f"{self.path}: unit ids are not 0..{len(units) - 1}; the corpus is "
                               "damaged, rebuild it")
        return units

    # --- the API the search and the renderer use ---

    @property
    def n_units(self) -> int:
        return int(self.units.shape[0])

    @cached_property
    def frame_table(self) -> np.ndarray:
        """All frames (:data:`FRAME_DTYPE`), indexed by row."""
        rows = self._db.execute(
            "SELECT row, recording, frame_index, time, lost, unreliable, lip_outer, lip_inner, "
            "lip_width FROM frames ORDER BY row").fetchall()
        table = np.zeros(len(rows), dtype=FRAME_DTYPE)
        if rows:
            for name, values in zip(FRAME_DTYPE.names, zip(*rows, strict=True), strict=True):
                table[name] = np.array(values, dtype=float if table.dtype[name].kind == "f"
                                       else None)
        return table

    @cached_property
    def lips(self) -> np.ndarray:
        """(N, 3) float32: outer height, inner height, width of every frame (NaN when lost)."""
        t = self.frame_table
        return np.stack([t["lip_outer"], t["lip_inner"], t["lip_width"]], axis=1)

    @cached_property
    def transforms(self) -> np.ndarray:
        """(N, 2, 3) float32: per frame, the similarity transform image → canonical."""
        rows = self._db.execute("SELECT m00, m01, m02, m10, m11, m12 FROM frames "
                                "ORDER BY row").fetchall()
        return np.array(rows, dtype=np.float32).reshape(-1, 2, 3)

    @property
    def labels(self) -> list[str]:
        """The language's unit labels in inventory order."""
        return get_language(self.language).labels()

    def clips_of(self, label: str, usable_only: bool = True) -> np.ndarray:
        """Unit ids of the clips of ``label`` (ascending); only usable ones by default."""
        if self._by_label is None:
            order = np.argsort(self.units["label"], kind="stable")
            labels = self.units["label"][order]
            self._by_label = {}
            for value in np.unique(labels):
                lo, hi = np.searchsorted(labels, value, "left"), np.searchsorted(labels, value,
                                                                                 "right")
                self._by_label[str(value)] = np.sort(order[lo:hi])
        ids = self._by_label.get(label, np.zeros(0, dtype=np.int64))
        if usable_only:
            ids = ids[self.units["usable"][ids]]
        return ids

    def context(self, unit_id: int) -> dict[int, str]:
        """Labels at offsets −2, −1, +1, +2 of a clip."""
        u = self.units[unit_id]
        return {t: str(u[f]) for t, f in zip(CONTEXT_OFFSETS, CONTEXT_FIELDS, strict=True)}

    def frame_rows(self, unit_id: int) -> range:
        u = self.units[unit_id]
        return range(int(u["row"]), int(u["row"]) + int(u["n_frames"]))

    def frames(self, unit_id: int) -> ClipFrames:
        """Patches, masks, canonical landmarks, lips and times of one clip."""
        rows = self.frame_rows(unit_id)
        s = slice(rows.start, rows.stop)
        return ClipFrames(rows, self.patches[s], self.masks[s], self.landmarks[s],
                          self.lips[s], self.frame_table["time"][s])

    def consecutive(self, a: int, b: int) -> bool:
        """Whether clip ``b`` directly follows clip ``a`` in the same recording (SD = 0)."""
        if not (0 <= a < self.n_units and 0 <= b < self.n_units):
            return False
        ua, ub = self.units[a], self.units[b]
        return bool(ua["recording"] == ub["recording"] and ub["position"] == ua["position"] + 1)

    def recording_of(self, unit_id: int) -> RecordingInfo:
        return self.recordings_by_id[int(self.units[unit_id]["recording"])]

    @cached_property
    def recordings_by_id(self) -> dict[int, RecordingInfo]:
        return {r.id: r for r in self.recordings}

    def units_of(self, recording_id: int) -> np.ndarray:
        """Unit ids of one recording in order."""
        return np.flatnonzero(self.units["recording"] == recording_id)

    # --- statistics ---

    def _stat(self, name: str) -> Any:
        try:
            return self.stats[name]
        except KeyError:
            raise UnitselError(f"{self.path}: the corpus has no {name} statistics; rebuild "
                               "it") from None

    @cached_property
    def duration_model(self):
        """The duration model fitted on this corpus
        (:class:`unitsel.text.durations.DurationModel`)."""
        from unitsel.text.durations import DurationModel

        return DurationModel.from_dict(self._stat("duration_model"))

    @cached_property
    def hardness(self):
        """Hardness H(u) the search uses (:class:`unitsel.select.confusion.Hardness`): estimated
        from
        this corpus for the labels in ``hardness.estimated``, the inventory default elsewhere
        (``hardness.defaults``; DESIGN.md §4)."""
        from unitsel.select.confusion import Hardness

        return Hardness.from_dict(self._stat("hardness"))

    @cached_property
    def trees(self):
        """The confusion trees clustered from this corpus (``unitsel.select.confusion``)."""
        from unitsel.select.confusion import ConfusionTrees

        return ConfusionTrees.from_dict(self._stat("trees"))

    @cached_property
    def shape_ranges(self) -> CorpusShapeRanges:
        """Corpus-wide lip height and width ranges (SD normalisation, DESIGN.md §4)."""
        return CorpusShapeRanges.from_dict(self._stat("shape_ranges"))

    @property
    def coverage(self) -> dict[str, int]:
        """Usable clips per label, every label of the inventory (0 where none)."""
        return {k: int(v) for k, v in self._stat("coverage")["clips"].items()}

    @property
    def few_clips(self) -> list[str]:
        """Labels with fewer than three usable clips."""
        return list(self._stat("coverage")["few"])

    # --- housekeeping ---

    def close(self) -> None:
        with contextlib.suppress(sqlite3.Error):
            self._db.close()

    def __enter__(self) -> Corpus:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __len__(self) -> int:
        return self.n_units

    def __iter__(self) -> Iterator[np.void]:
        return iter(self.units)

    def __repr__(self) -> str:
        return (f"Corpus({str(self.path)!r}, language={self.language!r}, "
                f"recordings={len(self.recordings)}, frames={self.n_frames}, "
                f"units={self.n_units})")


__all__ = [
    "ARRAY_FILES",
    "CONTEXT_FIELDS",
    "FRAME_DTYPE",
    "INDEX_FILE",
    "SCHEMA_VERSION",
    "UNIT_DTYPE",
    "AudioSource",
    "ClipFrames",
    "Corpus",
    "CorpusShapeRanges",
    "CorpusWriter",
    "RecordingInfo",
    "RecordingLike",
    "UnitClip",
    "is_corpus",
    "recover_interrupted",
]
