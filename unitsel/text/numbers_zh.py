"""Numbers in Mandarin text → their Chinese readings, before conversion to pinyin (DESIGN.md §3).

A number written in digits (ASCII or full-width) is replaced by the Hanzi a reader would say;
the Mandarin front end then converts those Hanzi like any other. Readings:

- **Cardinals** in 4-digit groups with 万, 亿 and 万亿 (10¹²): 10 → 十, 12 → 十二, 20 → 二十,
  110 → 一百一十, 1005 → 一千零五, 10000 → 一万, 100500 → 十万零五百, 100000001 → 一亿零一.
  A number starts with a bare 十 (十二, 十万) but says 一十 inside (一百一十). Numbers of more
  than 16 digits are read digit by digit.
- **两 for 2** (the spoken standard; 二 would also be understood): a 2 that opens a 4-digit group
  before 百 or 千 (200 → 两百, 2000 → 两千, 12000 → 一万两千), a group that is just 2 before
  万/亿 (两万, 两亿), and a bare 2 before a measure word (2个 → 两个, 2天 → 两天, 2点 → 两点).
  Elsewhere 二: 12 → 十二, 22 → 二十二, 1200 → 一千二百, 第2 → 第二, 2月 → 二月, 2.5 → 二点五.
- **Digit by digit**: a four-digit number before 年 is a year (2026年 → 二零二六年); a number with a
  leading zero (007, 010), an 11-digit mobile number (1[3-9]…) and hyphen-joined codes of three
  or more groups or with a leading zero (400-820-8820, 010-12345678) are codes, read with 幺
  for 1 as on the telephone (010 → 零幺零).
- **Decimals**: 3.5 → 三点五, 0.25 → 零点二五 (the digits after the point one by one).
- **Percentages**: 50% → 百分之五十, 3.5% → 百分之三点五, ‰ → 千分之.
- **Negative numbers**: a minus sign (- − －) straight before the digits and not after a digit or
  letter: -5 → 负五, -5% → 负百分之五.
- **Thousands separators**: 1,234,567 (ASCII commas, groups of three) is one number.
- **Ranges**: two plain numbers joined by - ~ ～ 〜 – are read with 到: 3-5 → 三到五,
  2020-2026年 → 二零二零到二零二六年.
- **Dates and times**: 2026-01-05 → 二零二六年一月五日; 10:30 → 十点三十分, 9:05 → 九点零五分,
  8:00 → 八点.

:class:`NumberReading` keeps, per Hanzi of the reading, whether the syllable keeps its citation
tone: digits read one by one, the digits after a decimal point, and a 1 before 月/日/号/点 or in a
date or time are 一 yī, never changed by 一 sandhi (DESIGN.md §3).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

DIGIT_NAMES = "零一二三四五六七八九"
_GROUP_UNITS = ("千", "百", "十", "")  # positions of a 4-digit group, left to right
_BIG_UNITS = ("", "万", "亿", "万亿")
#: Largest integer read as a cardinal; longer numbers are read digit by digit.
MAX_CARDINAL = 10**16 - 1

#: Measure words and units after which a bare 2 is 两 (两个, 两天, 两点).
MEASURE_WORDS = frozenset(
    "个只位件张条本次天年岁人种家台辆块斤倍遍份名场层双对套节门颗根把部段周点分秒米克样趟笔头"
    "匹首座所间片杯瓶碗句章回眼口步小公千万亿百批支枝棵朵封架艘顿下声"
)
_DATE_UNITS = frozenset("月日号点")  # 1月 1日 1号 1点: yī

# Full-width digits and signs → ASCII, one character for one (positions are kept).
_TO_ASCII = str.maketrans("０１２３４５６７８９．％－−～", "0123456789.%--~")

_INT = r"[0-9]{1,3}(?:,[0-9]{3})+(?![0-9])|[0-9]+"
_NUMBER_RE = re.compile(rf"(?P<sign>-)?(?P<int>{_INT})(?:\.(?P<frac>[0-9]+))?(?P<pct>[%‰])?")
_DATE_RE = re.compile(r"([0-9]{4})-([0-9]{1,2})-([0-9]{1,2})(?![0-9])")
_TIME_RE = re.compile(r"([0-9]{1,2}):([0-9]{2})(?![0-9:])")
_CODE_RE = re.compile(r"[0-9]+(?:-[0-9]+)+(?![0-9])")
_RANGE_JOIN = "-~〜–"
_MOBILE_RE = re.compile(r"1[3-9][0-9]{9}")


@dataclass(frozen=True)
class NumberReading:
    """A number in the text and how it is read.

    Attributes
    ----------
    start, end : int
        Character span of the number in the text.
    text : str
        The number as written (``"2026"``, ``"３.５"``, ``"50%"``).
    hanzi : str
        Its Chinese reading (``"二零二六"``, ``"三点五"``, ``"百分之五十"``).
    citation : tuple of bool
        Per character of ``hanzi``: True where the syllable keeps its citation tone (a 一 read
        as a digit is yī whatever follows).
    kind : str
        ``cardinal``, ``year``, ``code``, ``digits`` (more than 16), ``decimal``, ``percent``,
        ``range``, ``date``, ``time``.
    """

    start: int
    end: int
    text: str
    hanzi: str
    citation: tuple[bool, ...]
    kind: str


class _Reading:
    """Hanzi pieces with their citation flags, built left to right."""

    def __init__(self) -> None:
        self.chars: list[str] = []
        self.citation: list[bool] = []

    def add(self, hanzi: str, citation: bool = False) -> _Reading:
        self.chars.extend(hanzi)
        self.citation.extend([citation] * len(hanzi))
        return self

    def hanzi(self) -> str:
        return "".join(self.chars)


def _group(value: int, first: bool, liang: bool) -> str:
    """Reading of one 4-digit group 1..9999; ``first``: the group opens the number."""
    parts: list[str] = []
    started = zero_pending = False
    for position, digit in zip(_GROUP_UNITS, f"{value:04d}", strict=True):
        d = int(digit)
        if d == 0:
            zero_pending = started
            continue
        if zero_pending:
            parts.append("零")
            zero_pending = False
        if d == 1 and position == "十" and first and not started:
            name = ""  # 十二, 十万: a number opens with a bare 十
        elif d == 2 and position in ("千", "百") and not started and liang:
            name = "两"
        else:
            name = DIGIT_NAMES[d]
        parts.append(name + position)
        started = True
    return "".join(parts)


def cardinal(n: int, liang: bool = True) -> str:
    """Chinese cardinal reading of an integer (``1005`` → ``一千零五``, ``-3`` → ``负三``).

    Parameters
    ----------
    n : int
    liang : bool
        Say 两 for a 2 that opens a group before 百/千 or stands alone before 万/亿 (两百, 两万);
        False gives 二 everywhere (二百).
    """
    if n < 0:
        return "负" + cardinal(-n, liang)
    if n == 0:
        return "零"
    if n > MAX_CARDINAL:
        return digit_string(str(n))
    groups: list[int] = []
    while n:
        groups.append(n % 10000)
        n //= 10000
    out: list[str] = []
    zero_pending = False
    for index in range(len(groups) - 1, -1, -1):
        value = groups[index]
        if value == 0:
            zero_pending = bool(out)
            continue
        if out and (zero_pending or value < 1000):
            out.append("零")
        if value == 2 and index > 0 and liang:
            out.append("两")
        else:
            out.append(_group(value, first=not out, liang=liang))
        out.append(_BIG_UNITS[index])
        zero_pending = False
    return "".join(out)


def digit_string(digits: str, phone: bool = False) -> str:
    """Digits read one by one (``"2026"`` → ``二零二六``); ``phone`` reads 1 as 幺."""
    names = DIGIT_NAMES.replace("一", "幺") if phone else DIGIT_NAMES
    return "".join(names[int(d)] for d in digits)


def _plain(int_part: str, frac: str | None, reading: _Reading, liang: bool = True) -> None:
    """A non-negative integer or decimal, appended to ``reading``."""
    if len(int_part) > 16:
        reading.add(digit_string(int_part), citation=True)
    elif frac is None:
        reading.add(cardinal(int(int_part), liang))
    else:
        whole = cardinal(int(int_part), liang=False)
        reading.add(whole[:-1]).add(whole[-1], citation=True)  # 一点五 is yī diǎn wǔ
    if frac is not None:
        reading.add("点").add(digit_string(frac), citation=True)


def _next_char(text: str, end: int) -> str:
    """The first non-space character at or after ``end`` (``""`` at the end)."""
    rest = text[end:].lstrip()
    return rest[:1]


def _result(text: str, start: int, end: int, reading: _Reading, kind: str) -> NumberReading:
    return NumberReading(start, end, text[start:end], reading.hanzi(), tuple(reading.citation),
                         kind)


def starts_number(text: str, pos: int) -> bool:
    """Whether a number starts at ``pos``: a digit, or a minus sign straight before a digit that
    does not follow a digit or letter."""
    norm = text[pos:pos + 2].translate(_TO_ASCII)
    if norm[:1].isascii() and norm[:1].isdigit():
        return True
    if norm[:1] != "-" or len(norm) < 2 or not (norm[1].isascii() and norm[1].isdigit()):
        return False
    before = text[pos - 1:pos].translate(_TO_ASCII)
    return not (before.isascii() and before.isalnum())


def read_number_at(text: str, pos: int) -> NumberReading | None:
    """Read the number that starts at ``pos`` (see the module docstring), or None.

    ``text`` is the whole text, so that the words around the number (年, 月, 第, a measure word)
    can choose the reading.
    """
    if not starts_number(text, pos):
        return None
    norm = text.translate(_TO_ASCII)
    previous = text[pos - 1:pos]

    date = _DATE_RE.match(norm, pos)
    if date and 1 <= int(date[2]) <= 12 and 1 <= int(date[3]) <= 31:
        reading = _Reading().add(digit_string(date[1]), citation=True).add("年")
        reading.add(cardinal(int(date[2])), citation=True).add("月")
        reading.add(cardinal(int(date[3])), citation=True).add("日")
        return _result(text, pos, date.end(), reading, "date")

    time = _TIME_RE.match(norm, pos)
    if time and int(time[1]) <= 24 and int(time[2]) <= 59:
        hour = "两" if int(time[1]) == 2 else cardinal(int(time[1]))
        reading = _Reading().add(hour, citation=True).add("点")
        minutes = int(time[2])
        if minutes:
            reading.add(("零" if minutes < 10 else "") + cardinal(minutes)).add("分")
        return _result(text, pos, time.end(), reading, "time")

    code = _CODE_RE.match(norm, pos)
    if code:
        groups = code[0].split("-")
        if len(groups) > 2 or any(len(g) > 1 and g[0] == "0" for g in groups):
            reading = _Reading()
            for group in groups:
                reading.add(digit_string(group, phone=True), citation=True)
            return _result(text, pos, code.end(), reading, "code")

    first = _NUMBER_RE.match(norm, pos)
    assert first is not None  # starts_number saw a digit
    end = first.end()
    joined = norm[end:end + 1]
    if joined and joined in _RANGE_JOIN and not first["pct"]:
        second = _NUMBER_RE.match(norm, end + 1)
        if second and not second["sign"]:
            after = _next_char(norm, second.end())
            reading = _Reading()
            for part in (first, second):
                _number(part, after, "", reading)
                if part is first:
                    reading.add("到")
            return _result(text, pos, second.end(), reading, "range")

    reading = _Reading()
    kind = _number(first, _next_char(norm, end), previous, reading)
    return _result(text, pos, end, reading, kind)


def _number(match: re.Match[str], after: str, previous: str, reading: _Reading) -> str:
    """Read one matched number into ``reading``; returns its kind."""
    int_part = match["int"].replace(",", "")
    frac, pct, sign = match["frac"], match["pct"], match["sign"]
    if sign:
        reading.add("负")
    if pct:
        reading.add("百分之" if pct == "%" else "千分之")
        _plain(int_part, frac, reading)
        return "percent"
    if frac is not None:
        _plain(int_part, frac, reading)
        return "decimal"
    if len(int_part) > 16:
        reading.add(digit_string(int_part), citation=True)
        return "digits"
    simple = not sign and "," not in match["int"]
    if simple and len(int_part) > 1 and int_part[0] == "0":
        reading.add(digit_string(int_part, phone=True), citation=True)
        return "code"
    if simple and _MOBILE_RE.fullmatch(int_part):
        reading.add(digit_string(int_part, phone=True), citation=True)
        return "code"
    if simple and len(int_part) == 4 and after == "年":
        reading.add(digit_string(int_part), citation=True)
        return "year"
    if simple and after in _DATE_UNITS:
        hour_two = int_part == "2" and after == "点"  # 两点 (two o'clock), but 二月, 二号
        reading.add("两" if hour_two else cardinal(int(int_part), liang=False), citation=True)
        return "cardinal"
    if int_part == "2" and not sign:
        bare = after in MEASURE_WORDS and previous != "第"
        reading.add("两" if bare else "二")
        return "cardinal"
    _plain(int_part, None, reading)
    return "cardinal"


def number_to_hanzi(number: str) -> str:
    """The Chinese reading of a number written on its own (``"3.5"`` → ``三点五``).

    Raises
    ------
    ValueError
        When ``number`` is not exactly one number.
    """
    reading = read_number_at(number, 0)
    if reading is None or reading.end != len(number):
        raise ValueError(f"not a number: {number!r}")
    return reading.hanzi


__all__ = [
    "DIGIT_NAMES",
    "MAX_CARDINAL",
    "MEASURE_WORDS",
    "NumberReading",
    "cardinal",
    "digit_string",
    "number_to_hanzi",
    "read_number_at",
    "starts_number",
]
