"""The one writer of the corpus format, and recovery from interrupted builds (DESIGN.md §6).

:class:`CorpusWriter` writes a corpus into a temporary directory next to the output and renames it
into place only when complete (an existing corpus is replaced at the very end), so a killed build
never damages an existing corpus. :func:`recover_interrupted` tidies what a killed build left
behind (and restores a corpus a build was replacing).

Mouth normalisation (DESIGN.md §4) needs every recording before any offset is known (the
reference is a median over recordings), so :meth:`CorpusWriter.add_recording` stores a
recording's measured values (``raw_landmarks.npy``, the frames' ``raw_*`` lips) and
:meth:`CorpusWriter.normalise` then writes the normalised ones (``landmarks.npy``, the lip
columns, the units' lip summaries) of every recording added since, given their offsets (which
``corpus_tools.normalise`` estimates). A recording still pending when the corpus is read or
committed is stored with a zero offset (``rest_source = "none"``).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import secrets
import shutil
import sqlite3
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from unitsel.corpus.arrays import GrowingArray
from unitsel.corpus.reader import Corpus
from unitsel.corpus.schema import (
    ARRAY_FILES,
    IMAGE_LANDMARKS_FILE,
    INDEX_FILE,
    LANDMARKS_FILE,
    MASKS_FILE,
    MOUTH_POINTS,
    PATCHES_FILE,
    RAW_LANDMARKS_FILE,
    SCHEMA_VERSION,
    SQL_SCHEMA,
    UNIT_COLUMNS,
    MouthOffset,
    MouthReference,
    RecordingLike,
    UnitClip,
    lip_summary,
)
from unitsel.errors import UnitselError
from unitsel.face.canonical import lip_measurements
from unitsel.files import STALE_AGE, describe_os_error, pid_alive
from unitsel.text.inventory import get_language

_BUILD_MARK = "BUILDING"  # present only in a temporary directory while a build writes it

def _nan_to_none(value: float) -> float | None:
    value = float(value)
    return None if not np.isfinite(value) else value


def _temp_name(output: Path, kind: str) -> Path:
    return output.parent / f".{output.name}.{kind}-{secrets.token_hex(4)}"


def _untouched_for(folder: Path, seconds: float) -> bool:
    """Whether nothing in ``folder`` was written for ``seconds``."""
    try:
        newest = max(p.stat().st_mtime for p in [folder, *folder.iterdir()])
    except (OSError, ValueError):
        return False
    return time.time() - newest > seconds


def recover_interrupted(output: Path) -> list[str]:
    """Tidy what an interrupted build left next to ``output``; return what was done.

    Temporary build directories whose builder is no longer running (its PID, in the
    directory's ``BUILDING`` mark, is dead, or alive but nothing was written for
    :data:`unitsel.files.STALE_AGE`) are deleted. If a build was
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
        if pid > 0 and pid_alive(pid) and not _untouched_for(tmp, STALE_AGE):
            continue  # a build that runs (a live PID untouched for a day was reused)
        shutil.rmtree(tmp, ignore_errors=True)
        done.append(f"removed the temporary directory {tmp} of an interrupted build")
    for old in sorted(output.parent.glob(f".{output.name}.old-*")):
        if old.is_symlink():  # a link that a build of an older unitsel moved aside
            old.unlink(missing_ok=True)
            done.append(f"removed {old}, a link left over from a replaced corpus")
            continue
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
    directory and leaves ``output`` untouched. An ``output`` that is a symlink is followed:
    the corpus is written beside the folder it points to and replaces it, the link stays.
    """

    def __init__(self, output: Path | str, language: str, patch_shape: tuple[int, int],
                 patch_geometry: Mapping | None = None, append: bool = False):
        self.output = Path(output)
        self.notes: list[str] = []
        if self.output.is_symlink():  # replace the corpus where the link points
            self.notes += recover_interrupted(self.output)
            self.output = Path(os.path.realpath(self.output))
        self.language = get_language(language).code
        self.patch_shape = (int(patch_shape[0]), int(patch_shape[1]))
        self.patch_geometry = dict(patch_geometry or {})
        self.append = append
        self.notes += recover_interrupted(self.output)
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
        try:
            self.tmp.mkdir()
            (self.tmp / _BUILD_MARK).write_text(f"{os.getpid()}\n")
        except OSError as error:
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise UnitselError(f"{self.output}: cannot write a corpus in the folder "
                               f"{self.output.parent} ({describe_os_error(error)})") from None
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
        self._patches = GrowingArray(self.tmp / PATCHES_FILE, np.uint8, (h, w, 3), existing)
        self._masks = GrowingArray(self.tmp / MASKS_FILE, np.uint8, (h, w), existing)
        self._landmarks = GrowingArray(self.tmp / LANDMARKS_FILE, np.float32, (68, 2), existing)
        self._raw_landmarks = GrowingArray(self.tmp / RAW_LANDMARKS_FILE, np.float32, (68, 2),
                                           existing)
        self._pending: list[tuple[int, int, int]] = []  # (recording, first row, frames)
        self._image_landmarks = GrowingArray(self.tmp / IMAGE_LANDMARKS_FILE, np.float32,
                                              (68, 2), existing)

    def _connect(self) -> None:
        self.db = sqlite3.connect(self.tmp / INDEX_FILE)
        self.db.execute("PRAGMA synchronous = OFF")  # a temporary file: a crash discards it

    def _start_empty(self) -> None:
        self._connect()
        self.db.executescript(SQL_SCHEMA)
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
        self.reference: MouthReference | None = None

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
            self.reference = existing.mouth_reference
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
        """Write one measured recording and its unit clips; return its recording id.

        Its normalised values are written by :meth:`normalise` (module docstring); until then
        they are the measured ones.
        """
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
            "INSERT INTO recordings VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
            (rec_id, str(track.path), float(track.fps), int(track.width), int(track.height), n,
             first_row, len(units),
             None if audio is None else str(audio.path),
             None if audio is None else int(audio.stream_index),
             None if audio is None else float(audio.offset),
             None if audio is None else int(audio.sample_rate),
             None if audio is None else int(audio.channels),
             json.dumps(list(track.notes), ensure_ascii=False),
             None if alignment_path is None else str(alignment_path),
             json.dumps(MouthOffset.zero().offset.tolist()), "none", 0))
        values = np.column_stack([
            np.arange(first_row, first_row + n), np.full(n, rec_id), np.arange(n),
            np.asarray(track.times, dtype=np.float64),
            np.asarray(track.lost, dtype=bool), np.asarray(track.unreliable, dtype=bool),
            np.asarray(track.lips, dtype=np.float64), np.asarray(track.lips, dtype=np.float64),
            np.asarray(track.to_canonical, dtype=np.float64).reshape(n, 6)]).astype(object)
        values[:, :3] = values[:, :3].astype(np.int64)  # integers stay integers
        values[:, 4:6] = values[:, 4:6].astype(np.int64)
        values[:, 6:][~np.isfinite(values[:, 6:].astype(np.float64))] = None  # NaN -> NULL
        self.db.executemany("INSERT INTO frames VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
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
        placeholders = ",".join("?" * len(UNIT_COLUMNS))
        self.db.executemany(f"INSERT INTO units VALUES ({placeholders})", rows)
        self._patches.append(track.patches)
        self._masks.append(track.masks)
        self._raw_landmarks.append(np.asarray(track.canonical, dtype=np.float32))
        self._pending.append((rec_id, first_row, n))
        self._image_landmarks.append(np.asarray(track.landmarks, dtype=np.float32))
        self.db.commit()
        self.n_rows += n
        self.next_recording += 1
        self.next_unit += len(units)
        self.paths.add(str(track.path))
        return rec_id

    @property
    def pending_recordings(self) -> list[int]:
        """Ids of the recordings added since the last :meth:`normalise`."""
        return [rec_id for rec_id, _, _ in self._pending]

    def normalise(self, offsets: Mapping[int, MouthOffset],
                  reference: MouthReference | None = None) -> None:
        """Write the normalised values of every pending recording (module docstring).

        Parameters
        ----------
        offsets : mapping of recording id to MouthOffset
            A pending recording missing here gets a zero offset.
        reference : MouthReference, optional
            What the offsets were taken against (stored in the meta table, for ``--append``).
        """
        unknown = set(offsets) - set(self.pending_recordings)
        if unknown:
            raise ValueError(f"mouth offsets for recordings {sorted(unknown)}, which are not "
                             "pending")
        for rec_id, first_row, n in self._pending:
            offset = offsets.get(rec_id) or MouthOffset.zero()
            raw = self._raw_landmarks.read(first_row, first_row + n)
            landmarks = raw.copy()
            landmarks[:, MOUTH_POINTS] -= offset.offset.astype(np.float32)
            self._landmarks.append(landmarks)
            self.db.execute("UPDATE recordings SET mouth_offset = ?, rest_source = ?, "
                            "rest_frames = ? WHERE id = ?",
                            (json.dumps(np.round(offset.offset, 7).tolist()), offset.source,
                             int(offset.n_frames), rec_id))
            if np.any(offset.offset):
                self._write_lips(rec_id, first_row, lip_measurements(landmarks))
        self._pending.clear()
        if reference is not None:
            self.reference = reference
            self.db.execute("INSERT OR REPLACE INTO meta VALUES ('mouth_reference', ?)",
                            (json.dumps(reference.to_dict()),))
        self.db.commit()

    def _write_lips(self, rec_id: int, first_row: int, lips: np.ndarray) -> None:
        """Normalised lips of one recording's frames and its units' lip summaries."""
        n = len(lips)
        values = [(*(_nan_to_none(v) for v in lips[k]), first_row + k) for k in range(n)]
        self.db.executemany("UPDATE frames SET lip_outer = ?, lip_inner = ?, lip_width = ? "
                            "WHERE row = ?", values)
        fields = ("h_first", "h_last", "h_mean", "w_first", "w_last", "w_mean", "o_first",
                  "o_last", "o_mean")
        rows = []
        for unit_id, first, count in self.db.execute(
                "SELECT id, first_frame, n_frames FROM units WHERE recording = ?", (rec_id,)):
            summary = lip_summary(lips[first:first + count])
            rows.append((*(_nan_to_none(summary[f]) for f in fields), unit_id))
        assignments = ", ".join(f"{f} = ?" for f in fields)
        self.db.executemany(f"UPDATE units SET {assignments} WHERE id = ?", rows)

    def flush_arrays(self) -> None:
        """Finish the arrays (write their final headers) so the corpus can be read; pending
        recordings are stored without normalisation."""
        if self._pending:
            self.normalise({})
        for array in (self._patches, self._masks, self._landmarks, self._raw_landmarks,
                      self._image_landmarks):
            array.close()

    def open_partial(self) -> Corpus:
        """Read the corpus written so far (for computing statistics); arrays are finished."""
        self.flush_arrays()
        self.db.commit()
        return Corpus.open(self.tmp, require_stats=False)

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
        for name in ("_patches", "_masks", "_landmarks", "_raw_landmarks", "_image_landmarks"):
            array = getattr(self, name, None)
            if array is not None:
                with contextlib.suppress(OSError, ValueError):
                    array.discard()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self) -> CorpusWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None or not self._committed:
            self.abort()
