"""Mandarin text front end: Hanzi, numbers or tone-numbered pinyin → planned units (DESIGN.md §3).

Two kinds of input, told apart by what the text contains:

**Hanzi** (any character pypinyin can read). Numbers written in digits are first replaced by their
Chinese readings (:mod:`unitsel.text.numbers_zh`: 2026年 → 二零二六年, 3.5 → 三点五, 50% →
百分之五十). Each run of Hanzi is cut into words with jieba (its dictionary
words only, ``HMM=False``, so unknown stretches fall apart into characters deterministically;
:mod:`unitsel.text.segmenter` does jieba's cut over a prebuilt table of its dictionary)
and each word converted by pypinyin (``Style.TONE3``, neutral tone 5,
its phrase dictionary resolving polyphones: 银行行长 yin2 hang2 hang2 zhang3, 重庆 chong2 qing4).
pypinyin's own ``tone_sandhi`` is not used; its phrase dictionary sometimes bakes a changed 一/不
tone in (不是 bu2, 一个 yi2, 一点 yi4) and leaves most out (一样 yi1), so the tone of every 一
and 不 is decided by the rules below alone (a neutral 一/不 from the dictionary, 差不多 bu5,
stays neutral).

**Tone-numbered pinyin** (Latin letters and no Hanzi): ``ni3 hao3 shi4 jie4``, ``ni3hao3``,
``xi1'an1``; a syllable without a digit is in the neutral tone; tone marks (``nǐ hǎo``) are read
too. The tones are taken as written: no sandhi. Each space-separated token is one word. Digits
not attached to letters are numbers, read as in Hanzi text. Hanzi and Latin letters in one text
is an error (write it all in Hanzi or all in pinyin).

Sandhi, over each phrase (the stretch between two pause marks):

- **一** (processed right to left, so "the next syllable" has its final tone: 不一定 bu4 yi2
  ding4): yi1 at the end of a phrase or of a multi-syllable word (统一, 十一), as an ordinal
  (第一, but 第一百 follows the rule), after a digit or 十 in a number (二十一, 五一), before
  another digit (一一, 一九九八), after 统 唯 万 之 单 专 划 逐 归 初 合 纯 均 (统一, 唯一, 万一,
  之一, …: pypinyin's dictionary leaves these words out, see below); neutral between two copies
  of the same syllable (看一看); else yi2 before a 4th tone (一样, 一个) and yi4 before 1/2/3 (一天,
  一年, 一起). Digits read one by one (years, codes, decimals) and a date or time 1 (1月, 1点,
  1:30) are yī always, and so is a written 1 before a symbol or another number (1+1=2 yī jiā
  yī).
- **不**: bu2 before a 4th tone (不是, 不对), else bu4.
- **Third tone**: within each word a run of 3rd tones becomes 2 except its last; then across the
  word boundaries of the phrase, a word whose last syllable is still 3 before a word whose first
  syllable is 3 (after that word's own sandhi) changes to 2 (我很好 wo2 hen2 hao3; 小/老虎 xiao3
  lao2 hu3). jieba, not pypinyin's own segmenter, cuts the words: pypinyin's only knows the
  words whose reading differs from their characters' default readings, so ordinary words
  (老虎, 雨伞) would fall apart into characters. The rule itself is :func:`tone_sandhi`, which
  takes any segmentation.

**Erhua.** 儿 at the end of a word, after a syllable of the same phrase, r-colours that syllable
(花儿 → hua1 + r: units h ua er, the er in the neutral tone; pronunciation ``huar1``) and joins
its word; it stays a syllable ér at the start of a word (儿子), after 女 婴 幼 孤 胎 健 男 宠 少 侄
孙 患 育 (女儿, 婴儿, 幼儿), and before 童 子 女 科 孙 歌 戏 媳 时 (儿童).

**Syllabic nasals.** 嗯 (pypinyin n2) is read as the final en (``parse_syllable``); 呣 m2 as m +
en; 噷 hm as h + en.

**Punctuation and symbols.** Marks with a pause in :data:`unitsel.text.durations.PAUSES` (、 ， 。
！
？ ； ： … — and their ASCII forms; a newline) end a phrase and give a pause ``sil`` whose length
depends on the mark; a run of one mark is one pause (—— and …… as written in Chinese), ``...``
counts as …, ``--`` as —, – and ― as —. Silent, skipped without a pause and without ending the
phrase: whitespace, quotes (" ' “ ” ‘ ’ 「 」 『 』 « »), brackets
(() [] {} 【】 〔〕 〈〉 《》 and full-width forms), the name dots · ・ ‧ •, the tildes ~ ～ 〜, the
hyphen -, zero-width and other format characters, and variation selectors. Read as words: + 加,
= 等于, & 和, × 乘, ÷ 除以, ° 度, °C/℃ 摄氏度, °F/℉ 华氏度. Full-width letters, digits and
punctuation count as their ASCII forms.

**Errors** (:class:`~unitsel.errors.TextError`, naming the span and its character position):
empty text, text with nothing to pronounce (only punctuation or silent symbols), Latin words in
Hanzi text (the ``iPhone`` of ``iPhone 15``), words that are not pinyin in pinyin text, and any
other character (emoji, kana, other scripts, unknown symbols).
"""

from __future__ import annotations

import itertools
import unicodedata
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from unitsel.errors import TextError
from unitsel.text import segmenter
from unitsel.text.durations import PAUSES, PlannedUnit
from unitsel.text.hanzi_readings import reading_table
from unitsel.text.inventory import SIL
from unitsel.text.numbers_zh import read_number_at, starts_number
from unitsel.text.pinyin import Syllable, parse_syllable

#: Marks that give a pause (and end a phrase for sandhi).
PAUSE_MARKS = frozenset(mark for mark, length in PAUSES.items() if length > 0)
#: Symbols skipped without a pause.
SILENT_MARKS = frozenset(
    "\"'“”‘’„‟‚‛「」『』﹁﹂﹃﹄〝〞〟«»‹›()[]{}（）［］｛｝【】〔〕〖〗〘〙〚〛〈〉《》⟨⟩"
    "·・‧•∙~～〜-\u00ad"
)
#: Symbols read as words.
SYMBOL_READINGS = {
    "+": "加", "=": "等于", "&": "和", "×": "乘", "÷": "除以", "°": "度", "℃": "摄氏度",
    "℉": "华氏度", "°C": "摄氏度", "°F": "华氏度",
}
_PAUSE_ALIASES = {"–": "—", "―": "—", "‥": "…"}
_NEWLINES = frozenset("\n\u2028\u2029\x85")
_APOSTROPHES = frozenset("'’")
_TONE_MARKED = "āáǎàēéěèīíǐìōóǒòūúǔùǖǘǚǜńňǹḿ"
_PINYIN_LETTERS = frozenset(
    "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZüÜêÊ" + _TONE_MARKED
    + _TONE_MARKED.upper()
)

_YI_DIGIT_NEIGHBOURS = frozenset("零〇一二三四五六七八九幺")
_NUMBER_UNITS = frozenset("十百千万亿")
_YI_FINAL_AFTER = frozenset("统唯万之单专划逐归初合纯均第")
_ER_SYLLABLE_AFTER = frozenset("女婴幼孤胎健男宠少侄孙患育")
_ER_SYLLABLE_BEFORE = frozenset("童子女科孙歌戏媳时")


# --- items of the text ----------------------------------------------------------------------


@dataclass
class _Word:
    """A word of the utterance: its written text and syllables."""

    text: str
    position: int
    syllables: list[Syllable]
    citation: list[bool]  # per syllable: a 一 read as a digit (yī), no 一/不 rule
    kind: str  # "hanzi", "number", "symbol" (all three get sandhi) or "pinyin" (as written)


@dataclass
class _Pause:
    mark: str
    position: int


# --- character classes ----------------------------------------------------------------------


def _is_hanzi(ch: str) -> bool:
    return reading_table().has(ch)  # pypinyin's PINYIN_DICT, from the prebuilt table


def _fold_width(ch: str) -> str:
    """Full-width ASCII forms → ASCII (one character for one)."""
    return chr(ord(ch) - 0xFEE0) if "\uff01" <= ch <= "\uff5e" else ch


def _is_latin(ch: str) -> bool:
    ch = _fold_width(ch)
    if ch.isascii():
        return ch.isalpha()
    return unicodedata.name(ch, "").startswith("LATIN") or (
        unicodedata.combining(ch) > 0 and "\u0300" <= ch <= "\u036f"
    )


def _is_silent(ch: str) -> bool:
    if ch in SILENT_MARKS or _fold_width(ch) in SILENT_MARKS or ch.isspace():
        return True
    if "\ufe00" <= ch <= "\ufe0f" or "\U000e0100" <= ch <= "\U000e01ef":
        return True  # variation selectors
    return unicodedata.category(ch) == "Cf"  # zero-width space, joiners, BOM, ...


def _pause_at(text: str, i: int) -> tuple[str, int] | None:
    """The pause mark starting at ``i`` and how many characters it takes, or None."""
    ch = text[i]
    if ch in _NEWLINES:
        return "\n", 1
    if ch == "\r":
        return ("\n", 2) if text[i + 1:i + 2] == "\n" else ("\n", 1)
    folded = _fold_width(ch)
    for run_char, mark in ((".", "…"), ("-", "—")):
        if folded == run_char:
            j = i
            while j < len(text) and _fold_width(text[j]) == run_char:
                j += 1
            if j - i >= (3 if run_char == "." else 2):
                return mark, j - i
    mark = ch if ch in PAUSE_MARKS else _PAUSE_ALIASES.get(ch)
    if mark is None and unicodedata.normalize("NFKC", ch) in PAUSE_MARKS:
        mark = unicodedata.normalize("NFKC", ch)
    if mark is None:
        return None
    return mark, _run_end(text, i, lambda c: c == ch) - i  # —— and …… are one mark


def _symbol_at(text: str, i: int) -> tuple[str, int] | None:
    """A symbol read as a word (its Hanzi and length), or None."""
    two = _fold_width(text[i]) + _fold_width(text[i + 1:i + 2])
    if two in SYMBOL_READINGS:
        return SYMBOL_READINGS[two], 2
    one = _fold_width(text[i])
    if one in SYMBOL_READINGS:
        return SYMBOL_READINGS[one], 1
    return None


def _run_end(text: str, i: int, test: Callable[[str], bool]) -> int:
    """End of the run of characters from ``i`` on that pass ``test``."""
    j = i
    while j < len(text) and test(text[j]):
        j += 1
    return j


def _describe(ch: str) -> str:
    name = unicodedata.name(ch, "")
    return f"the character {ch!r} ({name})" if name else f"the character {ch!r} (U+{ord(ch):04X})"


# --- Hanzi → syllables ----------------------------------------------------------------------


def _char_syllable(char: str, reading: str, position: int) -> Syllable:
    """One Hanzi's syllable; a reading that is not Mandarin falls back to the other readings."""
    try:
        return parse_syllable(reading, text=char)
    except TextError:
        pass
    for other in reading_table().heteronyms(char):
        try:
            return parse_syllable(other, text=char)
        except TextError:
            continue
    raise TextError(
        f"pypinyin reads {char!r} as {reading!r}, which is not a Mandarin syllable; "
        "replace the character with a common one or write the sentence in pinyin",
        span=char, position=position,
    )


def _hanzi_syllables(hanzi: str, position: int) -> list[Syllable]:
    """Syllables of a word (or a number's reading) by pypinyin, one per character; ``position``:
    where the word starts in the text (for error messages)."""
    table = reading_table()  # pypinyin's lazy_pinyin(hanzi, TONE3, neutral tone 5)
    readings = table.lazy(hanzi)
    if len(readings) != len(hanzi):  # not expected for Hanzi pypinyin knows; read char by char
        readings = [table.lazy(ch)[0] for ch in hanzi]
    return [_char_syllable(ch, r, position + n)
            for n, (ch, r) in enumerate(zip(hanzi, readings, strict=True))]


def _hanzi_words(run: str, position: int) -> list[_Word]:
    words = []
    offset = position
    for piece in segmenter.cut(run):  # jieba's words, from the prebuilt table
        syllables = _hanzi_syllables(piece, offset)
        words.append(_Word(piece, offset, syllables, [False] * len(syllables), "hanzi"))
        offset += len(piece)
    return words


# --- pinyin input ---------------------------------------------------------------------------


def _is_pinyin_char(text: str, j: int) -> bool:
    ch = _fold_width(text[j])
    if ch in _PINYIN_LETTERS or (ch.isascii() and ch.isdigit()) or ch in _APOSTROPHES:
        return True
    if ch == ":":
        return j > 0 and _fold_width(text[j - 1]) in "uU"
    return unicodedata.combining(ch) > 0 and "\u0300" <= ch <= "\u036f"


def _pinyin_word(text: str, start: int) -> tuple[_Word, int]:
    """Read the pinyin token starting at ``start`` (a letter); returns the word and its end."""
    end = start
    while end < len(text) and _is_pinyin_char(text, end):
        end += 1
    while end > start and text[end - 1] in _APOSTROPHES:  # a closing quote
        end -= 1
    token = text[start:end]
    syllables = []
    i = start
    while i < end:
        if text[i] in _APOSTROPHES:
            i += 1
            continue
        j = i
        while j < end and not _fold_width(text[j]).isdigit() and text[j] not in _APOSTROPHES:
            j += 1
        k = _run_end(text[:end], j, lambda ch: _fold_width(ch).isdigit())
        letters = unicodedata.normalize("NFC", "".join(_fold_width(c) for c in text[i:j]))
        digits = "".join(_fold_width(c) for c in text[j:k])
        written = text[i:k]
        if not letters:
            raise TextError(f"a tone digit without a syllable in the pinyin word {token!r}: "
                            "write one digit 1–5 after each syllable", span=written, position=i)
        if len(digits) > 1 or (digits and digits not in "12345"):
            raise TextError(f"bad tone {digits!r} in the pinyin word {token!r}: write one digit "
                            "1–5 after each syllable (5 or none = neutral)",
                            span=written, position=i)
        marked = any(c in _TONE_MARKED or c in _TONE_MARKED.upper() or unicodedata.combining(c)
                     for c in letters)
        if marked and digits:
            raise TextError("a syllable with both a tone mark and a tone digit",
                            span=written, position=i)
        if marked:
            from pypinyin.contrib.tone_convert import to_tone3  # lazy: it loads all of pypinyin

            spelled = to_tone3(letters, neutral_tone_with_five=True)
        else:
            spelled = letters + digits
        try:
            syllables.append(parse_syllable(spelled, text=written))
        except TextError:
            raise TextError(
                f"{written!r} is not a Mandarin pinyin syllable: give tone-numbered pinyin "
                "(ni3 hao3, separate syllables with spaces or apostrophes), or Hanzi; Latin words "
                "cannot be read in Mandarin (use English: --lang en; lang='en' in Python)",
                span=written, position=i,
            ) from None
        i = k
    return _Word(token, start, syllables, [True] * len(syllables), "pinyin"), end


# --- scanning -------------------------------------------------------------------------------


def _latin_error(text: str, i: int) -> TextError:
    end = _run_end(text, i, _is_latin)
    span = text[i:end]
    probe = _run_end(text, end, lambda ch: _fold_width(ch).isdigit())
    looks_pinyin = end < probe and all(c in _PINYIN_LETTERS for c in span)
    if looks_pinyin:
        return TextError("Hanzi and pinyin in one text: write the whole text either in Hanzi or "
                         "in tone-numbered pinyin", span=text[i:probe], position=i)
    return TextError(
        "Latin letters cannot be read in Mandarin text: write the word in Hanzi (or the whole "
        "text in tone-numbered pinyin), or use English (--lang en; lang='en' in Python)",
        span=span, position=i,
    )


def _unknown_error(text: str, i: int) -> TextError:
    def unknown(ch: str) -> bool:
        return not (_is_hanzi(ch) or _is_silent(ch) or ch in PAUSE_MARKS or _is_latin(ch)
                    or _fold_width(ch).isdigit() or ch in SYMBOL_READINGS)

    end = max(_run_end(text, i, unknown), i + 1)
    return TextError(f"cannot read {_describe(text[i])} in Mandarin text: remove it or write "
                     "what it says in Hanzi", span=text[i:end], position=i)


def _scan(text: str, pinyin_mode: bool) -> list[_Word | _Pause]:
    """Words and pauses of the text, in order (numbers already read, runs segmented)."""
    items: list[_Word | _Pause] = []
    i = 0
    while i < len(text):
        ch = text[i]
        if not pinyin_mode and _is_hanzi(ch):
            end = _run_end(text, i, _is_hanzi)
            items.extend(_hanzi_words(text[i:end], i))
            i = end
            continue
        if starts_number(text, i):
            reading = read_number_at(text, i)
            assert reading is not None
            syllables = _hanzi_syllables(reading.hanzi, i)
            items.append(_Word(reading.text, i, syllables, list(reading.citation), "number"))
            i = reading.end
            continue
        pause = _pause_at(text, i)
        if pause:
            items.append(_Pause(pause[0], i))
            i += pause[1]
            continue
        if _is_silent(ch):
            i += 1
            continue
        symbol = _symbol_at(text, i)
        if symbol:
            hanzi, length = symbol
            syllables = _hanzi_syllables(hanzi, i)
            items.append(_Word(text[i:i + length], i, syllables, [False] * len(syllables),
                               "symbol"))
            i += length
            continue
        if pinyin_mode and _fold_width(ch) in _PINYIN_LETTERS:
            word, i = _pinyin_word(text, i)
            items.append(word)
            continue
        if _is_latin(ch):
            if pinyin_mode:
                end = _run_end(text, i, lambda c: _is_latin(c) or _fold_width(c).isdigit())
                raise TextError(f"{text[i:end]!r} is not tone-numbered pinyin: write pinyin with "
                                "ASCII letters, ü and tone digits 1–5 (ni3 hao3)",
                                span=text[i:end], position=i)
            raise _latin_error(text, i)
        raise _unknown_error(text, i)
    for item, following in itertools.pairwise([*items, None]):
        # a written 1 before + = or another number is counted, not a numeral: 1+1 yī jiā yī
        if isinstance(item, _Word) and item.kind == "number" and item.text in ("1", "１") \
                and not (isinstance(following, _Word) and following.kind == "hanzi"):
            item.citation = [True] * len(item.syllables)
    return items


# --- erhua and sandhi -----------------------------------------------------------------------


def _merge_erhua(words: list[_Word]) -> list[_Word]:
    """儿 at the end of a word r-colours the syllable before it (see the module docstring)."""
    out: list[_Word] = []
    for index, word in enumerate(words):
        syllables, citation = list(word.syllables), list(word.citation)
        text = word.text
        next_char = words[index + 1].text[:1] if index + 1 < len(words) else ""
        last = syllables[-1] if syllables else None
        if (
            last is not None
            and word.kind == "hanzi"
            and last.text == "儿"
            and (last.initial, last.final) == ("", "er")
            and next_char not in _ER_SYLLABLE_BEFORE
        ):
            if len(syllables) > 1:
                host_word, host_index = None, len(syllables) - 2
            elif out and out[-1].kind == "hanzi":
                host_word, host_index = out[-1], len(out[-1].syllables) - 1
            else:
                host_word, host_index = None, -1
            host_syllables = host_word.syllables if host_word is not None else syllables
            host = host_syllables[host_index] if host_index >= 0 else None
            if (
                host is not None
                and not host.erhua
                and host.final != "er"
                and host.text[-1:] not in _ER_SYLLABLE_AFTER
            ):
                host_syllables[host_index] = replace(host, erhua=True, text=host.text + "儿")
                if host_word is None:
                    del syllables[-1], citation[-1]
                else:
                    host_word.text += text
                    continue
        out.append(replace(word, text=text, syllables=syllables, citation=citation))
    return out


def _is(syllable: Syllable, char: str, initial: str, final: str) -> bool:
    return syllable.text == char and (syllable.initial, syllable.final) == (initial, final)


def _yi_tone(flat: Sequence[Syllable], k: int, word_end: bool) -> int:
    """Tone of the 一 at ``flat[k]`` (flat: the phrase's syllables, those after k final)."""
    previous = flat[k - 1].text if k > 0 else ""
    following = flat[k + 1] if k + 1 < len(flat) else None
    if following is None:
        return 1
    if previous and previous == following.text:
        return 5  # 看一看
    if following.text in _YI_DIGIT_NEIGHBOURS:
        return 1  # 一一, 一九九八
    if (previous in _YI_DIGIT_NEIGHBOURS or previous == "十" or previous in _YI_FINAL_AFTER) \
            and following.text not in _NUMBER_UNITS:
        return 1  # 二十一, 第一, 统一
    if word_end:
        return 1
    return 2 if following.tone == 4 else 4


def tone_sandhi(
    words: Sequence[Sequence[Syllable]],
    citation: Sequence[Sequence[bool]] | None = None,
) -> list[list[Syllable]]:
    """一, 不 and third-tone sandhi over one phrase (DESIGN.md §3; rules in the module docstring).

    Parameters
    ----------
    words : sequence of sequence of Syllable
        The phrase's words in order, each a list of syllables with their original tones; a
        syllable's ``text`` (its character) identifies 一 and 不.
    citation : sequence of sequence of bool, optional
        Per syllable: True for a 一 read as a digit (yī whatever follows; pypinyin's dictionary
        may have changed its tone, 一点 yi4) and for syllables no 一/不 rule may change.

    Returns
    -------
    list of list of Syllable
        The same words with the changed tones.
    """
    result = [list(word) for word in words]
    marks = [list(c) for c in citation] if citation is not None else [
        [False] * len(word) for word in result]
    places = [(w, j) for w, word in enumerate(result) for j in range(len(word))]
    flat = [result[w][j] for w, j in places]

    for k in range(len(flat) - 1, -1, -1):  # right to left: the next syllable is final
        w, j = places[k]
        syllable = flat[k]
        if marks[w][j]:
            if _is(syllable, "一", "", "i") and syllable.tone != 1:
                flat[k] = result[w][j] = replace(syllable, tone=1)
            continue
        if syllable.tone == 5:
            continue
        if _is(syllable, "一", "", "i"):
            word_end = len(result[w]) > 1 and j == len(result[w]) - 1
            tone = _yi_tone(flat, k, word_end)
        elif _is(syllable, "不", "b", "u"):
            following = flat[k + 1] if k + 1 < len(flat) else None
            tone = 2 if following is not None and following.tone == 4 else 4
        else:
            continue
        flat[k] = result[w][j] = replace(syllable, tone=tone)

    # third tone: within each word, then across word boundaries (DESIGN.md §3)
    within = []
    for word in result:
        tones = [s.tone for s in word]
        within.append([2 if t == 3 and j + 1 < len(tones) and tones[j + 1] == 3 else t
                       for j, t in enumerate(tones)])
    final_tones = [list(t) for t in within]
    for w in range(len(result) - 1):
        if within[w] and within[w + 1] and within[w][-1] == 3 and within[w + 1][0] == 3:
            final_tones[w][-1] = 2
    return [
        [s if s.tone == t else replace(s, tone=t) for s, t in zip(word, tones, strict=True)]
        for word, tones in zip(result, final_tones, strict=True)
    ]


def _sandhi_phrase(words: list[_Word]) -> None:
    """Apply :func:`tone_sandhi` to each stretch of Hanzi words of a phrase (in place)."""
    start = 0
    while start < len(words):
        if words[start].kind == "pinyin":
            start += 1
            continue
        end = start
        while end < len(words) and words[end].kind != "pinyin":
            end += 1
        stretch = words[start:end]
        changed = tone_sandhi([w.syllables for w in stretch], [w.citation for w in stretch])
        for word, syllables in zip(stretch, changed, strict=True):
            word.syllables = syllables
        start = end


# --- entry points ---------------------------------------------------------------------------


def is_pinyin(text: str) -> bool:
    """Whether ``text`` is read as pinyin: it has Latin letters and no Hanzi."""
    return not any(_is_hanzi(ch) for ch in text) and any(_is_latin(ch) for ch in text)


def _analyse(text: str) -> list[_Word | _Pause]:
    """Words (after erhua and sandhi) and pauses of the text."""
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, not {type(text).__name__}")
    if not text.strip():
        raise TextError("empty text: give a Mandarin sentence in Hanzi or tone-numbered pinyin")
    items = _scan(text, is_pinyin(text))
    if not any(isinstance(item, _Word) and item.syllables for item in items):
        first = len(text) - len(text.lstrip())
        raise TextError("nothing to pronounce: the text has only punctuation or symbols; give "
                        "a Mandarin sentence", span=text.strip(), position=first)
    out: list[_Word | _Pause] = []
    phrase: list[_Word] = []

    def close_phrase() -> None:
        words = _merge_erhua(phrase)
        _sandhi_phrase(words)
        out.extend(words)
        phrase.clear()

    for item in items:
        if isinstance(item, _Pause):
            close_phrase()
            out.append(item)
        else:
            phrase.append(item)
    close_phrase()
    return out


def mandarin_syllables(text: str) -> list[Syllable | str]:
    """Syllables of ``text`` after sandhi, with the pause marks as ``str`` items.

    Raises
    ------
    TextError
        See the module docstring.
    """
    out: list[Syllable | str] = []
    for item in _analyse(text):
        if isinstance(item, _Pause):
            out.append(item.mark)
        else:
            out.extend(item.syllables)
    return out


def mandarin_plan(text: str) -> tuple[list[PlannedUnit], list[tuple[str, str]]]:
    """Planned units and words of a Mandarin text (Hanzi, numbers or tone-numbered pinyin).

    Returns
    -------
    plan : list of PlannedUnit
        Initials (no tone), finals (with the syllable's tone), an erhua ``er`` (neutral tone),
        and pauses (``sil`` with ``mark`` the punctuation).
    words : list of (text, pronunciation)
        Each word as written and its space-separated tone-numbered pinyin after sandhi.

    Raises
    ------
    TextError
        See the module docstring.
    """
    plan: list[PlannedUnit] = []
    words: list[tuple[str, str]] = []
    for item in _analyse(text):
        if isinstance(item, _Pause):
            plan.append(PlannedUnit(SIL, mark=item.mark))
            continue
        index = len(words)
        words.append((item.text, " ".join(s.pinyin for s in item.syllables)))
        for syllable in item.syllables:
            if syllable.initial:
                plan.append(PlannedUnit(syllable.initial, None, index))
            plan.append(PlannedUnit(syllable.final, syllable.tone, index))
            if syllable.erhua:
                plan.append(PlannedUnit("er", 5, index))
    return plan, words


__all__ = [
    "PAUSE_MARKS",
    "SILENT_MARKS",
    "SYMBOL_READINGS",
    "is_pinyin",
    "mandarin_plan",
    "mandarin_syllables",
    "tone_sandhi",
]
