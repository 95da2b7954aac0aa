"""Alignment readers and writers: TextGrid, HTK .lab, JSON, the registry, and label mapping."""

import codecs
import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from praatio import textgrid as praat_textgrid

from unitsel.alignment import (
    FORMATS,
    GridAlignFormat,
    HtkLabFormat,
    JsonFormat,
    TextGridFormat,
    format_names,
    read_alignment,
    write_alignment,
    write_textgrid,
)
from unitsel.alignment.intervals import PhoneInterval, phones_to_units
from unitsel.errors import AlignmentError
from unitsel.text.inventory import (
    EN_CONSONANTS,
    EN_VOWELS,
    ZH_FINALS,
    ZH_INITIALS,
    UnitKind,
)
from unitsel.text.phone_labels import unit_label
from unitsel.text.utterance import TimedUnit, Utterance, Word

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
CHARSIU = DATA / "charsiu_zh"


def charsiu(name: str) -> Path:
    path = CHARSIU / f"{name}.TextGrid"
    if not path.exists():
        pytest.skip(f"charsiu TextGrid not found at {path} (../shared/data is absent)")
    return path


def signature(utterance: Utterance) -> list[tuple]:
    return [(u.label, u.tone, round(u.start, 6), round(u.end, 6), u.word) for u in utterance]


# --- the charsiu TextGrids ------------------------------------------------------------------

# SSB00050015: 经广州日报报道后成为了社会热点, written out from the file's phones tier.
# (label, tone, start, end, word index); 为 wei2 is the bare final ui2 → uei with no initial,
# 日 is r + iii4.
SSB00050015_UNITS = [
    ("sil", None, 0.0, 0.5, None),
    ("j", None, 0.5, 0.59, 0), ("ing", 1, 0.59, 0.8, 0),
    ("g", None, 0.8, 0.89, 1), ("uang", 3, 0.89, 1.07, 1),
    ("zh", None, 1.07, 1.19, 2), ("ou", 1, 1.19, 1.36, 2),
    ("r", None, 1.36, 1.54, 3), ("iii", 4, 1.54, 1.69, 3),
    ("b", None, 1.69, 1.83, 4), ("ao", 4, 1.83, 2.01, 4),
    ("b", None, 2.01, 2.17, 5), ("ao", 4, 2.17, 2.32, 5),
    ("d", None, 2.32, 2.43, 6), ("ao", 4, 2.43, 2.64, 6),
    ("h", None, 2.64, 2.81, 7), ("ou", 4, 2.81, 2.96, 7),
    ("ch", None, 2.96, 3.13, 8), ("eng", 2, 3.13, 3.24, 8),
    ("uei", 2, 3.24, 3.54, 9),
    ("l", None, 3.54, 3.68, 10), ("e", 5, 3.68, 3.81, 10),
    ("sh", None, 3.81, 3.99, 11), ("e", 4, 3.99, 4.14, 11),
    ("h", None, 4.14, 4.26, 12), ("uei", 4, 4.26, 4.43, 12),
    ("r", None, 4.43, 4.55, 13), ("e", 4, 4.55, 4.63, 13),
    ("d", None, 4.63, 4.73, 14), ("ian", 3, 4.73, 4.93, 14),
    ("sil", None, 4.93, 5.42, None),
]
SSB00050015_WORDS = "经广州日报报道后成为了社会热点"

SSB16240001_UNITS = [
    ("sil", None, 0.0, 0.28, None),
    ("zh", None, 0.28, 0.36, None), ("e", 4, 0.36, 0.47, None),
    ("j", None, 0.47, 0.56, None), ("ve", 2, 0.56, 0.64, None),
    ("d", None, 0.64, 0.72, None), ("uei", 4, 0.72, 0.8, None),
    ("b", None, 0.8, 0.9, None), ("u", 4, 0.9, 0.98, None),
    ("x", None, 0.98, 1.11, None), ("ing", 2, 1.11, 1.27, None),
    ("sil", None, 1.27, 1.71, None),
]


def test_charsiu_ssb00050015_gives_initials_finals_tones_times_and_words():
    utterance = read_alignment(charsiu("SSB00050015"), "zh")
    assert utterance.language == "zh"
    assert signature(utterance) == SSB00050015_UNITS
    kinds = {u.label: u.kind for u in utterance}
    assert kinds["zh"] is UnitKind.INITIAL and kinds["uei"] is UnitKind.FINAL
    assert kinds["sil"] is UnitKind.SIL
    iii = next(u for u in utterance if u.label == "iii")
    assert iii.viseme == 19  # the -i after zh/ch/sh/r has its own viseme class
    assert "".join(w.text for w in utterance.words) == SSB00050015_WORDS
    assert [(w.text, w.start, w.end) for w in utterance.words[:2]] == [("经", 0.5, 0.8),
                                                                       ("广", 0.8, 1.07)]
    wei = utterance.words[9]
    assert (wei.text, wei.start, wei.end) == ("为", 3.24, 3.54)
    assert utterance.source == str(charsiu("SSB00050015"))


def test_charsiu_ssb16240001_reads_ve_and_ui_without_a_words_tier():
    utterance = read_alignment(charsiu("SSB16240001"), "zh")
    assert signature(utterance) == SSB16240001_UNITS
    assert utterance.words == ()


def test_long_format_and_utf16_files_read_the_same(tmp_path):
    original = read_alignment(charsiu("SSB00050015"), "zh")
    grid = praat_textgrid.openTextgrid(str(charsiu("SSB00050015")), includeEmptyIntervals=True)
    long_path = tmp_path / "long.TextGrid"
    grid.save(str(long_path), format="long_textgrid", includeBlankSpaces=True)
    assert "item [" in long_path.read_text(encoding="utf-8")
    short_path = tmp_path / "short.TextGrid"
    grid.save(str(short_path), format="short_textgrid", includeBlankSpaces=True)

    variants = {"long": long_path}
    for name, source, encoding, bom in [
        ("utf16le-long", long_path, "utf-16-le", codecs.BOM_UTF16_LE),
        ("utf16be-short", short_path, "utf-16-be", codecs.BOM_UTF16_BE),
        ("utf16le-nobom", short_path, "utf-16-le", b""),
    ]:
        path = tmp_path / f"{name}.TextGrid"
        path.write_bytes(bom + source.read_text(encoding="utf-8").encode(encoding))
        variants[name] = path
    for name, path in variants.items():
        again = read_alignment(path, "zh")
        assert signature(again) == signature(original), name
        assert again.words == original.words, name


# --- MFA IPA phones ---------------------------------------------------------------------------

def ipa_units(phones: str, phone_set: str = "auto", language: str = "zh") -> list[tuple]:
    labels = phones.split()
    intervals = [PhoneInterval(label, k / 10, (k + 1) / 10, k + 1)
                 for k, label in enumerate(labels)]
    units = phones_to_units(intervals, language, "test.TextGrid", "phones", phone_set)
    return [(u.label, u.tone) for u in units]


@pytest.mark.parametrize(
    "phones, expected",
    [
        ("tɕ j a˥ n", [("j", None), ("ian", 1)]),
        ("w o˨˩˦", [("uo", 3)]),
        ("ʂ ʐ̩˥˩", [("sh", None), ("iii", 4)]),
        ("ʂ ɻ̩", [("sh", None), ("iii", None)]),
        ("ts ɹ̩", [("z", None), ("ii", None)]),
        ("s z̩˥˩", [("s", None), ("ii", 4)]),
        ("ʐ̩˥˩", [("r", None), ("iii", 4)]),  # 日 as mandarin_mfa writes it
        ("ʔ o˥˩ ɻ", [("er", 4)]),  # 二
        ("ɕ j a˥˩ ɻ", [("x", None), ("ia", 4), ("er", 5)]),  # 下儿
        ("k o˥˩", [("g", None), ("e", 4)]),  # 个
        ("p w o˥", [("b", None), ("o", 1)]),  # 波
        ("ʈʂʰ o˧˥ ŋ", [("ch", None), ("eng", 2)]),  # 成
        ("ʈʂ u˥ ŋ", [("zh", None), ("ong", 1)]),  # 中
        ("tɕʰ ɥ e˧˥ n", [("q", None), ("van", 2)]),  # 全
        ("ɥ e˥˩", [("ve", 4)]),  # 月
        ("tɕ y˨˩˦", [("j", None), ("v", 3)]),  # 举
        ("ɕ j u˥˥ ŋ", [("x", None), ("iong", 1)]),  # 兄
        ("x w aj˥˩", [("h", None), ("uai", 4)]),  # 坏 (v3 diphthong)
        ("w ej˧˥", [("uei", 2)]),  # 为 (zero initial)
        ("tɕ j ou˨˩˦", [("j", None), ("iou", 3)]),  # 九
        ("pʲ e˥ n", [("b", None), ("ian", 1)]),  # palatalised onset brings the medial
        ("kʷ o˧˥", [("g", None), ("uo", 2)]),  # labialised onset
        ("m a˧", [("m", None), ("a", 5)]),  # a single level tone letter is the neutral tone
        ("tʰ a˨˩", [("t", None), ("a", 3)]),  # half third tone
        ("ʈ͡ʂ a214", [("zh", None), ("a", 3)]),  # tie bar, Chao digits
        ("i˥˥ tɕʰ i˥˥", [("i", 1), ("q", None), ("i", 1)]),
        ("n a˥ n a˥", [("n", None), ("a", 1), ("n", None), ("a", 1)]),  # n between vowels
        ("a˥ n w o˨˩˦", [("an", 1), ("uo", 3)]),  # n before a glide is a coda
    ],
)
def test_mfa_ipa_phones_regroup_into_initials_and_finals(phones, expected):
    assert ipa_units(phones) == expected


def test_mfa_ipa_initial_keeps_onset_times_and_final_spans_the_rest():
    intervals = [PhoneInterval(label, t0, t1, k + 1) for k, (label, t0, t1) in enumerate(
        [("tɕ", 0.10, 0.18), ("j", 0.18, 0.22), ("a˥", 0.22, 0.35), ("n", 0.35, 0.41),
         ("ɕ", 0.41, 0.50), ("j", 0.50, 0.55), ("a˥˩", 0.55, 0.70), ("ɻ", 0.70, 0.80)])]
    units = phones_to_units(intervals, "zh")
    assert [(u.label, u.tone, u.start, u.end) for u in units] == [
        ("j", None, 0.10, 0.18), ("ian", 1, 0.18, 0.41),
        ("x", None, 0.41, 0.50), ("ia", 4, 0.50, 0.70), ("er", 5, 0.70, 0.80)]


def test_ascii_ipa_needs_the_phone_set_named():
    # "t a4" spells the pinyin syllable ta4 unless the tier is declared IPA (t = unaspirated d)
    assert ipa_units("t a4") == [("t", None), ("a", 4)]
    assert ipa_units("t a4", phone_set="ipa") == [("d", None), ("a", 4)]


def test_mfa_textgrid_with_ipa_phones_and_a_words_tier(tmp_path):
    # 一年 中国人 as mandarin_mfa aligns them; the words tier keeps 一 and 年 apart.
    phones = [("", 0.0, 0.3), ("i˥˥", 0.3, 0.42), ("n", 0.42, 0.5), ("j", 0.5, 0.55),
              ("e˧˥", 0.55, 0.7), ("n", 0.7, 0.78), ("ʈʂ", 0.78, 0.86), ("u˥", 0.86, 0.98),
              ("ŋ", 0.98, 1.05), ("k", 1.05, 1.1), ("w", 1.1, 1.15), ("o˧˥", 1.15, 1.3),
              ("ʐ", 1.3, 1.38), ("ə˧˥", 1.38, 1.5), ("n", 1.5, 1.6), ("", 1.6, 2.0)]
    words = [("一", 0.3, 0.42), ("年", 0.42, 0.78), ("中国人", 0.78, 1.6)]
    path = tmp_path / "mfa.TextGrid"
    grid = praat_textgrid.Textgrid(0, 2.0)
    grid.addTier(praat_textgrid.IntervalTier("words", [(a, b, w) for w, a, b in words], 0, 2.0))
    grid.addTier(praat_textgrid.IntervalTier("phones", [(a, b, p) for p, a, b in phones if p],
                                              0, 2.0))
    grid.save(str(path), format="long_textgrid", includeBlankSpaces=True)

    utterance = read_alignment(path, "zh")
    assert [(u.label, u.tone, u.word) for u in utterance] == [
        ("sil", None, None), ("i", 1, 0), ("n", None, 1), ("ian", 2, 1),
        ("zh", None, 2), ("ong", 1, 2), ("g", None, 2), ("uo", 2, 2), ("r", None, 2),
        ("en", 2, 2), ("sil", None, None)]
    assert [u.start for u in utterance][:4] == [0.0, 0.3, 0.42, 0.5]
    assert [w.text for w in utterance.words] == ["一", "年", "中国人"]


# --- English ----------------------------------------------------------------------------------

def test_english_arpabet_with_stress_and_mfa_ipa():
    assert ipa_units("HH AH0 L OW1", language="en") == [
        ("HH", None), ("AH", None), ("L", None), ("OW", None)]
    assert ipa_units("h ə l ow", language="en") == ipa_units("HH AH0 L OW1", language="en")
    assert [label for label, _ in ipa_units("tʰ ɹ aj dʒ ɚ ɾ ð æ ŋ ʃ ɪ tʃ uː", language="en")] \
        == ["T", "R", "AY", "JH", "ER", "T", "DH", "AE", "NG", "SH", "IH", "CH", "UW"]
    assert [label for label, _ in ipa_units("aa1 AX ax", language="en")] == ["AA", "AH", "AH"]


def test_english_textgrid_from_mfa_english_us_arpa(tmp_path):
    path = tmp_path / "hello.TextGrid"
    grid = praat_textgrid.Textgrid(0, 1.0)
    grid.addTier(praat_textgrid.IntervalTier("words", [(0.1, 0.5, "hello"),
                                                         (0.5, 0.9, "world")], 0, 1.0))
    grid.addTier(praat_textgrid.IntervalTier("phones", [
        (0.1, 0.2, "HH"), (0.2, 0.3, "AH0"), (0.3, 0.4, "L"), (0.4, 0.5, "OW1"),
        (0.5, 0.6, "W"), (0.6, 0.7, "ER1"), (0.7, 0.8, "L"), (0.8, 0.9, "D"),
    ], 0, 1.0))
    grid.save(str(path), format="short_textgrid", includeBlankSpaces=True)
    utterance = read_alignment(path, "en")
    assert utterance.labels == ["sil", "HH", "AH", "L", "OW", "W", "ER", "L", "D", "sil"]
    assert [u.word for u in utterance] == [None, 0, 0, 0, 0, 1, 1, 1, 1, None]
    assert utterance[0].end == 0.1 and utterance[-1].start == 0.9


def test_an_alignment_read_in_the_wrong_language_says_which_it_reads_in(tmp_path):
    mandarin = tmp_path / "nihao.TextGrid"
    mandarin.write_text(short_textgrid([("phones", GOOD)]), encoding="utf-8")
    with pytest.raises(AlignmentError, match=r"interval 3: unknown English phone label 'i3'.*"
                       r"reads as Mandarin, not English: give --lang zh") as caught:
        read_alignment(mandarin, "en")
    assert caught.value.path == str(mandarin) and caught.value.interval == 3
    english = tmp_path / "hello.TextGrid"
    english.write_text(short_textgrid([("phones", [(0.0, 0.2, "HH"), (0.2, 0.4, "AH0"),
                                                   (0.4, 0.6, "L"), (0.6, 1.0, "OW1")])]),
                       encoding="utf-8")
    with pytest.raises(AlignmentError, match="reads as English, not Mandarin: give --lang en"):
        read_alignment(english, "zh")
    grid = tmp_path / "bbaf2n.align"
    grid.write_text("0 1000 sil\n1000 5000 bin\n5000 9000 sil\n", encoding="utf-8")
    with pytest.raises(AlignmentError) as caught:
        read_alignment(grid, "zh")
    assert "GRID alignments are English" in str(caught.value)
    assert "reads as" not in str(caught.value)  # said once, by the format
    bad = tmp_path / "neither.TextGrid"
    bad.write_text(short_textgrid([("phones", [(0.0, 1.0, "q9")])]), encoding="utf-8")
    with pytest.raises(AlignmentError) as caught:
        read_alignment(bad, "en")
    assert "reads as" not in str(caught.value)


# --- bad TextGrids ----------------------------------------------------------------------------

def short_textgrid(tiers: list[tuple[str, list[tuple[float, float, str]]]],
                   xmin: float = 0.0, xmax: float = 1.0) -> str:
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", str(xmin), str(xmax),
             "<exists>", str(len(tiers))]
    for name, entries in tiers:
        lines += ['"IntervalTier"', f'"{name}"', str(xmin), str(xmax), str(len(entries))]
        for start, end, label in entries:
            lines += [str(start), str(end), f'"{label}"']
    return "\n".join(lines) + "\n"


GOOD = [(0.0, 0.2, "sil"), (0.2, 0.3, "n"), (0.3, 0.5, "i3"), (0.5, 1.0, "sil")]


@pytest.mark.parametrize(
    "entries, tier_name, interval, needle",
    [
        ([(0.0, 0.2, "sil"), (0.3, 0.5, "i3"), (0.2, 0.3, "n"), (0.5, 1.0, "sil")],
         "phones", 3, "order"),
        ([(0.0, 0.2, "sil"), (0.2, 0.35, "n"), (0.3, 0.5, "i3"), (0.5, 1.0, "sil")],
         "phones", 3, "overlaps"),
        ([(-0.1, 0.2, "sil"), (0.2, 0.3, "n"), (0.3, 0.5, "i3"), (0.5, 1.0, "sil")],
         "phones", 1, "negative"),
        ([(0.0, 0.2, "sil"), (0.2, 0.3, "n"), (0.3, 0.5, "qqq7"), (0.5, 1.0, "sil")],
         "phones", 3, "qqq7"),
        ([(0.0, 0.2, "sil"), (0.2, 0.3, "tɕ"), (0.3, 0.5, "§˥"), (0.5, 1.0, "sil")],
         "phones", 3, "§˥"),
        ([(0.0, 0.2, "sil"), (0.2, 0.2, "n"), (0.2, 0.5, "i3"), (0.5, 1.0, "sil")],
         "phones", 2, "no duration"),
        ([(0.0, 0.2, "sil"), (0.2, 0.3, "n"), (0.3, 0.5, "i3"), (0.5, 0.4, "sil")],
         "phones", 4, "before it starts"),
    ],
)
def test_bad_textgrid_intervals_name_file_tier_and_interval(tmp_path, entries, tier_name,
                                                            interval, needle):
    path = tmp_path / "bad.TextGrid"
    path.write_text(short_textgrid([("words", [(0.2, 0.5, "你")]), (tier_name, entries)]),
                    encoding="utf-8")
    with pytest.raises(AlignmentError) as info:
        read_alignment(path, "zh")
    message = str(info.value)
    assert str(path) in message
    assert f"tier '{tier_name}'" in message
    assert f"interval {interval}" in message
    assert needle in message
    assert info.value.interval == interval and info.value.tier == tier_name


def test_negative_time_in_long_format_is_caught(tmp_path):
    # praatio's long-format parser drops minus signs; the reader checks the text itself
    path = tmp_path / "neg.TextGrid"
    grid = praat_textgrid.Textgrid(0, 1.0)
    grid.addTier(praat_textgrid.IntervalTier("phones", GOOD, 0, 1.0))
    grid.save(str(path), format="long_textgrid", includeBlankSpaces=True)
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    k = next(i for i, line in enumerate(lines) if line.strip().startswith("intervals [2]"))
    lines[k + 1] = lines[k + 1].replace("xmin = 0.2", "xmin = -0.2")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(AlignmentError, match=r"tier 'phones', interval 2: negative"):
        read_alignment(path, "zh")


def test_missing_phone_tier_names_the_tiers_and_what_to_do(tmp_path):
    path = tmp_path / "two.TextGrid"
    path.write_text(short_textgrid([("Speaker A", GOOD), ("notes", GOOD)]), encoding="utf-8")
    with pytest.raises(AlignmentError) as info:
        read_alignment(path, "zh")
    message = str(info.value)
    assert str(path) in message and "'Speaker A'" in message and "'notes'" in message
    assert "rename the tier with the phone labels to 'phones'" in message
    assert info.value.tier == "phones"


def test_tier_choice_phones_case_insensitive_else_the_only_tier(tmp_path):
    path = tmp_path / "a.TextGrid"
    path.write_text(short_textgrid([("Words", [(0.2, 0.5, "你")]), ("PHONES", GOOD)]),
                    encoding="utf-8")
    utterance = read_alignment(path, "zh")
    assert utterance.labels == ["sil", "n", "i", "sil"] and utterance.words[0].text == "你"
    only = tmp_path / "only.TextGrid"
    only.write_text(short_textgrid([("segments", GOOD)]), encoding="utf-8")
    assert read_alignment(only, "zh").labels == ["sil", "n", "i", "sil"]


def test_gaps_between_intervals_are_silence(tmp_path):
    path = tmp_path / "gaps.TextGrid"
    path.write_text(short_textgrid([("phones", [(0.2, 0.3, "n"), (0.3, 0.5, "i3"),
                                                (0.7, 0.8, "h"), (0.8, 0.9, "ao3")])]),
                    encoding="utf-8")
    utterance = read_alignment(path, "zh")
    assert [(u.label, u.start, u.end) for u in utterance] == [
        ("sil", 0.0, 0.2), ("n", 0.2, 0.3), ("i", 0.3, 0.5), ("sil", 0.5, 0.7),
        ("h", 0.7, 0.8), ("ao", 0.8, 0.9), ("sil", 0.9, 1.0)]


def test_whole_syllable_labels_split_by_the_duration_model(tmp_path):
    path = tmp_path / "syllables.TextGrid"
    path.write_text(short_textgrid([("phones", [(0.0, 0.4, "zhong1"), (0.4, 0.6, "wei2"),
                                                (0.6, 1.0, "huar1")])]), encoding="utf-8")
    utterance = read_alignment(path, "zh")
    assert [(u.label, u.tone) for u in utterance] == [
        ("zh", None), ("ong", 1), ("uei", 2), ("h", None), ("ua", 1), ("er", 5)]
    zh, ong = utterance[0], utterance[1]
    assert zh.start == 0.0 and ong.end == 0.4 and zh.end == ong.start
    assert 0.0 < zh.end < 0.2  # an initial is shorter than a final


def test_pinyin_context_rules():
    units = ipa_units("z i4 zh i1 j u4 x un2 l ue4 ui2 iu2 n v3")
    assert units == [("z", None), ("ii", 4), ("zh", None), ("iii", 1), ("j", None), ("v", 4),
                     ("x", None), ("vn", 2), ("l", None), ("ve", 4), ("uei", 2), ("iou", 2),
                     ("n", None), ("v", 3)]


@pytest.mark.parametrize("text_format", ["short", "long"])
def test_a_truncated_textgrid_is_refused_naming_the_tier_and_interval(tmp_path, text_format):
    """A TextGrid cut short (a partial download or copy) is refused: praatio fills a short
    file's missing end with one empty interval (silence where there was speech) and fails on a
    long one with an IndexError."""
    units = [Utterance.make_unit("zh", label, 0.1 * k, 0.1 * (k + 1))
             for k, label in enumerate(["sil", "b", "a", "m", "a", "sil"])]
    whole = tmp_path / "whole.TextGrid"
    write_textgrid(Utterance("zh", tuple(units)), whole, text_format=text_format)
    text = whole.read_text(encoding="utf-8")
    assert len(read_alignment(whole, "zh")) == 6
    cut = tmp_path / "cut.TextGrid"
    inside_last_label = text.rindex('"sil"') + 3  # the file ends in '"si'
    for end in (int(len(text) * 0.8), inside_last_label):
        cut.write_text(text[:end], encoding="utf-8")
        with pytest.raises(AlignmentError, match=r"cut.TextGrid, tier 'phones', interval \d+: "
                           r"the file ends after \d+ of the tier's 6 intervals: the file is "
                           "truncated"):
            read_alignment(cut, "zh")


# --- writing TextGrids ------------------------------------------------------------------------

def test_write_textgrid_labels_finals_with_tones(tmp_path):
    utterance = read_alignment(charsiu("SSB00050015"), "zh")
    path = tmp_path / "out.TextGrid"
    write_textgrid(utterance, path)
    grid = praat_textgrid.openTextgrid(str(path), includeEmptyIntervals=True)
    assert grid.tierNames == ("words", "phones")
    labels = [entry.label for entry in grid.getTier("phones").entries]
    assert labels[:5] == ["sil", "j", "ing1", "g", "uang3"]
    assert "iii4" in labels and "uei2" in labels
    assert signature(read_alignment(path, "zh")) == signature(utterance)


def test_write_textgrid_refuses_zero_length_units(tmp_path):
    units = (Utterance.make_unit("zh", "sil", 0.0, 0.2), Utterance.make_unit("zh", "a", 0.2, 0.2))
    with pytest.raises(AlignmentError, match="no duration"):
        write_textgrid(Utterance("zh", units), tmp_path / "z.TextGrid")


# --- HTK ----------------------------------------------------------------------------------------

def test_htk_lab_read_write(tmp_path):
    path = tmp_path / "a.lab"
    path.write_text("0 2800000 sil\n2800000 3600000 zh -12.5\n3600000 4700000 e4\n"
                    "4700000 5600000 j\n\n5600000 6400000 ve2\n", encoding="utf-8")
    utterance = read_alignment(path, "zh")
    assert [(u.label, u.tone, u.start, u.end) for u in utterance] == [
        ("sil", None, 0.0, 0.28), ("zh", None, 0.28, 0.36), ("e", 4, 0.36, 0.47),
        ("j", None, 0.47, 0.56), ("ve", 2, 0.56, 0.64)]
    out = tmp_path / "b.lab"
    write_alignment(utterance, out)
    assert out.read_text(encoding="utf-8").splitlines() == [
        "0 2800000 sil", "2800000 3600000 zh", "3600000 4700000 e4", "4700000 5600000 j",
        "5600000 6400000 ve2"]
    assert signature(read_alignment(out, "zh")) == signature(utterance)


def test_htk_seconds_and_hts_full_context_labels(tmp_path):
    seconds = tmp_path / "s.lab"
    seconds.write_text("0.0 0.25 sil\n0.25 0.4 HH\n0.4 0.5 AH0\n", encoding="utf-8")
    assert [(u.label, u.end) for u in read_alignment(seconds, "en")] == [
        ("sil", 0.25), ("HH", 0.4), ("AH", 0.5)]
    hts = tmp_path / "hts.lab"
    hts.write_text("0 2500000 x^x-sil+hh=ah@x_x\n2500000 4000000 x^sil-hh+ah=l@1_2\n",
                   encoding="utf-8")
    assert read_alignment(hts, "en").labels == ["sil", "HH"]


@pytest.mark.parametrize(
    "text, needle",
    [
        ("0 1000000 sil\nzh\n", "line 2"),
        ("0 1000000 sil\n500000 2000000 a1\n", "line 2"),
        ("2000000 3000000 a1\n0 1000000 sil\n", "line 2"),
        ("0 1000000 sil\n1000000 2000000 xyz9\n", "line 2"),
        ("-5 1000000 sil\n", "line 1"),
    ],
)
def test_bad_htk_files_name_file_and_line(tmp_path, text, needle):
    path = tmp_path / "bad.lab"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(AlignmentError) as info:
        read_alignment(path, "zh")
    assert str(path) in str(info.value) and needle in str(info.value)


# --- JSON ---------------------------------------------------------------------------------------

def test_json_round_trip_keeps_everything(tmp_path):
    utterance = read_alignment(charsiu("SSB00050015"), "zh")
    utterance = Utterance("zh", utterance.units,
                          tuple(Word(w.text, w.start, w.end, "x") for w in utterance.words))
    path = tmp_path / "u.json"
    write_alignment(utterance, path)
    data = json.loads(path.read_text(encoding="utf-8"))
    assert data["format"] == "unitsel-utterance" and data["version"] == 1
    assert data == utterance.to_dict()
    again = read_alignment(path, "zh")
    assert again == utterance


def _json(units, words=(), **top):
    return {"format": "unitsel-utterance", "version": 1, "language": "zh",
            "units": list(units), "words": list(words), **top}


GOOD_UNITS = [{"label": "sil", "start": 0.0, "end": 0.2},
              {"label": "n", "start": 0.2, "end": 0.3, "word": 0},
              {"label": "i", "start": 0.3, "end": 0.5, "tone": 3, "word": 0}]
GOOD_WORDS = [{"text": "你", "start": 0.2, "end": 0.5}]


@pytest.mark.parametrize(
    "data, needle",
    [
        ("not json", "not valid JSON"),
        ([1, 2], "JSON object"),
        (_json(GOOD_UNITS, GOOD_WORDS, format="other"), '"format"'),
        (_json(GOOD_UNITS, GOOD_WORDS, version=2), '"version"'),
        (_json(GOOD_UNITS, GOOD_WORDS, language="en"), "language 'en'"),
        (_json([], GOOD_WORDS), '"units"'),
        (_json([*GOOD_UNITS[:2], {**GOOD_UNITS[2], "label": "i3"}], GOOD_WORDS), "unit 2"),
        (_json([*GOOD_UNITS[:1], {**GOOD_UNITS[1], "tone": 2}, GOOD_UNITS[2]], GOOD_WORDS),
         "unit 1: a tone"),
        (_json([*GOOD_UNITS[:2], {**GOOD_UNITS[2], "tone": 7}], GOOD_WORDS), "unit 2"),
        (_json([*GOOD_UNITS[:2], {**GOOD_UNITS[2], "word": 3}], GOOD_WORDS), "unit 2"),
        (_json([*GOOD_UNITS[:2], {**GOOD_UNITS[2], "start": 0.25}], GOOD_WORDS), "unit 2"),
        (_json([*GOOD_UNITS[:2], {**GOOD_UNITS[2], "end": "0.5"}], GOOD_WORDS), "unit 2"),
        (_json([{**GOOD_UNITS[0], "start": -1.0}, *GOOD_UNITS[1:]], GOOD_WORDS), "unit 0"),
        (_json([*GOOD_UNITS[:2], {**GOOD_UNITS[2], "lable": "i"}], GOOD_WORDS), "'lable'"),
        (_json(GOOD_UNITS, [{"text": 5, "start": 0.2, "end": 0.5}]), "word 0"),
    ],
)
def test_bad_json_names_the_unit(tmp_path, data, needle):
    path = tmp_path / "bad.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data), encoding="utf-8")
    with pytest.raises(AlignmentError) as info:
        read_alignment(path, "zh")
    assert str(path) in str(info.value) and needle in str(info.value)


def test_json_good_file_reads():
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "ok.json"
        path.write_text(json.dumps(_json(GOOD_UNITS, GOOD_WORDS)), encoding="utf-8")
        utterance = read_alignment(path, "zh")
    assert [(u.label, u.tone, u.word) for u in utterance] == [("sil", None, None),
                                                              ("n", None, 0), ("i", 3, 0)]


def test_the_documented_json_example_reads(tmp_path):
    from unitsel.alignment import json_format

    doc = json_format.__doc__
    example = doc[doc.index("{"): doc.index("Fields")].strip()
    path = tmp_path / "example.json"
    path.write_text(example, encoding="utf-8")
    utterance = read_alignment(path, "zh")
    assert [(u.label, u.tone, u.word) for u in utterance] == [
        ("sil", None, None), ("j", None, 0), ("ing", 1, 0), ("sil", None, None)]
    assert utterance.words[0].pronunciation == "jing1"


# --- the registry -------------------------------------------------------------------------------

def test_registry_lists_every_format():
    assert format_names() == ["textgrid", "htk", "json", "grid"]
    assert [type(f) for f in FORMATS] == [TextGridFormat, HtkLabFormat, JsonFormat,
                                          GridAlignFormat]


def test_missing_file_and_unknown_format_name_the_file_and_the_formats(tmp_path):
    missing = tmp_path / "nope.TextGrid"
    with pytest.raises(AlignmentError) as info:
        read_alignment(missing, "zh")
    assert str(missing) in str(info.value) and "textgrid" in str(info.value)
    assert "htk" in str(info.value) and "json" in str(info.value)

    odd = tmp_path / "what.xyz"
    odd.write_text("hello\n", encoding="utf-8")
    with pytest.raises(AlignmentError) as info:
        read_alignment(odd, "zh")
    assert str(odd) in str(info.value) and "grid" in str(info.value)
    with pytest.raises(AlignmentError, match="unknown alignment format 'praat'"):
        read_alignment(odd, "zh", format="praat")
    with pytest.raises(AlignmentError, match="suffix"):
        write_alignment(read_alignment(charsiu("SSB16240001"), "zh"), tmp_path / "out.xyz")


def test_format_by_name_else_suffix_else_content(tmp_path):
    source = charsiu("SSB16240001")
    renamed = tmp_path / "alignment.txt"
    renamed.write_bytes(source.read_bytes())
    assert signature(read_alignment(renamed, "zh")) == SSB16240001_UNITS  # sniffed
    lab = tmp_path / "alignment.data"
    lab.write_text("0 2800000 sil\n2800000 3600000 zh\n3600000 4700000 e4\n", encoding="utf-8")
    assert read_alignment(lab, "zh").labels == ["sil", "zh", "e"]  # sniffed as HTK
    as_json = tmp_path / "u.TextGrid"  # the name wins over the suffix
    write_alignment(read_alignment(source, "zh"), as_json, format="json")
    assert json.loads(as_json.read_text(encoding="utf-8"))["format"] == "unitsel-utterance"
    assert signature(read_alignment(as_json, "zh", format="json")) == SSB16240001_UNITS


# --- round trips --------------------------------------------------------------------------------

_ZCS_RETROFLEX = {"z", "c", "s", "zh", "ch", "sh", "r"}


def _spellable(initial: str, final: str) -> bool:
    """Pinyin-spellable pairs: the reader applies pinyin's rules to i after z/c/s/zh/ch/sh/r
    and u after j/q/x, so those spellings cannot carry other finals."""
    if initial in _ZCS_RETROFLEX and final == "i":
        return False
    return not (initial in {"j", "q", "x"} and final.startswith("u"))


@st.composite
def utterances(draw):
    language = draw(st.sampled_from(["zh", "en"]))
    labels: list[tuple[str, int | None, int | None]] = []  # label, tone, syllable/word id
    for group in range(draw(st.integers(1, 8))):
        if draw(st.booleans()) and (not labels or labels[-1][0] != "sil"):
            labels.append(("sil", None, None))
        if language == "zh":
            final = draw(st.sampled_from(ZH_FINALS))
            initial = draw(st.sampled_from(("", *ZH_INITIALS)).filter(
                lambda i, f=final: _spellable(i, f)))
            tone = draw(st.one_of(st.none(), st.integers(1, 5)))
            if initial:
                labels.append((initial, None, group))
            labels.append((final, tone, group))
        else:
            for _ in range(draw(st.integers(1, 4))):
                labels.append((draw(st.sampled_from(EN_CONSONANTS + EN_VOWELS)), None, group))
    if draw(st.booleans()) and labels[-1][0] != "sil":
        labels.append(("sil", None, None))
    durations = draw(st.lists(st.floats(0.005, 0.5), min_size=len(labels),
                              max_size=len(labels)))
    t = draw(st.floats(0.0, 2.0))
    with_words = draw(st.booleans())
    groups = sorted({g for _, _, g in labels if g is not None})
    word_index = {g: k for k, g in enumerate(groups)}
    units = []
    for (label, tone, group), duration in zip(labels, durations, strict=True):
        word = word_index[group] if with_words and group is not None else None
        units.append(Utterance.make_unit(language, label, t, t + duration, tone, word))
        t += duration
    words = []
    if with_words:
        for g in groups:
            members = [u for u, (_, _, gg) in zip(units, labels, strict=True) if gg == g]
            text = draw(st.sampled_from(["你", "好", "世界", "hello", "word", "经"]))
            words.append(Word(text, members[0].start, members[-1].end))
    return Utterance(language, tuple(units), tuple(words))


def _assert_same(again: Utterance, utterance: Utterance, words: bool = True) -> None:
    assert again.language == utterance.language
    assert [(u.label, u.kind, u.viseme, u.tone) for u in again] == [
        (u.label, u.kind, u.viseme, u.tone) for u in utterance]
    for a, b in zip(again, utterance, strict=True):
        assert math.isclose(a.start, b.start, abs_tol=1e-6)
        assert math.isclose(a.end, b.end, abs_tol=1e-6)
    if words:
        assert [u.word for u in again] == [u.word for u in utterance]
        assert [w.text for w in again.words] == [w.text for w in utterance.words]
        for a, b in zip(again.words, utterance.words, strict=True):
            assert math.isclose(a.start, b.start, abs_tol=1e-6)
            assert math.isclose(a.end, b.end, abs_tol=1e-6)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(utterance=utterances(), text_format=st.sampled_from(["long", "short"]))
def test_random_utterances_round_trip_through_textgrid_htk_and_json(utterance, text_format):
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        grid_path = folder / "u.TextGrid"
        TextGridFormat(text_format=text_format).write(utterance, grid_path)
        _assert_same(read_alignment(grid_path, utterance.language), utterance)

        lab_path = folder / "u.lab"
        write_alignment(utterance, lab_path)
        _assert_same(read_alignment(lab_path, utterance.language), utterance, words=False)

        json_path = folder / "u.json"
        write_alignment(utterance, json_path)
        assert read_alignment(json_path, utterance.language) == utterance


def test_unit_label_puts_the_tone_on_finals_only():
    final = TimedUnit("iii", UnitKind.FINAL, 19, 0.0, 0.1, 4)
    initial = TimedUnit("zh", UnitKind.INITIAL, 6, 0.0, 0.1)
    toneless = TimedUnit("uei", UnitKind.FINAL, 12, 0.0, 0.1)
    assert [unit_label(u) for u in (final, initial, toneless)] == ["iii4", "zh", "uei"]
