"""English text front end: CMUdict pronunciations, letter names, numbers, errors (DESIGN.md §3)."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from unitsel.errors import PronunciationError, TextError
from unitsel.text import ENGLISH, text_to_utterance
from unitsel.text.durations import PAUSES
from unitsel.text.english import (
    GRID_LETTER_NAMES,
    english_plan,
    number_to_words,
    pronounce,
)


@pytest.mark.parametrize(
    ("word", "phones"),
    [
        ("hello", "HH AH L OW"),
        ("bin", "B IH N"),
        ("lay", "L EY"),
        ("place", "P L EY S"),
        ("set", "S EH T"),
        ("blue", "B L UW"),
        ("green", "G R IY N"),
        ("please", "P L IY Z"),
        ("HELLO", "HH AH L OW"),
        ("Blue", "B L UW"),
        ("don't", "D OW N T"),
        ("it's", "IH T S"),
        ("don’t", "D OW N T"),  # typographic apostrophe
        ("café", "K AH F EY"),  # accents folded for the look-up
        ("well-known", "W EH L N OW N"),
    ],
)
def test_dictionary_words_stress_stripped(word, phones):
    assert pronounce(word) == phones.split()


def test_clitics_added_to_the_stem_when_the_dictionary_lacks_the_form():
    assert pronounce("Bob'll") == ["B", "AA", "B", "L"]
    # 's follows the plural rule: IH Z after a sibilant, S after voiceless, Z after voiced
    assert pronounce("Mike's") == ["M", "AY", "K", "S"]
    assert pronounce("cod's") == ["K", "AA", "D", "Z"]
    assert pronounce("Rose's")[-2:] == ["IH", "Z"]


# Letter names checked against CMUdict's own entries for the spelled-out names.
_SPELLED_LETTER_NAMES = {
    "b": "bee", "c": "see", "d": "dee", "g": "gee", "i": "eye", "j": "jay", "k": "kay",
    "l": "el", "m": "em", "n": "en", "o": "oh", "p": "pea", "q": "queue", "r": "are",
    "s": "ess", "t": "tea", "u": "you", "v": "vee", "x": "ex", "y": "why", "z": "zee",
}


@pytest.mark.parametrize(("letter", "name"), sorted(_SPELLED_LETTER_NAMES.items()))
def test_letters_are_letter_names(letter, name):
    assert pronounce(letter) == pronounce(name)
    assert pronounce(letter.upper()) == pronounce(name)


@pytest.mark.parametrize(("text", "labels"), [
    ("a good book", ["AH", "G", "UH", "D", "B", "UH", "K"]),
    ("A man saw a bird.", ["AH", "M", "AE", "N", "S", "AO", "AH", "B", "ER", "D"]),
    ('Fine. "A cat"', ["F", "AY", "N", "sil", "AH", "K", "AE", "T"]),
    ("plan A", ["P", "L", "AE", "N", "EY"]),
    ("bin blue at A one now", ["B", "IH", "N", "B", "L", "UW", "AE", "T", "EY", "W", "AH", "N",
                               "N", "AW"]),
])
def test_a_is_the_article_in_running_text_and_a_capital_inside_a_sentence_the_letter(
        text, labels):
    assert list(text_to_utterance(text, "en").labels[1:-1]) == labels


@pytest.mark.parametrize(("text", "words", "labels"), [
    ("Dr. Who is here.", ["Dr", "Who", "is", "here"], "D AA K T ER HH UW IH Z HH IY R"),
    ("on Sunset Dr. now", ["on", "Sunset", "Dr", "now"], "AA N S AH N S EH T D R AY V N AW"),
    ("St. Louis, Main St.", ["St", "Louis", "Main", "St"],
     "S EY N T L UW IH S sil M EY N S T R IY T"),
    ("Mr. Smith", ["Mr", "Smith"], "M IH S T ER S M IH TH"),
    ("e.g. the U.S. at 5 a.m.", ["e.g.", "the", "U.S.", "at", "5", "a.m."],
     "IY JH IY DH AH Y UW EH S AE T F AY V EY EH M"),
    ("1999's end", ["1999's", "end"], "N AY N T IY N N AY N T IY N AY N Z EH N D"),
    ("Prof. X vs. Y", ["Prof", "X", "vs", "Y"], "P R AH F EH S ER EH K S V ER S AH S W AY"),
])
def test_abbreviations_initialisms_and_a_numbers_s(text, words, labels):
    """An abbreviation's full stop is no pause; Dr. and St. before a name are doctor and
    saint; letters with full stops are spelled; a number's 's follows the plural rule."""
    utterance = text_to_utterance(text, "en")
    assert [w.text for w in utterance.words] == words
    assert " ".join(utterance.labels[1:-1]) == labels


def test_grids_letter_names_make_every_one_letter_word_a_letter():
    from unitsel.speech import target_units

    grid = target_units("bin blue at a one now", "en", letter_names=GRID_LETTER_NAMES).labels
    assert list(grid[7:10]) == ["AE", "T", "EY"]
    assert list(target_units("at a one", "en").labels[1:4]) == ["AE", "T", "AH"]


def test_letters_not_taken_from_the_dictionarys_first_entry():
    # CMUdict's first entry for "a" is the article AH0; GRID says the letter /eI/.
    assert pronounce("a") == ["EY"]
    assert pronounce("f") == ["EH", "F"]
    assert pronounce("h") == ["EY", "CH"]
    assert pronounce("e") == ["IY"]
    assert pronounce("u") == ["Y", "UW"]
    assert pronounce("w") == ["D", "AH", "B", "AH", "L", "Y", "UW"]


def test_every_grid_letter_is_a_letter_name_of_known_phones():
    for letter in "abcdefghijklmnopqrstuvxyz":  # GRID's letters: a-z without w
        phones = pronounce(letter, GRID_LETTER_NAMES)
        assert phones and all(p in ENGLISH for p in phones)
    assert pronounce("z", GRID_LETTER_NAMES) == pronounce("zed")
    assert pronounce("z") == pronounce("zee")


_DIGIT_NAMES = ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine"]


@pytest.mark.parametrize("digit", range(10))
def test_digits_read_as_their_names(digit):
    name = _DIGIT_NAMES[digit]
    assert pronounce(str(digit)) == pronounce(name)
    _, words = english_plan(str(digit))
    assert words == [(str(digit), " ".join(pronounce(name)))]


@pytest.mark.parametrize(
    ("number", "words"),
    [
        ("0", "zero"),
        ("15", "fifteen"),
        ("21", "twenty-one"),
        ("100", "one hundred"),
        ("101", "one hundred one"),
        ("999", "nine hundred ninety-nine"),
        ("1024", "one thousand twenty-four"),
        ("1984", "nineteen eighty-four"),
        ("1900", "nineteen hundred"),
        ("1905", "nineteen oh five"),
        ("2005", "two thousand five"),
        ("2026", "twenty twenty-six"),
        ("2,026", "two thousand twenty-six"),
        ("1,000,000", "one million"),
        ("3000000", "three million"),
        ("12,345", "twelve thousand three hundred forty-five"),
        ("3.5", "three point five"),
        ("0.25", "zero point two five"),
        (".5", "point five"),
        ("-4", "minus four"),
        ("007", "zero zero seven"),
        ("1234567890123456", "one two three four five six seven eight nine zero one two three "
                             "four five six"),
    ],
)
def test_number_to_words(number, words):
    assert number_to_words(number) == words.split()


def test_years_can_be_turned_off():
    assert number_to_words("2026", years=False) == ["two", "thousand", "twenty-six"]


def _plan_words(text):
    return [w for w, _ in english_plan(text)[1]]


def _plan_pronunciation(text):
    return " ".join(p for _, p in english_plan(text)[1])


@pytest.mark.parametrize(
    ("text", "spoken"),
    [
        ("15%", "fifteen percent"),
        ("it is 3.5", "it is three point five"),
        ("the 21st", "the twenty first"),
        ("the 1990s", "the nineteen nineties"),
        ("$3.50", "three dollars fifty cents"),
        ("$1", "one dollar"),
        ("5€", "five euros"),
        ("3:05", "three oh five"),
        ("3:00", "three o'clock"),
        ("salt & pepper", "salt and pepper"),
        ("GPU", "g p u"),  # unknown capitals are spelled
    ],
)
def test_numbers_symbols_and_acronyms_in_text(text, spoken):
    assert _plan_pronunciation(text) == " ".join(" ".join(pronounce(w)) for w in spoken.split())


def test_plan_units_pauses_and_words():
    plan, words = english_plan("Bin blue, at F two. Now!")
    assert [w for w, _ in words] == ["Bin", "blue", "at", "F", "two", "Now"]
    assert words[3] == ("F", "EH F")
    marks = [u.mark for u in plan if u.label == "sil"]
    assert marks == [",", ".", "!"]
    assert all(m in PAUSES for m in marks)
    # every phone unit points at its word, and the words' phones are the units in order
    for index, (_, pron) in enumerate(words):
        assert [u.label for u in plan if u.word == index] == pron.split()
    assert all(u.word is None for u in plan if u.label == "sil")


def test_hyphen_splits_words_without_a_pause_and_quotes_are_dropped():
    assert _plan_words("a well-known 'hello'") == ["a", "well", "known", "hello"]
    utterance = text_to_utterance("well-known", "en")
    assert utterance.labels == ["sil", *pronounce("well"), *pronounce("known"), "sil"]


def test_ellipsis_and_newline_are_pauses():
    plan, _ = english_plan("wait... then\nnext")
    assert [u.mark for u in plan if u.label == "sil"] == ["…", "\n"]


def test_text_to_utterance_grid_sentence():
    utterance = text_to_utterance("bin blue at f two now", "en")
    utterance.validate()
    assert utterance.labels == ["sil", "B", "IH", "N", "B", "L", "UW", "AE", "T", "EH", "F",
                                "T", "UW", "N", "AW", "sil"]
    assert [w.text for w in utterance.words] == ["bin", "blue", "at", "f", "two", "now"]
    assert utterance.words[3].pronunciation == "EH F"
    f_units = [u for u in utterance.units if u.word == 3]
    assert (f_units[0].start, f_units[-1].end) == (utterance.words[3].start,
                                                   utterance.words[3].end)


def test_unknown_words_are_all_named_with_positions():
    with pytest.raises(PronunciationError) as caught:
        english_plan("blorf and zzyzx ok")
    error = caught.value
    assert error.words == ["blorf", "zzyzx"]
    message = str(error)
    assert "'blorf' (at character 0)" in message
    assert "'zzyzx' (at character 10)" in message
    assert "spelling" in message and "alignment" in message


def test_unknown_single_word_from_pronounce():
    with pytest.raises(PronunciationError, match="qxzvk") as caught:
        pronounce("qxzvk")
    assert caught.value.words == ["qxzvk"]


def test_emoji_is_a_text_error_with_position():
    with pytest.raises(TextError) as caught:
        english_plan("hello 👍🏽 world")
    error = caught.value
    assert not isinstance(error, PronunciationError)
    assert error.position == 6
    assert error.span == "👍🏽"
    assert "character 6" in str(error)


def test_hanzi_in_english_mode_points_to_mandarin():
    with pytest.raises(TextError) as caught:
        english_plan("hello 你好")
    assert caught.value.span == "你好" and caught.value.position == 6
    assert "'zh'" in str(caught.value)


@pytest.mark.parametrize("text", ["", "   ", "...", "!?", "'\"()"])
def test_empty_or_nothing_pronounceable(text):
    with pytest.raises(TextError) as caught:
        english_plan(text)
    assert not isinstance(caught.value, PronunciationError)


_ALPHABET = st.sampled_from(
    list("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789")
    + list(" \n\t.,;:!?-'’\"()$€%&+@°…—")
    + ["é", "ß", "你", "好", "👍", "\u200d", "\x00", "ʃ", "١"]
)
_WORDS = st.sampled_from(["bin", "blue", "at", "f", "two", "now", "hello", "don't", "2026",
                          "3.5", "15th", "1990s", "$3.50", "3:05", "well-known", "blorf"])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(_WORDS, st.text(_ALPHABET, max_size=6)), max_size=8).map(" ".join))
def test_random_text_raises_only_text_errors(text):
    try:
        utterance = text_to_utterance(text, "en")
    except TextError:
        return
    utterance.validate()
    assert utterance.words
    assert all(u.label in ENGLISH for u in utterance.units)
    assert utterance.labels[0] == "sil" and utterance.labels[-1] == "sil"
    for index, word in enumerate(utterance.words):
        assert [u.label for u in utterance.units if u.word == index] == \
            word.pronunciation.split()


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=20))
def test_arbitrary_unicode_raises_only_text_errors(text):
    try:
        utterance = text_to_utterance(text, "en")
    except TextError:
        return
    utterance.validate()
