"""Mandarin text front end: syllables, polyphones, sandhi, numbers, pinyin input, pauses, errors
(DESIGN.md §3)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pypinyin import Style, lazy_pinyin

from unitsel.errors import TextError
from unitsel.text import MANDARIN, Syllable, parse_syllable, text_to_utterance
from unitsel.text.durations import PAUSES
from unitsel.text.mandarin import is_pinyin, mandarin_plan, mandarin_syllables, tone_sandhi
from unitsel.text.numbers_zh import cardinal, number_to_hanzi, read_number_at


def syllables(text: str) -> list[Syllable]:
    return [s for s in mandarin_syllables(text) if isinstance(s, Syllable)]


def pronunciation(text: str) -> str:
    """All words' pinyin after sandhi, space-separated."""
    return " ".join(pron for _, pron in mandarin_plan(text)[1])


def labels(text: str) -> list[str]:
    return [u.label for u in mandarin_plan(text)[0]]


# --- syllables → units ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("char", "initial", "final"),
    [
        ("一", "", "i"), ("衣", "", "i"), ("五", "", "u"), ("鱼", "", "v"), ("月", "", "ve"),
        ("远", "", "van"), ("云", "", "vn"), ("问", "", "uen"), ("水", "sh", "uei"),
        ("牛", "n", "iou"), ("女", "n", "v"), ("去", "q", "v"), ("学", "x", "ve"),
    ],
)
def test_zero_initials_and_abbreviated_finals(char, initial, final):
    (syllable,) = syllables(char)
    assert (syllable.initial, syllable.final) == (initial, final)
    assert labels(char) == [u for u in (initial, final) if u]


@pytest.mark.parametrize(
    ("char", "initial", "final"),
    [("资", "z", "ii"), ("字", "z", "ii"), ("四", "s", "ii"), ("次", "c", "ii"),
     ("知", "zh", "iii"), ("日", "r", "iii"), ("是", "sh", "iii"), ("吃", "ch", "iii")],
)
def test_apical_vowels_are_separate_units(char, initial, final):
    (syllable,) = syllables(char)
    assert (syllable.initial, syllable.final) == (initial, final)
    assert MANDARIN.info(final).viseme == (14 if final == "ii" else 19)


def test_syllabic_nasals_read_as_nearest_units():
    (en,) = syllables("嗯")
    assert (en.initial, en.final) == ("", "en")
    assert labels("嗯") == ["en"]
    assert labels("呣") == ["m", "en"]
    assert [(s.initial, s.final) for s in syllables("嗯嗯")] == [("", "en"), ("", "en")]


def test_erhua_r_colours_the_syllable_before():
    plan, words = mandarin_plan("花儿")
    assert [u.label for u in plan] == ["h", "ua", "er"]
    assert [u.tone for u in plan] == [None, 1, 5]
    assert words == [("花儿", "huar1")]
    assert mandarin_plan("哪儿")[1] == [("哪儿", "nar3")]
    assert pronunciation("小孩儿在玩儿") == "xiao3 hair2 zai4 wanr2"
    # 儿 as a syllable of its own: after 女/婴, at the start of a word
    assert pronunciation("女儿") == "nv3 er2"
    assert pronunciation("婴儿") == "ying1 er2"
    assert pronunciation("儿子") == "er2 zi5"
    assert labels("儿") == ["er"]


# --- polyphones and sandhi ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [("银行行长", "yin2 hang2 hang2 zhang3"), ("重庆", "chong2 qing4"),
     ("重要", "zhong4 yao4"), ("长大", "zhang3 da4"), ("音乐", "yin1 yue4")],
)
def test_polyphones_resolved_by_phrase(text, expected):
    assert pronunciation(text) == expected


def test_words_are_segmented_with_jieba():
    assert [w for w, _ in mandarin_plan("我想买五把雨伞")[1]] == ["我", "想", "买", "五", "把",
                                                           "雨伞"]
    # 雨伞 changes inside the word first (yu2 san3), so 把 no longer stands before a 3rd tone.
    assert pronunciation("我想买五把雨伞") == "wo2 xiang2 mai2 wu2 ba3 yu2 san3"
    assert pronunciation("小老虎") == "xiao2 lao2 hu3"  # one word: its run of 3rd tones


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("你好", "ni2 hao3"),
        ("我很好", "wo2 hen2 hao3"),
        ("展览馆", "zhan2 lan2 guan3"),
        ("你好吗", "ni2 hao3 ma5"),
        ("我们", "wo3 men5"),  # a neutral tone stops the sandhi
        ("好，好", "hao3 hao3"),  # a pause ends the phrase
    ],
)
def test_third_tone_sandhi(text, expected):
    assert pronunciation(text) == expected


def test_third_tone_sandhi_follows_word_boundaries():
    def tones(words: list[str]) -> list[list[int]]:
        parsed = [[parse_syllable(s) for s in word.split()] for word in words]
        return [[s.tone for s in word] for word in tone_sandhi(parsed)]

    assert tones(["xiao3", "lao3 hu3"]) == [[3], [2, 3]]  # 小/老虎
    assert tones(["bao3 guan3", "hao3"]) == [[2, 2], [3]]  # 保管/好
    assert tones(["zhan3", "lan3", "guan3"]) == [[2], [2], [3]]
    assert tones(["ni3 hao3"]) == [[2, 3]]
    assert tones(["mai3", "ma5"]) == [[3], [5]]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("一样", "yi2 yang4"),
        ("一天", "yi4 tian1"),
        ("一年", "yi4 nian2"),
        ("一起", "yi4 qi3"),
        ("一个", "yi2 ge4"),
        ("第一", "di4 yi1"),
        ("统一", "tong3 yi1"),
        ("唯一的", "wei2 yi1 de5"),
        ("十一", "shi2 yi1"),
        ("二十一天", "er4 shi2 yi1 tian1"),
        ("一一", "yi1 yi1"),
        ("看一看", "kan4 yi5 kan4"),
        ("说一", "shuo1 yi1"),
        ("一", "yi1"),
        ("不是", "bu2 shi4"),
        ("不对", "bu2 dui4"),
        ("不好", "bu4 hao3"),
        ("不来", "bu4 lai2"),
        ("不", "bu4"),
        ("不一定", "bu4 yi2 ding4"),  # 一 first (before 定), then 不 before yi2
        ("差不多", "cha4 bu5 duo1"),  # neutral in the dictionary: kept
    ],
)
def test_yi_and_bu_sandhi(text, expected):
    assert pronunciation(text) == expected


def test_pypinyin_own_sandhi_is_not_stacked_on_ours():
    # pypinyin without tone_sandhi gives citation tones for 一 and third tones ...
    assert lazy_pinyin("一样", style=Style.TONE3) == ["yi1", "yang4"]
    assert lazy_pinyin("你好", style=Style.TONE3) == ["ni3", "hao3"]
    # ... but its phrase dictionary bakes some changed tones in; ours agree with the rule
    assert lazy_pinyin("不是", style=Style.TONE3) == ["bu2", "shi4"]
    assert pronunciation("不是") == "bu2 shi4"
    assert pronunciation("不是不") == "bu2 shi4 bu4"
    # a 一 at the end of a phrase stays yi1 even where the rule would have changed it
    assert pronunciation("一样一") == "yi2 yang4 yi1"


# --- numbers --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("n", "hanzi"),
    [
        (0, "零"), (7, "七"), (10, "十"), (12, "十二"), (20, "二十"), (22, "二十二"),
        (100, "一百"), (110, "一百一十"), (101, "一百零一"), (200, "两百"), (1005, "一千零五"),
        (1050, "一千零五十"), (1200, "一千二百"), (2000, "两千"), (10000, "一万"),
        (10010, "一万零一十"), (12000, "一万两千"), (20000, "两万"), (100000, "十万"),
        (100500, "十万零五百"), (10000500, "一千万零五百"), (100000000, "一亿"),
        (100000001, "一亿零一"), (100010000, "一亿零一万"), (200000000, "两亿"),
        (123456789, "一亿两千三百四十五万六千七百八十九"), (10**12, "一万亿"), (-3, "负三"),
    ],
)
def test_cardinals(n, hanzi):
    assert cardinal(n) == hanzi


def test_cardinal_without_liang():
    assert cardinal(200, liang=False) == "二百"
    assert cardinal(20000, liang=False) == "二万"


@pytest.mark.parametrize(
    ("written", "hanzi"),
    [
        ("3.5", "三点五"), ("0.25", "零点二五"), ("50%", "百分之五十"), ("3.5%", "百分之三点五"),
        ("５０％", "百分之五十"), ("-5", "负五"), ("−2.5", "负二点五"), ("5‰", "千分之五"),
        ("1,234,567", "一百二十三万四千五百六十七"), ("１２", "十二"), ("007", "零零七"),
        ("010-12345678", "零幺零幺二三四五六七八"), ("13812345678", "幺三八幺二三四五六七八"),
        ("2026-01-05", "二零二六年一月五日"), ("10:30", "十点三十分"), ("9:05", "九点零五分"),
        ("3-5", "三到五"), ("12345678901234567", "一二三四五六七八九零一二三四五六七"),
    ],
)
def test_number_readings(written, hanzi):
    assert number_to_hanzi(written) == hanzi


@pytest.mark.parametrize(
    ("text", "hanzi"),
    [("2026年", "二零二六"), ("2个", "两"), ("2天", "两"), ("2月", "二"), ("12个", "十二"),
     ("2020-2026年", "二零二零到二零二六"), ("10年", "十")],
)
def test_number_reading_depends_on_the_next_word(text, hanzi):
    reading = read_number_at(text, 0)
    assert reading is not None and reading.hanzi == hanzi


def test_second_not_liang_after_di():
    reading = read_number_at("第2个", 1)
    assert reading is not None and reading.hanzi == "二"


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("2026年", [("2026", "er4 ling2 er4 liu4"), ("年", "nian2")]),
        ("2001年", [("2001", "er4 ling2 ling2 yi1"), ("年", "nian2")]),  # digits: yī
        ("100", [("100", "yi4 bai3")]),
        ("10", [("10", "shi2")]),
        ("1005", [("1005", "yi4 qian1 ling2 wu3")]),
        ("10000", [("10000", "yi2 wan4")]),
        ("50%", [("50%", "bai3 fen1 zhi1 wu3 shi2")]),
        # 三点五 is sān diǎn wǔ; diǎn before wǔ then takes the third-tone sandhi
        ("3.5", [("3.5", "san1 dian2 wu3")]),
        ("1.5", [("1.5", "yi1 dian2 wu3")]),
        ("-5", [("-5", "fu4 wu3")]),
        ("1个", [("1", "yi2"), ("个", "ge4")]),
        ("21个", [("21", "er4 shi2 yi1"), ("个", "ge4")]),
        ("1月1日", [("1", "yi1"), ("月", "yue4"), ("1", "yi1"), ("日", "ri4")]),
        ("1点", [("1", "yi1"), ("点", "dian3")]),
        ("2点", [("2", "liang2"), ("点", "dian3")]),  # 两点, then third-tone sandhi
        ("2号", [("2", "er4"), ("号", "hao4")]),
        ("1+1=2", [("1", "yi1"), ("+", "jia1"), ("1", "yi1"), ("=", "deng3 yu2"),
                   ("2", "er4")]),
        ("110", [("110", "yi4 bai3 yi4 shi2")]),
        ("０１０", [("０１０", "ling2 yao1 ling2")]),
    ],
)
def test_numbers_in_text(text, words):
    assert mandarin_plan(text)[1] == words


def test_digits_after_latin_are_decided_per_run():
    assert mandarin_plan("15，")[1] == [("15", "shi2 wu3")]
    assert labels("15，")[-1] == "sil"
    with pytest.raises(TextError) as info:
        mandarin_plan("iPhone 15，")
    assert info.value.span == "iPhone" and info.value.position == 0


# --- pinyin input ---------------------------------------------------------------------------


def test_pinyin_input_taken_as_written():
    plan, words = mandarin_plan("ni3 hao3 shi4 jie4")
    assert words == [("ni3", "ni3"), ("hao3", "hao3"), ("shi4", "shi4"), ("jie4", "jie4")]
    assert [u.label for u in plan] == ["n", "i", "h", "ao", "sh", "iii", "j", "ie"]
    assert [u.tone for u in plan if u.label in ("i", "ao")] == [3, 3]  # no sandhi


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("ni3hao3", "ni3 hao3"),
        ("xi1'an1", "xi1 an1"),
        ("Xi1’an1", "xi1 an1"),
        ("ma1 ma", "ma1 ma5"),
        ("nǐ hǎo", "ni3 hao3"),
        ("lv4 nü3 lu:4", "lv4 nv3 lv4"),
        ("huar1", "huar1"),
        ("ｎｉ３", "ni3"),
        ("wo3 you3 2 ge4", "wo3 you3 er4 ge4"),
    ],
)
def test_pinyin_spellings(text, expected):
    assert pronunciation(text) == expected


def test_pinyin_punctuation_gives_pauses():
    plan, _ = mandarin_plan("ni3 hao3, shi4 jie4.")
    assert [u.mark for u in plan if u.label == "sil"] == [",", "."]


def test_input_kind_detection():
    assert is_pinyin("ni3 hao3")
    assert is_pinyin("nǐ hǎo")
    assert not is_pinyin("你好")
    assert not is_pinyin("2026")


@pytest.mark.parametrize(
    ("text", "span", "position"),
    [
        ("ni3 hao3 xyz4", "xyz4", 9),
        ("ni3 hao35", "hao35", 4),
        ("ni7", "ni7", 0),
        ("hello world", "hello", 0),
        ("你好 shi4jie4", "shi4", 3),
        ("ni3 你", "ni3", 0),
    ],
)
def test_bad_pinyin_and_mixed_input(text, span, position):
    with pytest.raises(TextError) as info:
        mandarin_plan(text)
    assert (info.value.span, info.value.position) == (span, position)
    assert repr(span) in str(info.value)


# --- punctuation and pauses -----------------------------------------------------------------


def test_pause_lengths_follow_the_mark():
    utt = text_to_utterance("你、好，我。他", "zh")
    utt.validate()
    pauses = [u for u in utt.units if u.label == "sil"][1:-1]  # inner pauses (not the edges)
    assert len(pauses) == 3
    enumeration, comma, full_stop = (p.duration for p in pauses)
    assert 0 < enumeration < comma < full_stop
    assert full_stop == pytest.approx(PAUSES["。"])


def test_punctuation_chinese_and_ascii():
    plan, _ = mandarin_plan("你好！世界？好；好：好…好——好,好.")
    marks = [u.mark for u in plan if u.label == "sil"]
    assert marks == ["！", "？", "；", "：", "…", "—", ",", "."]
    assert [u.mark for u in mandarin_plan("好...好")[0] if u.label == "sil"] == ["…"]
    assert [u.mark for u in mandarin_plan("好\n好")[0] if u.label == "sil"] == ["\n"]


def test_quotes_brackets_and_dots_are_silent():
    plain = labels("你好列夫托尔斯泰")
    assert labels("“你好”《列夫·托尔斯泰》") == plain
    assert labels("「你好」（列夫・托尔斯泰）") == plain
    # silent marks do not end the phrase: sandhi still applies across them
    assert pronunciation("“你”好") == "ni2 hao3"


def test_whitespace_is_ignored():
    assert labels(" 你好 \t世界　") == labels("你好世界")


def test_words_index_the_plan():
    plan, words = mandarin_plan("我买了2个苹果，很好。")
    for unit in plan:
        if unit.label == "sil":
            assert unit.word is None and unit.mark
        else:
            assert 0 <= unit.word < len(words)
    assert ("2", "liang3") in words
    utt = text_to_utterance("我买了2个苹果，很好。", "zh")
    assert [w.text for w in utt.words] == [w for w, _ in words]


def test_syllables_with_marks_for_speech():
    items = mandarin_syllables("你好，花儿。")
    assert [s if isinstance(s, str) else s.pinyin for s in items] == \
        ["ni2", "hao3", "，", "huar1", "。"]


# --- errors ---------------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["", "   ", "\n\t"])
def test_empty_text(text):
    with pytest.raises(TextError, match="empty"):
        mandarin_plan(text)
    with pytest.raises(TextError, match="empty"):
        text_to_utterance(text, "zh")


@pytest.mark.parametrize("text", ["。，！", "“”", " ……", "·"])
def test_nothing_to_pronounce(text):
    with pytest.raises(TextError, match="nothing to pronounce"):
        mandarin_plan(text)


@pytest.mark.parametrize(
    ("text", "span", "position"),
    [
        ("我买了iPhone 15，", "iPhone", 3),
        ("你好😀😀世界", "😀😀", 2),
        ("你好@", "@", 2),
        ("ㄅㄆ", "ㄅㄆ", 0),
        ("こんにちは", "こんにちは", 0),
        ("好5²", "²", 2),
    ],
)
def test_unreadable_characters_are_named(text, span, position):
    with pytest.raises(TextError) as info:
        mandarin_plan(text)
    assert (info.value.span, info.value.position) == (span, position)
    assert f"at character {position}" in str(info.value)


# --- property: random text never crashes ----------------------------------------------------

_RELEVANT = list("你好一不儿花是天行长我很展览馆第十百万亿零两嗯，。、！？；：“”《》·-.%~ \n"
                 "0123456789０５ni3hao5xuelv:'’ǐaǒA😀@²")


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.text(max_size=40), st.text(alphabet=st.sampled_from(_RELEVANT), max_size=30)))
def test_random_text_gives_a_valid_utterance_or_a_text_error(text):
    try:
        utt = text_to_utterance(text, "zh")
    except TextError:
        return
    utt.validate()
    starts = [u.start for u in utt.units]
    assert starts == sorted(starts)
    assert any(u.label != "sil" for u in utt.units)
    for u in utt.units:
        assert u.label in MANDARIN


# --- real data: the charsiu alignments of two AISHELL-3 utterances ----------------------------

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "charsiu_zh"
_CHARSIU_FINALS = {"ui": "uei", "iu": "iou", "un": "uen"}


@pytest.mark.parametrize(
    ("name", "text"),
    [("SSB00050015", "经广州日报报道后成为了社会热点"), ("SSB16240001", "这绝对不行")],
)
def test_units_and_tones_match_a_real_alignment(name, text):
    path = DATA / f"{name}.TextGrid"
    if not path.exists():
        pytest.skip(f"real data not found: {path} (see README.md: Getting the test data)")
    from praatio import textgrid

    tier = textgrid.openTextgrid(str(path), includeEmptyIntervals=False).getTier("phones")
    aligned = []
    for entry in tier.entries:
        label = entry.label
        if label in ("[SIL]", "sil", ""):
            continue
        if label[-1].isdigit():  # a final with its tone
            aligned.append((_CHARSIU_FINALS.get(label[:-1], label[:-1]), int(label[-1])))
        else:
            aligned.append((label, None))
    planned = [(u.label, u.tone) for u in mandarin_plan(text)[0] if u.label != "sil"]
    assert planned == aligned
