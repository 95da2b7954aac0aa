"""Unit inventories, viseme classes and the pinyin syllable parser (DESIGN.md §3)."""

import pytest

from unitsel.errors import TextError
from unitsel.text.inventory import ENGLISH, MANDARIN, SIL, UnitKind, get_language
from unitsel.text.pinyin import parse_syllable, spell

# The seed's static Mandarin viseme classes, as printed in DESIGN.md §3.
SEED_CLASSES = {
    0: [SIL], 1: ["b", "p", "m"], 2: ["f"], 3: ["d", "t", "n", "l"], 4: ["g", "k", "h"],
    5: ["j", "q", "x"], 6: ["zh", "ch", "sh", "r"], 7: ["z", "c", "s"], 8: ["a", "ang"],
    9: ["ai", "an"], 10: ["ao"], 11: ["e", "eng"], 12: ["ei", "en"], 13: ["er"],
    14: ["i", "ii"], 15: ["o"], 16: ["ou"], 17: ["u"], 18: ["v"], 19: ["iii"],
}


def test_mandarin_inventory_has_21_initials_and_the_seed_classes():
    initials = MANDARIN.labels("initials")
    assert len(initials) == 21
    assert all(MANDARIN.info(u).kind is UnitKind.INITIAL for u in initials)
    for viseme, labels in SEED_CLASSES.items():
        for label in labels:
            assert MANDARIN.info(label).viseme == viseme, label
    assert len(MANDARIN.viseme_names) == 20


def test_compound_finals_use_their_main_vowel_and_keep_the_sequence():
    assert MANDARIN.info("iao").viseme == 10
    assert MANDARIN.info("ia").sequence == (14, 8)
    assert MANDARIN.info("uang").viseme == 8
    assert MANDARIN.info("uang").sequence[0] == 17


def test_english_inventory_is_arpabet_39_with_jeffers_barley_classes():
    phones = [u for u in ENGLISH.labels() if u != SIL]
    assert len(phones) == 39
    assert {ENGLISH.info(p).viseme for p in ("P", "B", "M")} == {3}
    assert ENGLISH.info("F").viseme == ENGLISH.info("V").viseme
    assert ENGLISH.info("AA").kind is UnitKind.VOWEL
    assert ENGLISH.info("K").kind is UnitKind.CONSONANT
    assert ENGLISH.info(SIL).tree == "vowels"


def test_hardness_defaults_follow_design():
    h = {u: MANDARIN.info(u).hardness for u in MANDARIN.labels()}
    assert h["b"] > h["f"] > h["d"] > h["g"]
    assert h["u"] > h["e"]
    assert all(0.0 <= v <= 1.0 for v in h.values())


def test_unknown_language_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown language 'fr'"):
        get_language("fr")


@pytest.mark.parametrize(
    "pinyin, units, tone",
    [
        ("yi1", ["i"], 1), ("wu3", ["u"], 3), ("yu2", ["v"], 2), ("yue4", ["ve"], 4),
        ("yuan3", ["van"], 3), ("yun2", ["vn"], 2), ("wen4", ["uen"], 4),
        ("shui3", ["sh", "uei"], 3), ("niu2", ["n", "iou"], 2), ("zi1", ["z", "ii"], 1),
        ("zhi1", ["zh", "iii"], 1), ("ri4", ["r", "iii"], 4), ("ci2", ["c", "ii"], 2),
        ("lv4", ["l", "v"], 4), ("nü3", ["n", "v"], 3), ("lu:3", ["l", "v"], 3),
        ("jun1", ["j", "vn"], 1), ("xue2", ["x", "ve"], 2), ("qu4", ["q", "v"], 4),
        ("hua1", ["h", "ua"], 1), ("huar1", ["h", "ua", "er"], 1), ("er2", ["er"], 2),
        ("n2", ["en"], 2), ("ng2", ["eng"], 2), ("m2", ["m", "en"], 2), ("de", ["d", "e"], 5),
        ("ui2", ["uei"], 2), ("ê2", ["eh"], 2),
    ],
)
def test_parse_syllable(pinyin, units, tone):
    syllable = parse_syllable(pinyin)
    assert syllable.units() == units
    assert syllable.tone == tone


@pytest.mark.parametrize("bad", ["", "xyz3", "zhi9", "iii4", "bv1", "12"])
def test_parse_syllable_rejects_non_syllables(bad):
    with pytest.raises(TextError):
        parse_syllable(bad)


@pytest.mark.parametrize("pinyin", ["ni3", "zhi4", "lv4", "yuan2", "wei4", "jun1", "you3", "si4"])
def test_spell_inverts_parse(pinyin):
    s = parse_syllable(pinyin)
    assert spell(s.initial, s.final, s.tone) == pinyin
