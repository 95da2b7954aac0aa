"""GRID .align reader and writer on the real GRID speaker-1 alignments (DESIGN.md §3)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from unitsel.alignment.grid import TICKS_PER_SECOND, GridAlignFormat
from unitsel.errors import AlignmentError
from unitsel.text.durations import DurationModel
from unitsel.text.english import GRID_LETTER_NAMES, pronounce
from unitsel.text.phone_labels import is_silence
from unitsel.text.utterance import Utterance, Word

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
ALIGN_DIR = DATA / "grid_s1" / "align"
FORMAT = GridAlignFormat()
# GRID file names spell digits as numerals, except zero ("z")
_DIGIT_INITIALS = {"zero": "z", "one": "1", "two": "2", "three": "3", "four": "4", "five": "5",
                   "six": "6", "seven": "7", "eight": "8", "nine": "9"}


def _align_files() -> list[Path]:
    if not ALIGN_DIR.is_dir():
        pytest.skip(f"GRID alignments not found at {ALIGN_DIR} (the shared test data is absent)")
    files = sorted(ALIGN_DIR.glob("*.align"))
    if not files:
        pytest.skip(f"no .align files in {ALIGN_DIR}")
    return files


def _lines(path: Path) -> list[tuple[int, int, str]]:
    rows = []
    for line in path.read_text().splitlines():
        if line.strip():
            start, end, word = line.split()
            rows.append((int(start), int(end), word))
    return rows


# --- the real files -------------------------------------------------------------------------


def test_every_grid_file_reads():
    files = _align_files()
    assert len(files) >= 200
    for path in files:
        utterance = FORMAT.read(path, "en")
        utterance.validate()
        rows = _lines(path)
        words = [w for _, _, w in rows if not is_silence(w)]
        assert [w.text for w in utterance.words] == words, path.name
        # the file name spells the initials of the sentence (bbaf2n = bin blue at f two now)
        initials = "".join(_DIGIT_INITIALS.get(w, w[0]) for w in words)
        assert initials == path.stem
        assert utterance.start == 0.0
        assert utterance.end == rows[-1][1] / TICKS_PER_SECOND
        # units tile the file: no gaps
        for a, b in itertools.pairwise(utterance.units):
            assert a.end == pytest.approx(b.start, abs=1e-9), path.name


@pytest.mark.parametrize("count", [5])
def test_word_boundaries_equal_the_file_times_exactly(count):
    files = _align_files()
    for path in files[:: max(1, len(files) // count)]:
        utterance = FORMAT.read(path, "en")
        rows = [r for r in _lines(path) if not is_silence(r[2])]
        for index, ((start, end, text), word) in enumerate(zip(rows, utterance.words,
                                                               strict=True)):
            phones = [u for u in utterance.units if u.word == index]
            assert [u.label for u in phones] == pronounce(text, GRID_LETTER_NAMES)
            assert word.pronunciation == " ".join(u.label for u in phones)
            assert phones[0].start == start / TICKS_PER_SECOND
            assert phones[-1].end == end / TICKS_PER_SECOND
            assert (word.start, word.end) == (start / TICKS_PER_SECOND, end / TICKS_PER_SECOND)
            # inside the word, phones are contiguous and ordered
            for a, b in itertools.pairwise(phones):
                assert a.end == pytest.approx(b.start) and a.start < a.end


def test_sil_units_where_the_file_says_sil():
    path = _align_files()[0]
    utterance = FORMAT.read(path, "en")
    rows = _lines(path)
    sil_rows = [(s / TICKS_PER_SECOND, e / TICKS_PER_SECOND) for s, e, w in rows if w == "sil"]
    sil_units = [(u.start, u.end) for u in utterance.units if u.label == "sil"]
    assert sil_units == sil_rows
    assert all(u.word is None for u in utterance.units if u.label == "sil")
    assert all(u.word is not None for u in utterance.units if u.label != "sil")


def test_sp_is_a_short_silence_between_words():
    files = [p for p in _align_files() if any(w == "sp" for _, _, w in _lines(p))]
    if not files:
        pytest.skip("no GRID file with an sp interval")
    path = files[0]
    utterance = FORMAT.read(path, "en")
    for start, end, word in _lines(path):
        if word == "sp":
            t0, t1 = start / TICKS_PER_SECOND, end / TICKS_PER_SECOND
            assert any(u.label == "sil" and u.start <= t0 and u.end >= t1
                       for u in utterance.units)


def test_letter_words_are_letter_names():
    for path in _align_files():
        utterance = FORMAT.read(path, "en")
        for word in utterance.words:
            if len(word.text) == 1:
                assert word.pronunciation.split() == list(GRID_LETTER_NAMES[word.text])
    files = {p.stem: p for p in _align_files()}
    with_a = [p for stem, p in files.items() if stem[3] == "a"]
    if with_a:
        words = FORMAT.read(with_a[0], "en").words
        assert words[3].text == "a" and words[3].pronunciation == "EY"


def test_fitted_duration_model_changes_the_split_not_the_word_times():
    path = _align_files()[0]
    slow_t = DurationModel("en", means={"T": 0.3})
    default = FORMAT.read(path, "en")
    fitted = GridAlignFormat(slow_t).read(path, "en")
    assert default.words == fitted.words
    assert default.labels == fitted.labels
    assert [(u.start, u.end) for u in default.units] != [(u.start, u.end) for u in fitted.units]


def test_round_trip_write_read(tmp_path):
    for path in _align_files()[:20]:
        original = FORMAT.read(path, "en")
        out = tmp_path / path.name
        FORMAT.write(original, out)
        again = FORMAT.read(out, "en")
        assert again.words == original.words
        assert again.units == original.units
        rows = _lines(path)
        if not any(w == "sp" for _, _, w in rows):
            assert _lines(out) == rows  # GRID's own files come back line for line


# --- synthetic files: behaviour and bad input -----------------------------------------------


def _write(tmp_path: Path, text: str, name: str = "x.align") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_gap_and_leading_time_become_silence(tmp_path):
    path = _write(tmp_path, "2500 5000 bin\n7500 10000 now\n")
    utterance = FORMAT.read(path, "en")
    assert utterance.labels == ["sil", "B", "IH", "N", "sil", "N", "AW"]
    assert (utterance[0].start, utterance[0].end) == (0.0, 0.1)
    assert (utterance[4].start, utterance[4].end) == (0.2, 0.3)


def test_adjacent_silences_merge(tmp_path):
    path = _write(tmp_path, "0 2500 sil\n2500 3000 sp\n3000 5000 bin\n")
    utterance = FORMAT.read(path, "en")
    assert utterance.labels[0] == "sil" and utterance.labels[1] == "B"
    assert (utterance[0].start, utterance[0].end) == (0.0, 0.12)


def test_blank_lines_and_upper_case_words_are_fine(tmp_path):
    path = _write(tmp_path, "\n0 2500 sil\n\n2500 5000 BIN\n")
    assert FORMAT.read(path, "en").words[0] == Word("BIN", 0.1, 0.2, "B IH N")


@pytest.mark.parametrize(
    ("text", "line", "fragment"),
    [
        ("0 2500 sil\n2500 5000\n", 2, "three fields"),
        ("0 2500 sil\n2500 5000 bin now\n", 2, "three fields"),
        ("0 2500.5 sil\n", 1, "whole numbers"),
        ("0 abc sil\n", 1, "whole numbers"),
        ("-100 2500 sil\n", 1, "negative"),
        ("0 2500 sil\n5000 2500 bin\n", 2, "before it starts"),
        ("0 2500 sil\n2000 5000 bin\n", 2, "before the previous interval ends"),
        ("5000 7500 bin\n0 2500 sil\n", 2, "in order"),
        ("0 2500 sil\n2500 2500 bin\n", 2, "no duration"),
    ],
)
def test_bad_lines_name_file_and_line(tmp_path, text, line, fragment):
    path = _write(tmp_path, text)
    with pytest.raises(AlignmentError) as caught:
        FORMAT.read(path, "en")
    message = str(caught.value)
    assert str(path) in message
    assert f"line {line}" in message
    assert fragment in message


def test_unknown_words_are_all_listed(tmp_path):
    path = _write(tmp_path, "0 2500 blorf\n2500 5000 bin\n5000 7500 zzyzx\n")
    with pytest.raises(AlignmentError) as caught:
        FORMAT.read(path, "en")
    message = str(caught.value)
    assert "'blorf' (line 1)" in message and "'zzyzx' (line 3)" in message
    assert str(path) in message


@pytest.mark.parametrize("text", ["", "\n\n  \n"])
def test_empty_file_is_an_error(tmp_path, text):
    path = _write(tmp_path, text)
    with pytest.raises(AlignmentError, match="no intervals"):
        FORMAT.read(path, "en")


def test_binary_and_missing_files_are_alignment_errors(tmp_path):
    binary = tmp_path / "b.align"
    binary.write_bytes(b"\xff\xfe\x00\x01garbage")
    with pytest.raises(AlignmentError, match=r"b\.align"):
        FORMAT.read(binary, "en")
    with pytest.raises(AlignmentError, match=r"missing\.align"):
        FORMAT.read(tmp_path / "missing.align", "en")


def test_language_must_be_english(tmp_path):
    path = _write(tmp_path, "0 2500 bin\n")
    with pytest.raises(AlignmentError, match="'en'"):
        FORMAT.read(path, "zh")


def test_write_needs_words_in_order(tmp_path):
    phones_only = Utterance.from_labels("en", [("sil", 0.0, 0.1), ("B", 0.1, 0.2)])
    with pytest.raises(AlignmentError, match="word level"):
        FORMAT.write(phones_only, tmp_path / "a.align")
    overlapping = Utterance.from_labels(
        "en", [("B", 0.0, 0.2)], words=[Word("bin", 0.0, 0.2), Word("now", 0.1, 0.3)]
    )
    with pytest.raises(AlignmentError, match="overlap"):
        FORMAT.write(overlapping, tmp_path / "b.align")
    spaced = Utterance.from_labels("en", [("B", 0.0, 0.2)], words=[Word("bin now", 0.0, 0.2)])
    with pytest.raises(AlignmentError, match="spaces"):
        FORMAT.write(spaced, tmp_path / "c.align")
    mandarin = Utterance.from_labels("zh", [("b", 0.0, 0.2)], words=[Word("不", 0.0, 0.2)])
    with pytest.raises(AlignmentError, match="English"):
        FORMAT.write(mandarin, tmp_path / "d.align")


def test_write_fills_gaps_with_sil(tmp_path):
    utterance = Utterance.from_labels(
        "en",
        [("sil", 0.0, 0.1), ("B", 0.1, 0.2), ("sil", 0.2, 0.3), ("N", 0.3, 0.4),
         ("sil", 0.4, 0.5)],
        words=[Word("bin", 0.1, 0.2), Word("now", 0.3, 0.4)],
    )
    out = tmp_path / "w.align"
    FORMAT.write(utterance, out)
    assert _lines(out) == [(0, 2500, "sil"), (2500, 5000, "bin"), (5000, 7500, "sil"),
                           (7500, 10000, "now"), (10000, 12500, "sil")]
