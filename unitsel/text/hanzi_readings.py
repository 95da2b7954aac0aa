"""pypinyin's readings of Hanzi over a prebuilt, memory-mapped table (issue #15: start-up).

Importing pypinyin loads its whole character and phrase dictionaries and trains its phrase
segmenter in every process (~0.25 s of CPU before the first character is read). The readings
the Mandarin front end asks of it — ``lazy_pinyin(word, style=Style.TONE3,
neutral_tone_with_five=True)`` and ``pinyin(char, style=Style.TONE3, heteronym=True,
neutral_tone_with_five=True)`` — are instead written once, by pypinyin itself, into a sorted
binary table in the user cache, like the jieba and CMUdict tables (:mod:`unitsel.text.segmenter`,
:mod:`unitsel.text.pronunciations`). A word is then read as pypinyin reads it: its phrase
segmenter's forward maximum match (``pypinyin.seg.mmseg``, with its quirks) done with binary
searches on the map, each phrase's stored readings, each other character's first reading.
The readings are exactly pypinyin's (a test compares every entry and many words); a word with a
character the table does not hold goes to pypinyin itself.

The table
    ``pypinyin-<version>-<size of its two dictionaries>.v<FORMAT>.table`` in
    :func:`unitsel.files.user_cache_dir`: the magic ``b"UNITSELPINYIN"`` and the format number
    (16 bytes), the character and phrase counts (uint32, little-endian), then two sections of
    ``count + 1`` uint32 offsets and the lines they point to, sorted by their UTF-8 bytes:
    characters ``char\\tlazy\\treading,reading,…`` and phrases ``phrase\\treading reading …``.
    Written atomically; a read-only cache keeps it in memory.
"""

from __future__ import annotations

import functools
import importlib.util
import mmap
import struct
from pathlib import Path

from unitsel.files import cached, map_file, package_version, user_cache_dir
from unitsel.text.sorted_lines import SortedLines, encode_lines

FORMAT = 1
MAGIC = b"UNITSELPINYIN" + bytes([FORMAT]) + b"\0\0"
_HEADER = struct.Struct("<16sII")


def pypinyin_files() -> list[Path]:
    """pypinyin's character and phrase dictionaries (found without importing pypinyin)."""
    spec = importlib.util.find_spec("pypinyin")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("the pypinyin package is not installed (pip install pypinyin)")
    folder = Path(next(iter(spec.submodule_search_locations)))
    return [folder / "pinyin_dict.json", folder / "phrases_dict.json"]


def encode_table() -> bytes:
    """The table's bytes, every reading made by pypinyin's own converter (module docstring)."""
    from pypinyin import Style
    from pypinyin.constants import PHRASES_DICT, PINYIN_DICT
    from pypinyin.converter import UltimateConverter

    converter = UltimateConverter(neutral_tone_with_five=True)

    @functools.cache
    def style(char: str, reading: str) -> str:  # a character's reading in TONE3, neutral 5
        return converter.convert_style(char, reading, Style.TONE3, True) or ""

    def distinct(readings: list[str]) -> list[str]:  # pypinyin's _remove_dup_and_empty
        kept = [r for r in dict.fromkeys(readings) if r]
        return kept or [""]

    chars = []
    for code, listed in PINYIN_DICT.items():
        char = chr(code)
        readings = listed.split(",")
        if char in PHRASES_DICT:  # none in pypinyin 0.55; read as convert() would
            readings = PHRASES_DICT[char][0]
        lazy = distinct([style(char, readings[0])])[0]
        every = distinct([style(char, r) for r in readings])
        chars.append(f"{char}\t{lazy}\t{','.join(every)}".encode())
    phrases = []
    for phrase, listed in PHRASES_DICT.items():
        lazy = [distinct([style(char, items[0])])[0]
                for char, items in zip(phrase, listed, strict=False)]
        phrases.append(f"{phrase}\t{' '.join(lazy)}".encode())
    n_chars, char_section = encode_lines(chars)
    n_phrases, phrase_section = encode_lines(phrases)
    return _HEADER.pack(MAGIC, n_chars, n_phrases) + char_section + phrase_section


class ReadingTable:
    """pypinyin's readings from the table's bytes (module docstring)."""

    def __init__(self, data: bytes | mmap.mmap):
        if len(data) < _HEADER.size:
            raise ValueError("a pinyin table shorter than its header")
        magic, n_chars, n_phrases = _HEADER.unpack_from(data, 0)
        if magic != MAGIC:
            raise ValueError("not a unitsel pinyin table of this format")
        self._chars = SortedLines(data, _HEADER.size, n_chars, "pinyin table")
        self._phrases = SortedLines(data, self._chars.end, n_phrases, "pinyin table")
        if self._phrases.end != len(data):
            raise ValueError("a damaged pinyin table (its sections do not fit its size)")
        self._data = data

    def _char(self, char: str) -> list[str] | None:
        if "\ud800" <= char <= "\udfff":  # a lone surrogate (undecodable input): no reading
            return None
        line = self._chars.starting_with(char.encode("utf-8") + b"\t")
        return None if line is None else line.decode("utf-8").split("\t")

    @functools.lru_cache(maxsize=4096)  # noqa: B019 - one table per process, kept for its life
    def has(self, char: str) -> bool:
        """Whether pypinyin knows the character (``ord(char) in PINYIN_DICT``)."""
        return self._char(char) is not None

    def heteronyms(self, char: str) -> list[str]:
        """``pinyin(char, style=TONE3, heteronym=True, neutral_tone_with_five=True)[0]``."""
        entry = self._char(char)
        if entry is None:
            raise KeyError(char)
        return entry[2].split(",")

    def _phrase(self, text: str) -> tuple[bool, bool, list[str]]:
        """Whether ``text`` begins a phrase, is one, and its readings if it is."""
        key = text.encode("utf-8")
        line = self._phrases.starting_with(key)
        if line is None:
            return False, False, []
        if line[len(key):len(key) + 1] == b"\t":
            return True, True, line[len(key) + 1:].decode("ascii").split(" ")
        return True, False, []

    def segments(self, text: str) -> list[tuple[str, list[str] | None]]:
        """pypinyin's phrase segmentation of a run of known characters (``mmseg.seg.cut``, with
        ``no_non_phrases=True``), each phrase with its readings (None for a single character)."""
        out: list[tuple[str, list[str] | None]] = []
        remain = text
        while remain:
            last_word, last_readings = "", None
            for index in range(len(remain)):
                word = remain[:index + 1]
                prefix, phrase, readings = self._phrase(word)
                if prefix:
                    if phrase:
                        last_word, last_readings = word, readings
                    continue
                if last_word:
                    out.append((last_word, last_readings))
                    remain = remain[len(last_word):]
                else:
                    out.append((remain[0], None))
                    remain = remain[1:]
                break
            else:  # the whole rest begins a phrase
                if last_word:
                    out.append((last_word, last_readings))
                    remain = remain[len(last_word):]
                else:  # pypinyin then yields every character of the rest on its own
                    out.extend((char, None) for char in remain)
                    remain = ""
        return out

    def lazy(self, text: str) -> list[str]:
        """``lazy_pinyin(text, style=TONE3, neutral_tone_with_five=True)``."""
        if not all(self.has(char) for char in text):
            from pypinyin import Style, lazy_pinyin

            return lazy_pinyin(text, style=Style.TONE3, neutral_tone_with_five=True)
        readings: list[str] = []
        for word, phrase in self.segments(text):
            if phrase is not None:
                readings.extend(phrase)
            else:
                entry = self._char(word)
                assert entry is not None
                readings.extend(entry[1].split(" "))
        return readings


def table_path() -> Path:
    """Where this pypinyin release's table lives in the user cache (module docstring)."""
    size = sum(path.stat().st_size for path in pypinyin_files())
    return user_cache_dir() / f"pypinyin-{package_version('pypinyin')}-{size}.v{FORMAT}.table"


@functools.cache
def reading_table() -> ReadingTable:
    """The table of the installed pypinyin, built into the user cache on first use."""
    return cached(table_path(), lambda path: ReadingTable(map_file(path)),
                  lambda: ReadingTable(encode_table()),
                  lambda table, tmp: tmp.write_bytes(table._data))


__all__ = ["FORMAT", "ReadingTable", "encode_table", "pypinyin_files", "reading_table",
           "table_path"]
