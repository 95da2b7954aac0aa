"""jieba's word segmentation (``jieba.cut(text, HMM=False)``) over a prebuilt, memory-mapped
word table (issue #15: start-up).

jieba loads its whole prefix dictionary (about 500 000 entries, ~0.9 s of CPU) in every process
that cuts a sentence. The words and frequencies of its ``dict.txt`` are instead written once
into a sorted binary table in the user cache, like the CMUdict table of
:mod:`unitsel.text.pronunciations`, and the segmenter's steps — the DAG of dictionary words
from each character, the maximum-probability route, the grouping of single Latin letters and
digits — are jieba's own, done with binary searches on the map. The words it gives are
exactly jieba's (a test compares them on many sentences).

The table
    ``jieba-<jieba version>-<size of dict.txt>.v<FORMAT>.table`` in
    :func:`unitsel.files.user_cache_dir`: the magic ``b"UNITSELJIEBA"`` and the format number
    (16 bytes), the entry count ``N`` and the sum of all frequencies (uint32, uint64,
    little-endian), ``N + 1`` uint32 offsets, and ``N`` lines ``word\\tfrequency`` sorted by
    their UTF-8 bytes. Written atomically; a read-only cache keeps it in memory.
"""

from __future__ import annotations

import functools
import importlib.metadata
import importlib.util
import math
import mmap
import re
import struct
from collections.abc import Iterator
from pathlib import Path

from unitsel.files import cached, map_file, user_cache_dir
from unitsel.text.sorted_lines import SortedLines, encode_lines

FORMAT = 1
MAGIC = b"UNITSELJIEBA" + bytes([FORMAT]) + b"\0\0\0"
_HEADER = struct.Struct("<16sIQ")

# jieba's own expressions (jieba/__init__.py: re_han_default, re_skip_default, re_eng)
_HAN = re.compile("([\u4E00-\u9FD5a-zA-Z0-9+#&\\._%\\-]+)", re.U)
_SKIP = re.compile("(\r\n|\\s)", re.U)
_ENG = re.compile("[a-zA-Z0-9]", re.U)


def jieba_dict_file() -> Path:
    """jieba's ``dict.txt`` (found without importing jieba)."""
    spec = importlib.util.find_spec("jieba")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("the jieba package is not installed (pip install jieba)")
    return Path(next(iter(spec.submodule_search_locations))) / "dict.txt"


def read_jieba_dict(path: Path) -> tuple[dict[str, int], int]:
    """``{word: frequency}`` and the total of jieba's dictionary, as its ``gen_pfdict`` reads
    it (a repeated word keeps its last frequency; every line counts in the total)."""
    words: dict[str, int] = {}
    total = 0
    with open(path, "rb") as stream:
        for raw in stream:
            line = raw.strip().decode("utf-8")
            if not line:
                continue
            word, freq = line.split(" ")[:2]
            words[word] = int(freq)
            total += int(freq)
    return words, total


def encode_table(words: dict[str, int], total: int) -> bytes:
    """The table's bytes (module docstring)."""
    count, section = encode_lines(word.encode("utf-8") + b"\t" + str(freq).encode("ascii")
                                  for word, freq in words.items())
    return _HEADER.pack(MAGIC, count, total) + section


class WordTable:
    """Binary search over the table's bytes: jieba's ``FREQ`` without building it."""

    def __init__(self, data: bytes | mmap.mmap):
        if len(data) < _HEADER.size:
            raise ValueError("a word table shorter than its header")
        magic, count, total = _HEADER.unpack_from(data, 0)
        if magic != MAGIC:
            raise ValueError("not a unitsel word table of this format")
        self._lines = SortedLines(data, _HEADER.size, count, "word table")
        if self._lines.end != len(data):
            raise ValueError("a damaged word table (its offsets do not fit its size)")
        self._data = data
        self.total = total
        self.log_total = math.log(total)

    def __len__(self) -> int:
        return len(self._lines)

    def lookup(self, fragment: str) -> int | None:
        """jieba's ``FREQ.get(fragment)``: the word's frequency, 0 for a fragment that only
        begins words, None for one that begins none."""
        key = fragment.encode("utf-8")
        line = self._lines.starting_with(key)
        if line is None:
            return None
        if line[len(key):len(key) + 1] == b"\t":
            return int(line[len(key) + 1:])
        return 0

    def items(self) -> Iterator[tuple[str, int]]:
        """Every word and its frequency, in byte order."""
        for index in range(len(self._lines)):
            word, _, freq = self._lines.line(index).decode("utf-8").partition("\t")
            yield word, int(freq)

    # --- jieba's cut(HMM=False), step for step ---

    def _dag(self, sentence: str) -> list[list[int]]:
        dag = []
        n = len(sentence)
        for k in range(n):
            ends = []
            i = k
            freq = self.lookup(sentence[k])
            while i < n and freq is not None:
                if freq:
                    ends.append(i)
                i += 1
                freq = self.lookup(sentence[k:i + 1]) if i < n else None
            dag.append(ends or [k])
        return dag

    def _cut_block(self, sentence: str) -> Iterator[str]:
        dag = self._dag(sentence)
        n = len(sentence)
        route: list[tuple[float, int]] = [(0.0, 0)] * (n + 1)
        cache: dict[str, int] = {}
        for idx in range(n - 1, -1, -1):
            options = []
            for x in dag[idx]:
                word = sentence[idx:x + 1]
                if word not in cache:
                    cache[word] = self.lookup(word) or 1
                options.append((math.log(cache[word]) - self.log_total + route[x + 1][0], x))
            route[idx] = max(options)
        x, buf = 0, ""
        while x < n:
            y = route[x][1] + 1
            word = sentence[x:y]
            if _ENG.match(word) and len(word) == 1:
                buf += word
            else:
                if buf:
                    yield buf
                    buf = ""
                yield word
            x = y
        if buf:
            yield buf

    def cut(self, sentence: str) -> Iterator[str]:
        """The words of ``sentence``, as ``jieba.cut(sentence, HMM=False)`` gives them."""
        for block in _HAN.split(sentence):
            if not block:
                continue
            if _HAN.match(block):
                yield from self._cut_block(block)
            else:
                for piece in _SKIP.split(block):
                    if _SKIP.match(piece):
                        yield piece
                    else:
                        yield from piece


def table_path() -> Path:
    """Where this jieba release's table lives in the user cache (module docstring)."""
    version = importlib.metadata.version("jieba")
    size = jieba_dict_file().stat().st_size
    return user_cache_dir() / f"jieba-{version}-{size}.v{FORMAT}.table"


@functools.cache
def word_table() -> WordTable:
    """The table of the installed jieba, built into the user cache on first use."""
    return cached(table_path(), lambda path: WordTable(map_file(path)),
                  lambda: WordTable(encode_table(*read_jieba_dict(jieba_dict_file()))),
                  lambda table, tmp: tmp.write_bytes(table._data))


def cut(sentence: str) -> list[str]:
    """``jieba.cut(sentence, HMM=False)``'s words from the prebuilt table."""
    return list(word_table().cut(sentence))


__all__ = ["FORMAT", "WordTable", "cut", "encode_table", "jieba_dict_file", "read_jieba_dict",
           "table_path", "word_table"]
