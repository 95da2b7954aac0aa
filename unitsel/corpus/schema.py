"""The on-disk layout of a corpus and the records its writer takes and its reader gives
(DESIGN.md §6).

A corpus is one directory::

    CORPUS/
      index.sqlite       meta, recordings, frames, units, stats (JSON) tables
      patches.npy        (N, H, W, 3) uint8   canonical lower-face patch of every frame
      masks.npy          (N, H, W)    uint8   its blend mask
      landmarks.npy      (N, 68, 2)   float32 canonical landmarks, mouth normalised (rows 48–67)
      raw_landmarks.npy  (N, 68, 2)   float32 the same as measured (what the patch shows)
      image_landmarks.npy (N, 68, 2)  float32 the measured landmarks in image pixels

``N`` is the number of frames of all recordings; a frame's ``row`` (in the ``frames`` table)
indexes the arrays. The arrays are plain ``.npy`` files opened with ``np.load(mmap_mode="r",
allow_pickle=False)``; nothing in a corpus is ever unpickled, so a corpus from someone else cannot
run code.

Per-recording mouth normalisation (DESIGN.md §4; estimated by ``corpus_tools.normalise``)
    Each recording has a mouth offset, 20 canonical points subtracted from its landmarks 48–67:
    its rest mouth minus the corpus's reference rest mouth. ``landmarks.npy``, the frames' lip
    columns and the units' lip summaries are the normalised values (what statistics, costs and
    the guide read, and the renderer with ``normalised_shapes=True``); ``raw_landmarks.npy``
    and the frames' ``raw_*`` lip columns keep the measured ones (the patch pixels show the raw
    shape). Only the mouth is offset: the jaw, nose and eyes are as measured.

Tables of ``index.sqlite`` (:data:`SQL_SCHEMA`):
``meta(key, value)``
    ``schema_version``, ``language``, ``unitsel_version``, ``created``, ``updated``,
    ``patch_height``, ``patch_width``, ``patch_geometry`` (JSON of
    ``unitsel.face.canonical.PatchGeometry``), ``mouth_reference`` (JSON of
    :class:`MouthReference`, absent when no recording was normalised).
``recordings``
    ``id, path, fps, width, height, n_frames, first_row, n_units``, the audio track
    (``audio_path, audio_stream, audio_offset, audio_rate, audio_channels``, NULL without
    audio), ``notes`` (JSON list), ``alignment_path``, and the mouth normalisation:
    ``mouth_offset`` (JSON, 20 x 2 canonical units), ``rest_source`` (``silence``, ``all
    frames`` or ``none``) and ``rest_frames`` (frames it was estimated on). Paths are absolute.
``frames``
    ``row`` (into the arrays), ``recording, frame_index, time, lost, unreliable``, lip outer
    height, inner height and width (``lip_outer, lip_inner, lip_width``, canonical units, NULL
    where the face is lost; normalised), the same measured (``raw_outer, raw_inner,
    raw_width``) and the image → canonical similarity ``m00 … m12`` (2x3, row-major).
``units``
    ``id, recording, position`` (index in the recording), ``label, kind, viseme, tone`` (NULL
    for units without one), context ``ctx_m2, ctx_m1, ctx_p1, ctx_p2`` (``sil`` past the edges),
    alignment ``start, end`` (s), frames ``first_frame, n_frames`` (recording frame indices,
    frame-centre rule of ``corpus_tools.build``), ``short`` (shorter than a frame: given the
    nearest frame), first/last/mean inner height ``h_*``, width ``w_*`` and outer height
    ``o_*`` (normalised; :func:`lip_summary`), and ``usable, reason`` (why a unit is not
    usable, e.g. face lost).
``stats(name, json)``
    ``duration_model``, ``hardness``, ``trees``, ``shape_ranges``, ``coverage``, ``features``,
    ``counts`` (see ``corpus_tools.stats``).

Units (clips) keep the recording and their position in it: unit ids are numbered in recording
order, so clip ``i + 1`` follows clip ``i`` when both have the same recording
(:meth:`unitsel.corpus.reader.Corpus.consecutive`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

#: Version of the on-disk layout. Bump it whenever a table, column or array changes.
SCHEMA_VERSION = 2

#: What each schema version added (named in the message that asks to rebuild an older corpus).
SCHEMA_CHANGES = {2: "per-recording mouth normalisation"}

INDEX_FILE = "index.sqlite"
PATCHES_FILE = "patches.npy"
MASKS_FILE = "masks.npy"
LANDMARKS_FILE = "landmarks.npy"
RAW_LANDMARKS_FILE = "raw_landmarks.npy"
IMAGE_LANDMARKS_FILE = "image_landmarks.npy"
ARRAY_FILES = (PATCHES_FILE, MASKS_FILE, LANDMARKS_FILE, RAW_LANDMARKS_FILE, IMAGE_LANDMARKS_FILE)

MOUTH_POINTS = slice(48, 68)
"""Rows of the mouth in the 68 landmarks (outer lip 48–59, inner 60–67): what is normalised."""
N_MOUTH_POINTS = 20

#: The SQLite schema (DESIGN.md §6): meta, recordings, frames, units, stats.
SQL_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE recordings (
    id INTEGER PRIMARY KEY, path TEXT NOT NULL, fps REAL NOT NULL,
    width INTEGER NOT NULL, height INTEGER NOT NULL, n_frames INTEGER NOT NULL,
    first_row INTEGER NOT NULL, n_units INTEGER NOT NULL,
    audio_path TEXT, audio_stream INTEGER, audio_offset REAL, audio_rate INTEGER,
    audio_channels INTEGER, notes TEXT NOT NULL, alignment_path TEXT,
    mouth_offset TEXT NOT NULL, rest_source TEXT NOT NULL, rest_frames INTEGER NOT NULL
);
CREATE TABLE frames (
    row INTEGER PRIMARY KEY, recording INTEGER NOT NULL REFERENCES recordings(id),
    frame_index INTEGER NOT NULL, time REAL NOT NULL,
    lost INTEGER NOT NULL, unreliable INTEGER NOT NULL,
    lip_outer REAL, lip_inner REAL, lip_width REAL,
    raw_outer REAL, raw_inner REAL, raw_width REAL,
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

#: Columns of the ``units`` table, in table order.
UNIT_COLUMNS = ("id", "recording", "position", "label", "kind", "viseme", "tone", "ctx_m2",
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

#: The statistics a finished corpus has (``Corpus.open`` checks them).
REQUIRED_STATS = ("duration_model", "hardness", "trees", "shape_ranges", "coverage")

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
    ``rest_source`` and ``rest_frames`` say how its mouth offset was estimated
    (:class:`MouthOffset`; the offset itself is ``Corpus.mouth_offset(id)``).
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
    rest_source: str = "none"
    rest_frames: int = 0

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


def lip_summary(lips: np.ndarray) -> dict[str, float]:
    """A unit's lip fields of its frames' ``(n, 3)`` lips (outer, inner height, width): first,
    last and mean (over the finite values; NaN when none) of inner height ``h_*``, width ``w_*``
    and outer height ``o_*``."""
    lips = np.asarray(lips, dtype=np.float64)
    out = {}
    for prefix, column in (("h", 1), ("w", 2), ("o", 0)):
        values = lips[:, column]
        finite = values[np.isfinite(values)]
        out[f"{prefix}_first"] = float(values[0])
        out[f"{prefix}_last"] = float(values[-1])
        out[f"{prefix}_mean"] = float(finite.mean()) if finite.size else float("nan")
    return out


REST_SOURCES = ("silence", "all frames", "none")
"""How a recording's mouth offset was estimated: on its silent frames, on all its frames (too
few silent ones), or not at all (offset zero)."""


@dataclass(frozen=True, eq=False)
class MouthOffset:
    """One recording's mouth normalisation (module docstring).

    Attributes
    ----------
    offset : ndarray, shape (20, 2)
        Canonical units subtracted from its landmarks 48–67.
    source : str
        One of :data:`REST_SOURCES`.
    n_frames : int
        Frames the rest mouth was estimated on.
    """

    offset: np.ndarray
    source: str
    n_frames: int

    def __post_init__(self) -> None:
        offset = np.asarray(self.offset, dtype=np.float64)
        if offset.shape != (N_MOUTH_POINTS, 2) or not np.isfinite(offset).all():
            raise ValueError(f"a mouth offset is 20 finite (x, y) points, got {offset.shape}")
        if self.source not in REST_SOURCES:
            raise ValueError(f"rest source {self.source!r}: use one of {REST_SOURCES}")
        object.__setattr__(self, "offset", offset)

    @classmethod
    def zero(cls) -> MouthOffset:
        """No normalisation."""
        return cls(np.zeros((N_MOUTH_POINTS, 2)), "none", 0)


@dataclass(frozen=True, eq=False)
class MouthReference:
    """The corpus's reference mouths the offsets are taken against (canonical, 20 x 2 each).

    ``rest``: the median over recordings of their rest (silent-frame) mouths; ``overall``: the
    median over recordings of their all-frame median mouths, for recordings with too few silent
    frames (None when no recording gave one). ``recordings``: how many were pooled.
    """

    rest: np.ndarray | None
    overall: np.ndarray | None
    recordings: int

    def to_dict(self) -> dict:
        def points(a):
            return None if a is None else np.round(np.asarray(a, np.float64), 7).tolist()

        return {"rest": points(self.rest), "overall": points(self.overall),
                "recordings": int(self.recordings)}

    @classmethod
    def from_dict(cls, data: Mapping) -> MouthReference:
        def points(a):
            return None if a is None else np.asarray(a, dtype=np.float64).reshape(
                N_MOUTH_POINTS, 2)

        return cls(points(data.get("rest")), points(data.get("overall")),
                   int(data.get("recordings", 0)))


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
    ``w``, outer height ``o``); ``unitsel.select.costs.ShapeRanges.from_corpus`` makes the SD
    normalisers of them."""

    h_min: float
    h_max: float
    w_min: float
    w_max: float
    o_min: float
    o_max: float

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
        Canonical landmarks, mouth normalised; ``mouth`` gives rows 48–67.
    raw_landmarks : ndarray, (n, 68, 2) float32
        Canonical landmarks as measured: the shape the patches show.
    lips : ndarray, (n, 3) float32
        Outer height, inner height, width per frame (normalised).
    times : ndarray, (n,)
        Frame times in the recording (s).
    """

    rows: range
    patches: np.ndarray
    masks: np.ndarray
    landmarks: np.ndarray
    lips: np.ndarray
    times: np.ndarray
    raw_landmarks: np.ndarray | None = None

    @property
    def mouth(self) -> np.ndarray:
        return self.landmarks[:, 48:68]

    def __len__(self) -> int:
        return len(self.rows)
