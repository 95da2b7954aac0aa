"""HTK label files (``.lab``) (DESIGN.md §3).

One interval per line, ``START END LABEL``, times in HTK's units of 100 ns (10 000 000 per
second)::

    0 5000000 sil
    5000000 5900000 j
    5900000 8000000 ing1

Reading
    Anything after the label on a line (HTK scores, auxiliary labels) is ignored; blank lines
    and lines starting with ``#`` are skipped; only the first label level is read (reading stops
    at a ``///`` line). HTS full-context labels (``x^sil-b+a=...``) are read as their current
    phone (between ``-`` and ``+``). A line with a label but no times, or with fewer fields,
    is an error naming the line: a label file without times is a transcript, not an
    alignment. If a time has a decimal point (wavesurfer/Audacity-style ``0.25 0.41 a``) the
    whole file is read in seconds. Labels are mapped as in TextGrids
    (:mod:`unitsel.alignment.intervals`); gaps between lines are silence; out-of-order or
    overlapping lines, negative times and unknown labels raise
    :class:`~unitsel.errors.AlignmentError` naming the file and line.

Writing
    One ``START END LABEL`` line per unit, integer 100 ns times, unit labels with the tone
    digit on Mandarin finals (``iii4``), silence as ``sil``. Words are not stored.
"""

from __future__ import annotations

import re
from pathlib import Path

from unitsel.alignment.base import AlignmentFormat
from unitsel.alignment.intervals import PhoneInterval, check_intervals, fill_gaps, phones_to_units
from unitsel.errors import AlignmentError
from unitsel.text.inventory import get_language
from unitsel.text.phone_labels import unit_label
from unitsel.text.phones_zh import PHONE_SETS
from unitsel.text.utterance import Utterance

#: HTK time units per second (100 ns).
HTK_UNITS_PER_SECOND = 10_000_000

_INTEGER_RE = re.compile(r"^[+-]?\d+$")
_NUMBER_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_HTS_CONTEXT_RE = re.compile(r"^[^-+]*\^[^-+]*-([^+]+)\+")
_LINE_RE = re.compile(rb"^\s*[+-]?[\d.]+\s+[+-]?[\d.]+\s+\S")


class HtkLabFormat(AlignmentFormat):
    """HTK label files (``.lab``).

    Parameters
    ----------
    phone_set : {"auto", "pinyin", "ipa"}
        Mandarin label convention (see :mod:`unitsel.text.phones_zh`).
    """

    name = "htk"
    suffixes = (".lab",)

    def __init__(self, phone_set: str = "auto"):
        if phone_set not in PHONE_SETS:
            raise ValueError(f"unknown phone set {phone_set!r}: use one of {', '.join(PHONE_SETS)}")
        self.phone_set = phone_set

    def sniff(self, path: Path, head: bytes) -> bool:
        """By suffix, or when the first lines are ``START END LABEL`` with times that look like
        HTK's (whole multiples of 0.1 ms)."""
        if path.suffix.lower() in self.suffixes:
            return True
        lines = head.splitlines()
        if not head.endswith(b"\n"):
            lines = lines[:-1]  # the last line may be cut off
        lines = [line for line in lines if line.strip()]
        if not lines or not all(_LINE_RE.match(line) for line in lines):
            return False
        try:
            times = [int(t) for line in lines for t in line.split()[:2]]
        except ValueError:
            return False
        return all(t % 1000 == 0 for t in times)

    def read(self, path: Path, language: str) -> Utterance:
        """Read an HTK label file (see the module docstring).

        Raises
        ------
        AlignmentError
            Naming the file and the line at fault.
        """
        path = Path(path)
        source = str(path)
        inventory = get_language(language)
        phones = check_intervals(_parse(path), source)
        if not phones:
            raise AlignmentError("the file has no 'START END LABEL' lines", source)
        phones = fill_gaps(phones)
        units = phones_to_units(phones, inventory.code, source, None, self.phone_set)
        return Utterance(inventory.code, tuple(units), (), source)

    def write(self, utterance: Utterance, path: Path) -> None:
        """Write one ``START END LABEL`` line per unit, times in 100 ns.

        Raises
        ------
        AlignmentError
            For an utterance without units, or when the file cannot be written.
        """
        path = Path(path)
        if not utterance.units:
            raise AlignmentError("the utterance has no units to write", str(path))
        lines = [f"{_ticks(u.start)} {_ticks(u.end)} {unit_label(u)}" for u in utterance.units]
        try:
            path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        except OSError as error:
            raise AlignmentError(f"cannot write the file: {error.strerror or error}",
                                 str(path)) from None


def _ticks(seconds: float) -> int:
    return round(seconds * HTK_UNITS_PER_SECOND)


def _parse(path: Path) -> list[PhoneInterval]:
    source = str(path)
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise AlignmentError(f"cannot read the file: {error.strerror or error}", source) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise AlignmentError(f"not a UTF-8 text file (byte {error.start}); an HTK label file is "
                             "plain text with 'START END LABEL' lines", source) from None

    rows: list[tuple[int, str, str, str]] = []
    for line_no, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        if stripped == "///":
            break  # only the first label level
        fields = stripped.split()
        if len(fields) < 3 or not (_NUMBER_RE.match(fields[0]) and _NUMBER_RE.match(fields[1])):
            raise AlignmentError(
                f"line {line_no}: expected 'START END LABEL' with times in 100 ns units, found "
                f"{stripped!r}; a label file without times is a transcript, not an alignment",
                source)
        rows.append((line_no, fields[0], fields[1], fields[2]))

    seconds = any(not _INTEGER_RE.match(t) for _, a, b, _ in rows for t in (a, b))
    divisor = 1 if seconds else HTK_UNITS_PER_SECOND  # dividing keeps 2800000 → 0.28 exact
    intervals = []
    for number, (line_no, a, b, label) in enumerate(rows, start=1):
        context = _HTS_CONTEXT_RE.match(label)
        if context:
            label = context.group(1)
        intervals.append(PhoneInterval(label, float(a) / divisor, float(b) / divisor, number,
                                       line=line_no))
    return intervals


__all__ = ["HTK_UNITS_PER_SECOND", "HtkLabFormat"]
