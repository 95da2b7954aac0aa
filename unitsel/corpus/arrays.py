"""Growable ``.npy`` files: the corpus arrays written frame by frame (DESIGN.md §6).

The writer appends each recording's frames to a file that starts with a fixed-length
version 1.0 header and rewrites that header with the final length when it closes; the result is
an ordinary ``.npy`` file that ``np.load(mmap_mode="r", allow_pickle=False)`` reads.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from unitsel.errors import UnitselError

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


class GrowingArray:
    """An ``.npy`` file written frame by frame: data appended, header rewritten with the final
    length on :meth:`close` (no pickle, loadable by ``np.load(mmap_mode="r")``).

    Parameters
    ----------
    path : Path
        The file to write.
    dtype : dtype
        Type of the items.
    item_shape : tuple of int
        Shape of one item (a frame's patch, mask or landmarks).
    existing : bool
        Append to the array already at ``path`` (its type and item shape must match).
    """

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
        """Append ``values`` (shape ``(n, *item_shape)``) to the file."""
        values = np.asarray(values)
        if values.shape[1:] != self.item_shape:
            raise ValueError(f"{self.path.name}: expected items of shape {self.item_shape}, "
                             f"got {values.shape[1:]}")
        self._file.write(np.ascontiguousarray(values, dtype=self.dtype).tobytes())
        self.rows += values.shape[0]

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start:stop`` written so far (a copy; the file stays open for appending)."""
        if not 0 <= start <= stop <= self.rows:
            raise ValueError(f"{self.path.name}: rows {start}:{stop} outside 0:{self.rows}")
        self._file.flush()
        item = int(np.prod(self.item_shape)) * self.dtype.itemsize
        with open(self.path, "rb") as f:
            f.seek(_NPY_HEADER_BYTES + start * item)
            data = f.read((stop - start) * item)
        return np.frombuffer(data, dtype=self.dtype).reshape(stop - start, *self.item_shape).copy()

    def close(self) -> None:
        """Write the final header and close the file (again: nothing happens)."""
        if self._file.closed:
            return
        self._file.seek(0)
        self._file.write(_npy_header(self.dtype, (self.rows, *self.item_shape)))
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()

    def discard(self) -> None:
        """Close the file without finishing its header (its build is being thrown away)."""
        self._file.close()
