"""Checks of a corpus as it is opened, and the full check of ``corpus-tools info --check``.

A corpus that was damaged on disk or edited by hand must not make a traceback: whatever the
reader cannot decode — the schema version, a meta key, a statistics JSON, an array against the
index — raises :class:`CorpusDamagedError`, ``PATH: this corpus is damaged: WHAT; rebuild it
with `corpus-tools build```. :meth:`unitsel.corpus.reader.Corpus.open` runs :func:`check_meta`
and :func:`decode_stats` (cheap, on every open); :func:`verify_corpus` reads everything (every
table row against the arrays, every array byte) and is what ``corpus-tools info --check`` runs.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from unitsel.errors import UnitselError, shorten
from unitsel.text.inventory import LANGUAGES, get_language

if TYPE_CHECKING:
    from unitsel.corpus.reader import Corpus

T = TypeVar("T")

#: Meta keys every corpus has (``unitsel.corpus.schema``).
REQUIRED_META = ("schema_version", "language", "patch_height", "patch_width")
#: Largest patch side accepted from a corpus's meta (pixels).
MAX_PATCH_SIDE = 4096
#: Frames read at a time by :func:`verify_corpus`.
CHUNK = 2048


class CorpusDamagedError(UnitselError):
    """A corpus whose files cannot be decoded; the message says what and to rebuild it."""

    def __init__(self, path: Path | str, what: str):
        super().__init__(f"{path}: this corpus is damaged: {what}; rebuild it with "
                         "`corpus-tools build`")
        self.path = str(path)
        self.what = what


def schema_version_of(value: Any, path: Path | str) -> int:
    """The meta table's ``schema_version`` as an integer (damaged when it is not one)."""
    try:
        return int(str(value).strip())
    except ValueError:
        raise CorpusDamagedError(path, f"its schema version {shorten(repr(value))} is not a "
                                 "number") from None


def check_meta(meta: Mapping[str, str], path: Path | str) -> None:
    """Raise :class:`CorpusDamagedError` unless ``meta`` has every required key with a value
    of its kind (a known language, positive patch sides, JSON patch geometry)."""
    missing = [key for key in REQUIRED_META if key not in meta]
    if missing:
        raise CorpusDamagedError(path, f"its meta table has no {', '.join(missing)}")
    if meta["language"] not in LANGUAGES:
        raise CorpusDamagedError(path, f"its language {shorten(repr(meta['language']))} is "
                                 f"not one of {', '.join(LANGUAGES)}")
    for key in ("patch_height", "patch_width"):
        try:
            side = int(meta[key])
        except (TypeError, ValueError):
            side = -1
        if not 0 < side <= MAX_PATCH_SIDE:
            raise CorpusDamagedError(path, f"its {key} {shorten(repr(meta[key]))} is not a "
                                     f"whole number of pixels in 1..{MAX_PATCH_SIDE}")
    try:
        geometry = json.loads(meta.get("patch_geometry", "{}"))
    except (TypeError, ValueError):
        geometry = None
    if not isinstance(geometry, dict):
        raise CorpusDamagedError(path, "its patch_geometry is not a JSON object")


def decode_stats(rows: Iterable[tuple[str, str]], path: Path | str) -> dict[str, Any]:
    """The ``stats`` table as ``{name: decoded JSON}`` (damaged when one does not decode, or a
    statistic the search reads is not a JSON object)."""
    stats: dict[str, Any] = {}
    for name, text in rows:
        try:
            stats[name] = json.loads(text)
        except (TypeError, ValueError) as error:
            raise CorpusDamagedError(path, f"its {name} statistics are not valid JSON "
                                     f"({error})") from None
        if not isinstance(stats[name], dict):
            raise CorpusDamagedError(path, f"its {name} statistics are a JSON "
                                     f"{type(stats[name]).__name__}, not an object")
    ranges = stats.get("shape_ranges")
    if ranges is not None:
        keys = ("h_min", "h_max", "w_min", "w_max", "o_min", "o_max")
        bad = [k for k in keys if not isinstance(ranges.get(k), int | float)
               or not math.isfinite(ranges[k])]
        if bad:
            raise CorpusDamagedError(path, f"its shape_ranges statistics lack {', '.join(bad)}")
    coverage = stats.get("coverage")
    if coverage is not None and not (isinstance(coverage.get("clips"), dict)
                                     and isinstance(coverage.get("few"), list)):
        raise CorpusDamagedError(path, "its coverage statistics lack the clips or the few "
                                 "labels")
    return stats


def decode_stat(corpus: Corpus, name: str, decode: Callable[[Any], T]) -> T:
    """``decode(corpus.stat(name))``, a decoding failure (a key, type or value the decoder
    does not expect) raised as :class:`CorpusDamagedError` naming the statistics."""
    data = corpus.stat(name)
    try:
        return decode(data)
    except UnitselError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as error:
        raise CorpusDamagedError(corpus.path, f"its {name} statistics do not decode "
                                 f"({type(error).__name__}: {shorten(str(error), 200)})"
                                 ) from None


def verify_corpus(corpus: Corpus) -> list[str]:
    """Everything that is wrong with an open corpus (empty when nothing is): the tables
    against each other and against the arrays, and every array read through once (a file cut
    short or unreadable fails here). The statistics the search decodes are decoded too."""
    problems: list[str] = []
    inventory = get_language(corpus.language)
    row = 0
    for r in corpus.recordings:
        if r.first_row != row:
            problems.append(f"recording {r.id} ({r.path}) starts at array row {r.first_row}, "
                            f"expected {row}")
        if not (r.fps > 0 and math.isfinite(r.fps)) or r.n_frames < 0:
            problems.append(f"recording {r.id} has {r.n_frames} frames at {r.fps} fps")
        row = r.first_row + r.n_frames
    if row != corpus.n_frames:
        problems.append(f"the recordings end at array row {row}, the arrays have "
                        f"{corpus.n_frames} rows")
    table = corpus.frame_table
    if len(table) != corpus.n_frames or not np.array_equal(table["row"],
                                                           np.arange(len(table))):
        problems.append(f"the frames table has {len(table)} rows, not the rows "
                        f"0..{corpus.n_frames - 1} of the arrays")
    units = corpus.units
    by_id = corpus.recordings_by_id
    for u in units:
        rec = by_id.get(int(u["recording"]))
        where = f"unit {int(u['id'])} ({u['label']})"
        if rec is None:
            problems.append(f"{where} belongs to no recording ({int(u['recording'])})")
            continue
        if not (u["first_frame"] >= 0 and u["n_frames"] > 0
                and u["first_frame"] + u["n_frames"] <= rec.n_frames):
            problems.append(f"{where} has frames {int(u['first_frame'])}+{int(u['n_frames'])}, "
                            f"outside the {rec.n_frames} frames of recording {rec.id}")
        if str(u["label"]) not in inventory:
            problems.append(f"{where}: the label is not in the {corpus.language} inventory")
        if len(problems) > 20:
            break
    for r in corpus.recordings:
        ids = corpus.units_of(r.id)
        if len(ids) != r.n_units or not np.array_equal(units["position"][ids],
                                                       np.arange(len(ids))):
            problems.append(f"recording {r.id} lists {r.n_units} units, the units table has "
                            f"{len(ids)} (positions not 0..{len(ids) - 1})")
    for name in ("patches", "masks", "landmarks", "raw_landmarks", "image_landmarks"):
        array = getattr(corpus, name)
        try:
            for start in range(0, array.shape[0], CHUNK):
                np.asarray(array[start:start + CHUNK]).sum()
        except (OSError, ValueError) as error:
            problems.append(f"{name} cannot be read ({error})")
    for name in ("duration_model", "shape_ranges", "coverage"):
        try:
            getattr(corpus, name)
        except UnitselError as error:
            problems.append(getattr(error, "what", str(error)))
    return problems


__all__ = ["MAX_PATCH_SIDE", "REQUIRED_META", "CorpusDamagedError", "check_meta",
           "decode_stat", "decode_stats", "schema_version_of", "verify_corpus"]
