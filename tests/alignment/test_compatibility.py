"""TextGrids between us and other tools: ours read by the PyPI readers (praatio, ``textgrid``),
theirs read by us in their exact layouts — MFA single- and multi-speaker (``--speaker``,
``--tier``), charsiu English and Mandarin (with its ``rr``) — and the ``units --format json``
export.

The other tools' files are made the way those tools make them: charsiu saves with praatio as
``duration2textgrid`` in lingjzhu/charsiu ``src/utils.py`` does (``short_textgrid``, no blank
intervals, ``[SIL]``, phones from ``src/processors.py``: ARPAbet without stress for English,
pinyin initials and tone-numbered finals with ``er4`` as ``e4 rr`` for Mandarin); MFA saves
long-format TextGrids with praatio, blank intervals kept, tiers ``words``/``phones`` or
``SPEAKER - words``/``SPEAKER - phones`` when a corpus has several speakers.
"""

import json
from pathlib import Path

import pytest
import textgrid as textgrid_pkg
from praatio import textgrid as praat

from unitsel.alignment import read_alignment
from unitsel.alignment.textgrid import write_textgrid
from unitsel.cli.main import main
from unitsel.errors import AlignmentError
from unitsel.text import text_to_utterance
from unitsel.text.inventory import get_language


def save(path, tiers, end, fmt="long_textgrid", blanks=True):
    grid = praat.Textgrid(0, end)
    for name, entries in tiers:
        grid.addTier(praat.IntervalTier(name, entries, 0, end))
    grid.save(str(path), format=fmt, includeBlankSpaces=blanks)
    return path


# --- ours, read by praatio and textgrid ---------------------------------------------------------


@pytest.mark.parametrize(("text", "lang"), [("你好，欢迎使用视觉语音合成。", "zh"),
                                            ("Bin blue at F two now.", "en")])
def test_our_textgrid_reads_in_praatio_and_textgrid(tmp_path, text, lang):
    utterance = text_to_utterance(text, lang)
    path = tmp_path / "ours.TextGrid"
    write_textgrid(utterance, path)
    grid = textgrid_pkg.TextGrid.fromFile(str(path))
    assert [t.name for t in grid.tiers] == ["words", "phones"]
    phones = grid.getFirst("phones")
    assert len(phones) == len(utterance.units)
    for interval, unit in zip(phones, utterance.units, strict=True):
        assert interval.minTime == pytest.approx(unit.start, abs=1e-9)
        assert interval.maxTime == pytest.approx(unit.end, abs=1e-9)
        assert interval.mark.rstrip("12345") == unit.label
    words = [i.mark for i in grid.getFirst("words") if i.mark]
    assert words == [w.text for w in utterance.words if w.end > w.start]
    tg = praat.openTextgrid(str(path), includeEmptyIntervals=True)
    assert tg.tierNames == ("words", "phones")
    assert [e.label for e in tg.getTier("phones").entries] == [i.mark for i in phones]
    assert read_alignment(path, lang).labels == utterance.labels


# --- MFA --------------------------------------------------------------------------------------

MFA_WORDS = [(0.0, 0.31, ""), (0.31, 0.62, "bin"), (0.62, 0.9, "blue"), (0.9, 1.2, "")]
MFA_PHONES = [(0.31, 0.4, "B"), (0.4, 0.52, "IH1"), (0.52, 0.62, "N"), (0.62, 0.7, "B"),
              (0.7, 0.78, "L"), (0.78, 0.9, "UW1")]
EXPECTED = ["sil", "B", "IH", "N", "B", "L", "UW", "sil"]


def test_mfa_single_speaker(tmp_path):
    path = save(tmp_path / "mfa.TextGrid", [("words", [w for w in MFA_WORDS if w[2]]),
                                            ("phones", MFA_PHONES)], 1.2)
    assert '"IntervalTier"' in path.read_text() and 'text = ""' in path.read_text()
    utterance = read_alignment(path, "en")
    assert utterance.labels == EXPECTED
    assert [w.text for w in utterance.words] == ["bin", "blue"]


def mfa_two_speakers(tmp_path):
    other = [(0.2, 0.3, "M"), (0.3, 0.5, "AA1"), (0.5, 0.6, "M")]
    return save(tmp_path / "two.TextGrid", [
        ("KY25A - words", [w for w in MFA_WORDS if w[2]]), ("KY25A - phones", MFA_PHONES),
        ("IVR - words", [(0.2, 0.6, "mom")]), ("IVR - phones", other)], 1.2)


FIXTURES = Path(__file__).parent / "fixtures"


def test_mfa_fixture_is_what_mfa_writes(tmp_path):
    # fixtures/mfa/two_speakers.TextGrid (used by the README) is this layout exactly
    made = mfa_two_speakers(tmp_path).read_text(encoding="utf-8")
    assert (FIXTURES / "mfa" / "two_speakers.TextGrid").read_text(encoding="utf-8") == made
    assert 'name = "KY25A - phones"' in made and 'text = ""' in made


def test_mfa_multi_speaker_needs_a_speaker_and_lists_them(tmp_path):
    path = mfa_two_speakers(tmp_path)
    with pytest.raises(AlignmentError) as info:
        read_alignment(path, "en")
    message = str(info.value)
    assert "'KY25A'" in message and "'IVR'" in message and "--speaker NAME" in message
    with pytest.raises(AlignmentError, match="no speaker 'KY25'; the speakers are 'KY25A', 'IVR'"):
        read_alignment(path, "en", speaker="KY25")


def test_mfa_multi_speaker_reads_with_speaker_or_tier(tmp_path):
    path = mfa_two_speakers(tmp_path)
    ky = read_alignment(path, "en", speaker="KY25A")
    assert ky.labels == EXPECTED and [w.text for w in ky.words] == ["bin", "blue"]
    ivr = read_alignment(path, "en", speaker="ivr")  # case-insensitive, like the tier names
    assert ivr.labels == ["sil", "M", "AA", "M", "sil"] and [w.text for w in ivr.words] == ["mom"]
    assert read_alignment(path, "en", tier="IVR - phones").labels == ivr.labels
    with pytest.raises(AlignmentError, match="no interval tier named 'IVR'"):
        read_alignment(path, "en", tier="IVR")
    lab = tmp_path / "a.lab"
    lab.write_text("0 3100000 sil\n")
    with pytest.raises(AlignmentError, match="--speaker and --tier choose tiers of a TextGrid"):
        read_alignment(lab, "en", speaker="IVR")


def test_units_cli_with_speaker(tmp_path, capsys):
    path = mfa_two_speakers(tmp_path)
    assert main(["units", "--alignment", str(path), "--lang", "en"]) == 2
    assert "--speaker NAME" in capsys.readouterr().err
    assert main(["units", "--alignment", str(path), "--lang", "en", "--speaker", "IVR",
                 "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [u["label"] for u in data["units"]] == ["sil", "M", "AA", "M", "sil"]


# --- charsiu ----------------------------------------------------------------------------------


def charsiu(path, phones):
    """As charsiu's ``duration2textgrid``: one ``phones`` tier, short format, no blanks."""
    return save(path, [("phones", phones)], phones[-1][1], fmt="short_textgrid", blanks=False)


def test_charsiu_english(tmp_path):
    path = charsiu(tmp_path / "en.TextGrid", [
        (0.0, 0.31, "[SIL]"), (0.31, 0.4, "B"), (0.4, 0.52, "IH"), (0.52, 0.62, "N"),
        (0.62, 0.7, "B"), (0.7, 0.78, "L"), (0.78, 0.9, "UW"), (0.9, 1.2, "[SIL]")])
    assert path.read_text().splitlines()[:3] == ['File type = "ooTextFile"',
                                                 'Object class = "TextGrid"', ""]
    assert read_alignment(path, "en").labels == EXPECTED


def test_charsiu_mandarin_rr_is_the_syllable_er_after_e(tmp_path):
    # 二 (er4) as charsiu writes it: e4 rr; then 十 sh iii2
    path = charsiu(tmp_path / "er.TextGrid", [
        (0.0, 0.2, "[SIL]"), (0.2, 0.32, "e4"), (0.32, 0.4, "rr"), (0.4, 0.5, "sh"),
        (0.5, 0.7, "iii2"), (0.7, 0.9, "[SIL]")])
    utterance = read_alignment(path, "zh")
    assert utterance.labels == ["sil", "er", "sh", "iii", "sil"]
    er = utterance.units[1]
    assert (er.start, er.end, er.tone) == (0.2, 0.4, 4)
    assert er.viseme == get_language("zh").info("er").viseme


def test_charsius_own_sample_textgrid_with_rr():
    # charsiu's local/sample.TextGrid (fixtures/charsiu/README.md): 二 twice as e4 rr
    path = FIXTURES / "charsiu" / "sample.TextGrid"
    utterance = read_alignment(path, "zh")
    ers = [u for u in utterance.units if u.label == "er"]
    assert [(u.start, u.end, u.tone) for u in ers] == [(0.52, 0.68, 4), (2.82, 3.05, 4)]
    assert [utterance.words[u.word].text for u in ers] == ["二", "二"]
    assert utterance.labels[:4] == ["sil", "er", "x", "ian"]
    assert "rr" not in utterance.labels and "e" not in utterance.labels
    assert len([w for w in utterance.words]) == 18  # the characters, without [SIL]


def test_charsiu_mandarin_rr_after_another_final_is_erhua(tmp_path):
    # 哪儿 as n a3 rr; 玩儿 as uan2 rr (zero initial)
    path = charsiu(tmp_path / "erhua.TextGrid", [
        (0.0, 0.1, "[SIL]"), (0.1, 0.18, "n"), (0.18, 0.36, "a3"), (0.36, 0.44, "rr"),
        (0.44, 0.64, "uan2"), (0.64, 0.72, "rr"), (0.72, 0.9, "[SIL]")])
    utterance = read_alignment(path, "zh")
    assert utterance.labels == ["sil", "n", "a", "er", "uan", "er", "sil"]
    assert [u.tone for u in utterance.units] == [None, None, 3, 5, 2, 5, None]
    assert (utterance.units[3].start, utterance.units[3].end) == (0.36, 0.44)
    # an e after an initial is not the syllable er: 的儿 d e5 rr keeps e and adds er
    path2 = charsiu(tmp_path / "de.TextGrid", [(0.0, 0.1, "d"), (0.1, 0.2, "e5"),
                                               (0.2, 0.3, "rr")])
    assert read_alignment(path2, "zh").labels == ["d", "e", "er"]


def test_charsiu_rr_without_a_final_is_named(tmp_path):
    path = charsiu(tmp_path / "bad.TextGrid", [(0.0, 0.1, "[SIL]"), (0.1, 0.2, "rr"),
                                               (0.2, 0.3, "[SIL]")])
    with pytest.raises(AlignmentError, match=r"interval 2.*'rr' .*must follow a final"):
        read_alignment(path, "zh")
    path = charsiu(tmp_path / "bad2.TextGrid", [(0.0, 0.1, "zh"), (0.1, 0.2, "rr")])
    with pytest.raises(AlignmentError, match="not the initial 'zh'"):
        read_alignment(path, "zh")


def test_units_cli_reads_charsiu_rr(tmp_path, capsys):
    path = charsiu(tmp_path / "er.TextGrid", [(0.0, 0.2, "[SIL]"), (0.2, 0.32, "e4"),
                                              (0.32, 0.4, "rr"), (0.4, 0.6, "[SIL]")])
    assert main(["units", "--alignment", str(path)]) == 0
    table = capsys.readouterr().out
    assert " er " in table and "rr" not in table


# --- units --format json ------------------------------------------------------------------------


def test_units_json_has_visemes_context_tones_and_round_times(tmp_path, capsys):
    out = tmp_path / "units.json"
    assert main(["units", "你好吗", "--rate", "1.3", "--format", "json", "-o", str(out)]) == 0
    data = json.loads(out.read_text(encoding="utf-8"))
    zh = get_language("zh")
    labels = [u["label"] for u in data["units"]]
    for i, unit in enumerate(data["units"]):
        info = zh.info(unit["label"])
        assert unit["kind"] == info.kind.value
        assert unit["viseme"] == info.viseme and unit["viseme_name"] == zh.viseme_names[info.viseme]
        padded = ["sil", "sil", *labels, "sil", "sil"]
        assert unit["context"] == {"-2": padded[i], "-1": padded[i + 1], "+1": padded[i + 3],
                                   "+2": padded[i + 4]}
        assert ("tone" in unit) == (info.kind.value == "final")
        for key in ("start", "end"):
            assert round(unit[key], 6) == unit[key]
            assert len(repr(unit[key]).split(".")[-1]) <= 6
    # it reads back as an alignment, and a derived key that disagrees is an error
    assert read_alignment(out, "zh").labels == labels
    data["units"][1]["viseme"] = (data["units"][1]["viseme"] + 1) % 20
    out.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(AlignmentError, match=r"unit 1 .*\"viseme\" is .* but the labels give"):
        read_alignment(out, "zh")


def test_units_output_dash_is_stdout(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["units", "你好", "--format", "textgrid", "-o", "-"]) == 0
    assert capsys.readouterr().out.startswith('File type = "ooTextFile"')
    assert list(tmp_path.iterdir()) == []
    assert main(["units", "你好", "-o", "missing/u.txt"]) == 2
    assert "the folder missing does not exist" in capsys.readouterr().err
