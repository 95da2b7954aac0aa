"""The job list of ``unitsel batch``: a CSV or JSONL file, one job a row or line.

Columns (CSV header) or keys (JSONL objects):

``text``
    a sentence to say (espeak-ng speaks it; its timings drive the video), or
``alignment`` (with optional ``audio``)
    timed units (TextGrid, .lab, .json, GRID .align) and the sound to mux;
``lang``
    ``zh`` or ``en`` (default: the corpus's language);
``name``
    the output's name, ``OUTDIR/NAME.mp4`` (default: the alignment's stem, or ``line-N``);
``rate``, ``alpha``, ``beta``
    speaking rate (text jobs), the search's weights (default: the command's).

Relative paths are read from the JOBS file's folder. Every row is checked before any work
(:func:`read_jobs`): a bad one becomes an :class:`InvalidJob` naming its line and what is wrong,
and the others still run.
"""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from unitsel.errors import UnitselError

#: The keys a job may have.
FIELDS = ("name", "text", "lang", "rate", "alpha", "beta", "alignment", "audio")
LANGUAGES = ("zh", "en")
_NAME = re.compile(r"^[\w][\w.\-]{0,199}$")


@dataclass(frozen=True)
class Job:
    """One video to make: ``OUTDIR/name.mp4`` from ``text`` or ``alignment`` (+ ``audio``).

    ``line`` is where it is in the JOBS file (1-based; the CSV header is line 1)."""

    line: int
    name: str
    text: str | None = None
    alignment: str | None = None
    audio: str | None = None
    lang: str | None = None
    rate: float = 1.0
    alpha: float | None = None
    beta: float | None = None

    @property
    def output_name(self) -> str:
        return f"{self.name}.mp4"

    def to_dict(self) -> dict[str, Any]:
        return {key: getattr(self, key) for key in ("line", *FIELDS)}


@dataclass(frozen=True)
class InvalidJob:
    """A row of the JOBS file that cannot run: where, and why."""

    line: int
    name: str
    reason: str


def read_jobs(path: str | Path) -> tuple[list[Job], list[InvalidJob]]:
    """The jobs of a ``.csv`` or ``.jsonl`` file (module docstring), and the invalid rows.

    Raises ``UnitselError`` only when the file itself cannot be used (missing, unreadable,
    another suffix, a CSV without a header, no jobs at all)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".jsonl", ".ndjson"):
        raise UnitselError(f"{path}: the job list must be a .csv or .jsonl file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise UnitselError(f"{path}: no such job list") from None
    except UnicodeDecodeError as error:
        raise UnitselError(f"{path}: not UTF-8 text ({error.reason} at byte {error.start})"
                           ) from None
    except OSError as error:
        raise UnitselError(f"{path}: cannot read the job list ({error.strerror})") from None
    rows = _csv_rows(path, text) if suffix == ".csv" else _jsonl_rows(text)
    jobs: list[Job] = []
    invalid: list[InvalidJob] = []
    seen: dict[str, int] = {}
    for line, row in rows:
        name = str(row.get("name") or "") if isinstance(row, dict) else ""
        try:
            job = _job(line, row, path.parent)
            if job.name in seen:
                raise UnitselError(f"name {job.name!r} is already used on line "
                                   f"{seen[job.name]}")
            seen[job.name] = line
            jobs.append(job)
        except UnitselError as error:
            invalid.append(InvalidJob(line, name or f"line-{line}", f"{path}:{line}: {error}"))
    if not jobs and not invalid:
        raise UnitselError(f"{path}: the job list has no jobs")
    return jobs, invalid


def _csv_rows(path: Path, text: str) -> list[tuple[int, Any]]:
    reader = csv.DictReader(text.splitlines())
    if not reader.fieldnames:
        raise UnitselError(f"{path}: a CSV job list needs a header line (e.g. name,text,lang)")
    unknown = [f for f in reader.fieldnames if f and f.strip() not in FIELDS]
    if unknown:
        raise UnitselError(f"{path}:1: unknown column {unknown[0]!r} (columns: "
                           f"{', '.join(FIELDS)})")
    rows = []
    for row in reader:
        clean = {k.strip(): (v.strip() if isinstance(v, str) else v)
                 for k, v in row.items() if k is not None}
        if None in row:  # more cells than the header has columns
            clean["_extra"] = row[None]
        if any(v not in (None, "") for v in clean.values()):
            rows.append((reader.line_num, {k: v for k, v in clean.items() if v != ""}))
    return rows


def _jsonl_rows(text: str) -> list[tuple[int, Any]]:
    rows = []
    for line, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip():
            continue
        try:
            rows.append((line, json.loads(raw)))
        except json.JSONDecodeError as error:
            rows.append((line, _Unparsed(f"not valid JSON ({error.msg} at column "
                                         f"{error.colno})")))
    return rows


@dataclass(frozen=True)
class _Unparsed:
    reason: str


def _job(line: int, row: Any, folder: Path) -> Job:
    if isinstance(row, _Unparsed):
        raise UnitselError(row.reason)
    if not isinstance(row, dict):
        raise UnitselError(f"a job must be a JSON object, got {type(row).__name__}")
    if "_extra" in row:
        raise UnitselError("more cells than the header has columns")
    unknown = [k for k in row if k not in FIELDS]
    if unknown:
        raise UnitselError(f"unknown key {unknown[0]!r} (keys: {', '.join(FIELDS)})")
    text, alignment = _string(row, "text"), _path(row, "alignment", folder)
    audio = _path(row, "audio", folder)
    if text is None and alignment is None:
        raise UnitselError("give a 'text' to say or an 'alignment' (with its 'audio')")
    if text is not None and alignment is not None:
        raise UnitselError("give either 'text' or 'alignment', not both")
    if text is not None and not text.strip():
        raise UnitselError("'text' is empty")
    if audio is not None and alignment is None:
        raise UnitselError("'audio' goes with an 'alignment' (a text job is spoken by "
                           "espeak-ng)")
    lang = _string(row, "lang")
    if lang is not None and lang not in LANGUAGES:
        raise UnitselError(f"'lang' must be one of {', '.join(LANGUAGES)}, got {lang!r}")
    rate = _number(row, "rate")
    if rate is not None and not rate > 0:
        raise UnitselError(f"'rate' must be a positive number, got {rate:g}")
    if rate is not None and alignment is not None:
        raise UnitselError("'rate' applies to a text job; an alignment has its own times")
    alpha, beta = _number(row, "alpha"), _number(row, "beta")
    if alpha is not None and not 0.0 <= alpha <= 1.0:
        raise UnitselError(f"'alpha' must be in [0, 1], got {alpha:g}")
    if beta is not None and not beta >= 0.0:
        raise UnitselError(f"'beta' must be 0 or more, got {beta:g}")
    for key, value in (("alignment", alignment), ("audio", audio)):
        if value is not None and not Path(value).is_file():
            raise UnitselError(f"{key} {value}: no such file")
    name = _string(row, "name")
    if name is None:
        name = Path(alignment).stem if alignment is not None else f"line-{line}"
    if not _NAME.match(name):
        raise UnitselError(f"name {name!r} cannot be a file name (letters, digits, '_', '-' "
                           "and '.', at most 200)")
    return Job(line=line, name=name, text=text, alignment=alignment, audio=audio, lang=lang,
               rate=1.0 if rate is None else rate, alpha=alpha, beta=beta)


def _string(row: dict, key: str) -> str | None:
    value = row.get(key)
    if value is None:
        return None
    if not isinstance(value, str):
        raise UnitselError(f"'{key}' must be a string, got {json.dumps(value)}")
    return value


def _path(row: dict, key: str, folder: Path) -> str | None:
    value = _string(row, key)
    if value is None or not value.strip():
        return None
    path = Path(value).expanduser()
    return str(path if path.is_absolute() else folder / path)


def _number(row: dict, key: str) -> float | None:
    value = row.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise UnitselError(f"'{key}' must be a number, got {json.dumps(value)}")
    try:
        number = float(value)
    except ValueError:
        raise UnitselError(f"'{key}' must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise UnitselError(f"'{key}' must be a finite number, got {value!r}")
    return number


__all__ = ["FIELDS", "InvalidJob", "Job", "read_jobs"]
