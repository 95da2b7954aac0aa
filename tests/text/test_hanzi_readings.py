"""The prebuilt pinyin table reads Hanzi exactly as pypinyin does: ``lazy_pinyin(text,
style=TONE3, neutral_tone_with_five=True)`` and ``pinyin(char, ..., heteronym=True)``."""

from __future__ import annotations

import random

import pytest

from unitsel.text import hanzi_readings


@pytest.fixture(scope="module")
def pypinyin():
    import pypinyin
    from pypinyin.constants import PHRASES_DICT, PINYIN_DICT

    return pypinyin, PHRASES_DICT, PINYIN_DICT


@pytest.fixture(scope="module")
def table():
    return hanzi_readings.ReadingTable(hanzi_readings.encode_table())


def _lazy(pypinyin, text):
    return pypinyin.lazy_pinyin(text, style=pypinyin.Style.TONE3, neutral_tone_with_five=True)


def test_every_character_and_phrase_reads_as_in_pypinyin(pypinyin, table):
    module, phrases, chars = pypinyin
    wrong = []
    for code in chars:
        char = chr(code)
        heteronyms = module.pinyin(char, style=module.Style.TONE3, heteronym=True,
                                   neutral_tone_with_five=True)[0]
        if not (table.has(char) and table.heteronyms(char) == heteronyms
                and table.lazy(char) == _lazy(module, char)):
            wrong.append(char)
    wrong += [phrase for phrase in phrases if table.lazy(phrase) != _lazy(module, phrase)]
    assert not wrong, wrong[:5]
    assert not table.has("a") and not table.has("。") and not table.has("😀")


def test_words_are_segmented_as_pypinyin_segments_them(pypinyin, table):
    module, phrases, chars = pypinyin
    rng = random.Random(0)
    words = list(phrases)
    letters = [chr(c) for c in list(chars)[:3000]] + list("".join(words[:3000]))
    texts = ["银行行长", "你好欢迎使用视觉语音合成", "一丁点儿", "衣裳", "长长长长", "的"]
    for n in range(3000):
        if n % 3:  # phrases run together, cut where they overlap
            text = "".join(rng.choice(words) for _ in range(rng.randint(1, 4)))
            texts.append(text[rng.randint(0, 1):])
        else:
            texts.append("".join(rng.choice(letters) for _ in range(rng.randint(1, 12))))
    wrong = [(t, _lazy(module, t), table.lazy(t)) for t in texts
             if table.lazy(t) != _lazy(module, t)]
    assert not wrong, wrong[:3]
    # a character the table does not hold goes to pypinyin itself
    assert table.lazy("你好a") == _lazy(module, "你好a")


def test_a_damaged_table_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("UNITSEL_CACHE_DIR", str(tmp_path))
    hanzi_readings.reading_table.cache_clear()
    try:
        path = hanzi_readings.table_path()
        path.write_bytes(hanzi_readings.MAGIC + b"\0" * 40)
        assert hanzi_readings.reading_table().lazy("衣裳") == ["yi1", "shang5"]
        assert hanzi_readings.ReadingTable(path.read_bytes()).lazy("你好") == ["ni3", "hao3"]
        with pytest.raises(ValueError):
            hanzi_readings.ReadingTable(path.read_bytes()[:-1])
    finally:
        hanzi_readings.reading_table.cache_clear()


def test_a_lone_surrogate_is_not_hanzi_but_a_clear_error(table):
    """Undecodable command-line bytes arrive as lone surrogates: no reading, and the front end
    names the character (no UnicodeEncodeError)."""
    from unitsel.errors import UnitselError
    from unitsel.text.mandarin import mandarin_syllables

    assert not table.has("\udcff")
    with pytest.raises(UnitselError, match="U\\+DCFF"):
        mandarin_syllables("你\udcff好")
