"""The prebuilt jieba word table cuts exactly as ``jieba.cut(text, HMM=False)`` does."""

from __future__ import annotations

import logging
import random

import pytest

from unitsel.text import segmenter

SENTENCES = ("你好，欢迎使用视觉语音合成。", "银行行长说：我很好。", "我们看看博物馆",
             "老虎展览馆今天开门", "2026年的第3.5个百分比 abc12 中x文,ok", "　全角 空格\r\n换行",
             "一", "", "Ｈｅｌｌｏ世界", "上海浦东开发与法制建设同步")


@pytest.fixture(scope="module")
def jieba():
    import jieba

    jieba.setLogLevel(logging.WARNING)
    return jieba


def test_the_table_holds_every_word_of_jiebas_dictionary(tmp_path):
    words, total = segmenter.read_jieba_dict(segmenter.jieba_dict_file())
    table = segmenter.WordTable(segmenter.encode_table(words, total))
    assert dict(table.items()) == words and table.total == total
    assert table.lookup("你好") == words["你好"]
    prefix = next(w for w in words if len(w) > 3)[:3]
    assert table.lookup(prefix) == words.get(prefix, 0)
    assert table.lookup("\u9fd4\u9fd4\u9fd4") is None


def test_cuts_as_jieba_does(jieba):
    words = list(segmenter.read_jieba_dict(segmenter.jieba_dict_file())[0])
    rng = random.Random(0)
    letters = "".join(words[:2000])
    texts = list(SENTENCES)
    for n in range(1500):
        if n % 3:
            texts.append("".join(rng.choice(words) for _ in range(rng.randint(1, 8))))
        else:
            texts.append("".join(rng.choice(letters) for _ in range(rng.randint(1, 30))))
    wrong = [(t, list(jieba.cut(t, HMM=False)), segmenter.cut(t)) for t in texts
             if list(jieba.cut(t, HMM=False)) != segmenter.cut(t)]
    assert not wrong, wrong[:3]


def test_a_damaged_table_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("UNITSEL_CACHE_DIR", str(tmp_path))
    segmenter.word_table.cache_clear()
    try:
        path = segmenter.table_path()
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"UNITSELJIEBA\x01\0\0\0" + b"\0" * 40)
        assert segmenter.cut("你好世界") == ["你好", "世界"]
        assert segmenter.WordTable(path.read_bytes()).lookup("你好")
    finally:
        segmenter.word_table.cache_clear()
