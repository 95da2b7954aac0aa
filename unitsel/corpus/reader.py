"""The one reader of the corpus format (DESIGN.md §6).

:meth:`Corpus.open` opens a corpus directory read-only (many processes can read one at once):
the arrays are memory-mapped, the ``units`` table is loaded as a numpy structured array
(:data:`unitsel.corpus.schema.UNIT_DTYPE`), and the stored statistics are given as data
(:meth:`Corpus.stat`, decoded JSON); the search decodes the ones it uses into its own types
(``unitsel.select.hardness.corpus_hardness``, ``unitsel.select.confusion.corpus_trees``,
``unitsel.select.costs.ShapeRanges.from_corpus``).
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
from collections.abc import Iterator
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from unitsel.corpus.schema import (
    CONTEXT_FIELDS,
    FRAME_DTYPE,
    IMAGE_LANDMARKS_FILE,
    INDEX_FILE,
    LANDMARKS_FILE,
    MASKS_FILE,
    PATCHES_FILE,
    RAW_LANDMARKS_FILE,
    REQUIRED_STATS,
    SCHEMA_CHANGES,
    SCHEMA_VERSION,
    UNIT_COLUMNS,
    UNIT_DTYPE,
    AudioSource,
    ClipFrames,
    CorpusShapeRanges,
    MouthReference,
    RecordingInfo,
)
from unitsel.corpus.validate import (
    CorpusDamagedError,
    check_meta,
    decode_stat,
    decode_stats,
    schema_version_of,
)
from unitsel.errors import UnitselError
from unitsel.text.inventory import get_language
from unitsel.text.utterance import CONTEXT_OFFSETS


def _connect_read_only(index: Path) -> sqlite3.Connection:
    uri = index.resolve().as_uri() + "?mode=ro"
    return sqlite3.connect(uri, uri=True, check_same_thread=False)


def _version_message(path: Path, db: sqlite3.Connection, version: int) -> str:
    """Why a corpus of another schema version cannot be read, and what to do."""
    from unitsel import __version__

    row = db.execute("SELECT value FROM meta WHERE key = 'unitsel_version'").fetchone()
    built = f"unitsel {row[0]}" if row else "another unitsel"
    if version > SCHEMA_VERSION:
        return (f"{path} was built by a newer unitsel ({built}, corpus schema version {version}; "
                f"this unitsel {__version__} reads schema version {SCHEMA_VERSION}); upgrade "
                "unitsel, or rebuild the corpus from its recordings with `corpus-tools build`")
    added = [SCHEMA_CHANGES[v] for v in range(version + 1, SCHEMA_VERSION + 1)
             if v in SCHEMA_CHANGES]
    news = f", which adds {', '.join(added)}" if added else ""
    return (f"{path} was built by an older unitsel ({built}, corpus schema version {version}; "
            f"this unitsel {__version__} reads schema version {SCHEMA_VERSION}{news}); rebuild "
            "it from its recordings with `corpus-tools build`")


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
    patches, masks, landmarks, raw_landmarks, image_landmarks : ndarray (memory-mapped)
        Per-frame arrays indexed by frame row: ``landmarks`` are canonical with the mouth
        normalised (what the search uses; the renderer only with ``normalised_shapes=True``),
        ``raw_landmarks`` the same as measured (the shape the patch pixels show; schema module
        docstring).
    mouth_reference : MouthReference or None
        What the recordings' mouth offsets were taken against.
    """

    def __init__(self, path: Path, db: sqlite3.Connection, require_stats: bool = True):
        self.path = path
        self._db = db
        meta = dict(db.execute("SELECT key, value FROM meta"))
        check_meta(meta, path)
        self.meta = meta
        self.schema_version = schema_version_of(meta["schema_version"], path)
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
        self.stats: dict[str, Any] = decode_stats(db.execute("SELECT name, json FROM stats"),
                                                  path)
        if require_stats:
            missing = [k for k in REQUIRED_STATS if k not in self.stats]
            if missing:
                raise UnitselError(f"{path}: the corpus has no {', '.join(missing)} statistics "
                                   "(its build did not finish); rebuild it")
        self.patches = self._load(PATCHES_FILE, (*self.patch_shape, 3), np.uint8)
        self.masks = self._load(MASKS_FILE, self.patch_shape, np.uint8)
        self.landmarks = self._load(LANDMARKS_FILE, (68, 2), np.float32)
        self.raw_landmarks = self._load(RAW_LANDMARKS_FILE, (68, 2), np.float32)
        reference = meta.get("mouth_reference")
        self.mouth_reference = (None if reference is None else
                                MouthReference.from_dict(json.loads(reference)))
        self.image_landmarks = self._load(IMAGE_LANDMARKS_FILE, (68, 2), np.float32)
        self._by_label: dict[str, np.ndarray] | None = None

    @cached_property
    def geometry(self):
        """The :class:`~unitsel.face.canonical.PatchGeometry` of the stored patches (the meta's
        ``patch_geometry``; :data:`~unitsel.face.canonical.LOWER_FACE` for a corpus that stored
        none). Every user of the patches (renderer, morph mesh, background) takes it from here.

        Raises
        ------
        UnitselError
            When the stored geometry does not describe the stored patch size.
        """
        from unitsel.face.canonical import LOWER_FACE, PatchGeometry

        try:
            geometry = (PatchGeometry.from_dict(self.patch_geometry) if self.patch_geometry
                        else LOWER_FACE)
        except (KeyError, TypeError, ValueError):
            geometry = LOWER_FACE
        if geometry.shape != tuple(self.patch_shape):
            raise UnitselError(f"{self.path}: patches of {self.patch_shape} do not match their "
                               f"stored geometry {geometry.shape}; rebuild the corpus")
        return geometry

    # --- opening ---

    @classmethod
    def open(cls, path: Path | str, *, require_stats: bool = True) -> Corpus:
        """Open the corpus directory at ``path`` read-only.

        Parameters
        ----------
        path : path
            The corpus directory.
        require_stats : bool
            Refuse a corpus without its statistics (:data:`~unitsel.corpus.schema.REQUIRED_STATS`:
            its build did not finish). ``False`` is for the writer reading what it wrote so far
            (``CorpusWriter.open_partial``).

        Raises
        ------
        UnitselError
            When ``path`` is not a corpus, files are missing or damaged, or the corpus was
            written with a different schema version (the message says which, and to rebuild).
        """
        path = Path(path)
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
            version = schema_version_of(row[0], path)
            if version != SCHEMA_VERSION:
                raise UnitselError(_version_message(path, db, version))
            return cls(path, db, require_stats)
        except sqlite3.DatabaseError as error:
            raise CorpusDamagedError(
                path, f"cannot read the corpus index {INDEX_FILE} ({error})") from None
        except UnitselError:
            raise
        except (KeyError, TypeError, ValueError) as error:  # a row that does not decode
            raise CorpusDamagedError(path, f"a table of its index does not decode "
                                     f"({type(error).__name__}: {error})") from None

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
                "audio_stream, audio_offset, audio_rate, audio_channels, notes, alignment_path, "
                "rest_source, rest_frames FROM recordings ORDER BY id"):
            (rid, path, fps, width, height, n, first, n_units, a_path, a_stream, a_off,
             a_rate, a_ch, notes, alignment, rest_source, rest_frames) = row
            audio = (None if a_path is None else
                     AudioSource(a_path, int(a_stream), float(a_off), int(a_rate), int(a_ch)))
            out.append(RecordingInfo(int(rid), path, float(fps), int(width), int(height), int(n),
                                     int(first), int(n_units), audio, tuple(json.loads(notes)),
                                     alignment, str(rest_source), int(rest_frames)))
        return out

    def _read_units(self) -> np.ndarray:
        cols = [c for c in UNIT_COLUMNS if c != "reason"]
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
        """(N, 3) float32: outer height, inner height, width of every frame (NaN when lost),
        of the mouth-normalised landmarks (:attr:`raw_lips` as measured)."""
        t = self.frame_table
        return np.stack([t["lip_outer"], t["lip_inner"], t["lip_width"]], axis=1)

    @cached_property
    def raw_lips(self) -> np.ndarray:
        """(N, 3) float32: the lips as measured, before the mouth normalisation."""
        rows = self._db.execute("SELECT raw_outer, raw_inner, raw_width FROM frames "
                                "ORDER BY row").fetchall()
        return np.array(rows, dtype=np.float64).reshape(-1, 3).astype(np.float32)

    @cached_property
    def mouth_offsets(self) -> np.ndarray:
        """(R, 20, 2): each recording's mouth offset (in :attr:`recordings` order), canonical
        units subtracted from its landmarks 48–67."""
        rows = self._db.execute("SELECT mouth_offset FROM recordings ORDER BY id").fetchall()
        return np.array([json.loads(r[0]) for r in rows], dtype=np.float64).reshape(-1, 20, 2)

    def mouth_offset(self, recording_id: int) -> np.ndarray:
        """(20, 2): the mouth offset of one recording."""
        index = {r.id: k for k, r in enumerate(self.recordings)}[int(recording_id)]
        return self.mouth_offsets[index]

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
                          self.lips[s], self.frame_table["time"][s], self.raw_landmarks[s])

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

    def stat(self, name: str) -> Any:
        """The stored statistics ``name`` as decoded JSON (``corpus_tools.stats`` writes them).

        Raises
        ------
        UnitselError
            When the corpus has no such statistics (the message says to rebuild it).
        """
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

        return decode_stat(self, "duration_model", DurationModel.from_dict)

    @cached_property
    def shape_ranges(self) -> CorpusShapeRanges:
        """Corpus-wide lip height and width ranges (SD normalisation, DESIGN.md §4)."""
        return decode_stat(self, "shape_ranges", CorpusShapeRanges.from_dict)

    @property
    def coverage(self) -> dict[str, int]:
        """Usable clips per label, every label of the inventory (0 where none)."""
        return {k: int(v) for k, v in self.stat("coverage")["clips"].items()}

    @property
    def few_clips(self) -> list[str]:
        """Labels with fewer than three usable clips."""
        return list(self.stat("coverage")["few"])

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
