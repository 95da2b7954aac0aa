"""Sorted byte lines with binary search: the one layout behind the prebuilt lookup tables in the
user cache (CMUdict's pronunciations, jieba's words, pypinyin's readings; issue #15).

A section is ``N + 1`` uint32 offsets (little-endian) into the text that follows, then the
``N`` lines themselves, sorted by their bytes. Each table puts its own header (magic, format,
counts) in front of one or more sections and reads them from a memory map
(:func:`unitsel.files.map_file`) or an in-memory buffer.
"""

from __future__ import annotations

import array
import mmap
import struct
import sys
from collections.abc import Iterable


def encode_lines(lines: Iterable[bytes]) -> tuple[int, bytes]:
    """The number of lines and the section's bytes (module docstring); the lines are sorted."""
    ordered = sorted(lines)
    offsets, position = [], 0
    for line in ordered:
        offsets.append(position)
        position += len(line)
    offsets.append(position)
    return len(ordered), struct.pack(f"<{len(offsets)}I", *offsets) + b"".join(ordered)


class SortedLines:
    """One section of a table at byte ``start`` of ``data``, holding ``count`` lines.

    Raises ``ValueError`` naming ``what`` (e.g. "pronunciation table") when the section does not
    fit ``data`` or its offsets are not a section's.
    """

    def __init__(self, data: bytes | mmap.mmap, start: int, count: int, what: str):
        text = start + 4 * (count + 1)
        if len(data) < text:
            raise ValueError(f"a truncated {what}")
        offsets = memoryview(data)[start:text].cast("I")
        if sys.byteorder != "little":  # pragma: no cover - the tables are little-endian
            swapped = array.array("I", offsets.tobytes())
            swapped.byteswap()
            offsets = memoryview(swapped)
        if count == 0 or offsets[0] != 0 or len(data) < text + offsets[count]:
            raise ValueError(f"a damaged {what} (its offsets do not fit its size)")
        self._data, self._offsets, self._text, self.count = data, offsets, text, count
        self.end = text + offsets[count]
        """Where the section ends in ``data``."""

    def __len__(self) -> int:
        return self.count

    def line(self, index: int) -> bytes:
        """Line ``index`` (in sorted order)."""
        return self._data[self._text + self._offsets[index]:self._text + self._offsets[index + 1]]

    def starting_with(self, key: bytes) -> bytes | None:
        """The first line at or after ``key`` that begins with it (None when none does)."""
        lo, hi = 0, self.count
        while lo < hi:
            mid = (lo + hi) // 2
            if self.line(mid) < key:
                lo = mid + 1
            else:
                hi = mid
        if lo == self.count:
            return None
        line = self.line(lo)
        return line if line.startswith(key) else None


__all__ = ["SortedLines", "encode_lines"]
