"""Corpus design: choose the sentences to record so that the corpus covers contexts (DESIGN.md §6).

The seed's analysis phase uses the VD model (DESIGN.md §4): a unit's look depends on its
neighbours through their viseme class, most of all the ±1 neighbours. So a *combination* is
``(unit label, viseme class of the unit before, viseme class of the unit after)`` — ``sil``
(class 0) past the edges and at pauses — and a good script covers as many combinations as
possible in as few sentences as possible.

Greedy selection
    Repeatedly take the candidate sentence that adds the most combinations not yet covered
    (ties: fewer units, then earlier in the pool); lazy evaluation, since a sentence's gain can
    only shrink as others are chosen. Once no candidate adds anything new, the target rises to
    two instances per combination, then three, and so on, so that ``n`` sentences are always
    chosen while the pool lasts.

Candidate pools
    A text file of sentences (one per line; blank lines and ``#`` comments skipped, lines the
    front end cannot read reported and skipped), or ``builtin``: the project makes its own —

    - Mandarin: random word sequences of 4–10 syllables from jieba's dictionary (``dict.txt``,
      the words of jieba's segmenter), limited to the most frequent common words (nouns, verbs,
      adjectives, adverbs, pronouns, place and time words; no personal names, idioms or
      abbreviations; single characters only among the very most frequent words), drawn with
      probability ∝ sqrt(frequency), seeded;
    - English: sentences of two grammars in turn, seeded: GRID's (command colour preposition
      letter digit adverb) and an everyday one (:data:`EVERYDAY_GRAMMAR`: subject verb object
      place), whose words hold the phones GRID's vocabulary lacks (HH, NG, SH, ZH, ER, OY, UH).

Coverage
    Per label: combinations covered by the script, combinations *reachable* (occurring anywhere
    in the pool) and *possible* (every pair of context classes that the unit kinds allow: in
    Mandarin an initial is followed by a final, and preceded by a final or a pause).
"""

from __future__ import annotations

import heapq
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from unitsel.errors import UnitselError
from unitsel.text.inventory import SIL, UnitKind, get_language
from unitsel.text.utterance import Utterance

Combination = tuple[str, int, int]
"""``(label, viseme class before, viseme class after)``."""

BUILTIN = "builtin"
DEFAULT_POOL_SIZE = 3000
MIN_SYLLABLES, MAX_SYLLABLES = 4, 10

#: jieba part-of-speech tags of ordinary words (noun, verb, adjective, adverb, pronoun, place,
#: time, locality, verbal/adjectival noun).
COMMON_TAGS = frozenset({"n", "v", "a", "d", "r", "s", "t", "f", "vn", "an", "ad", "ns"})
#: How many of the most frequent such words the built-in Mandarin pool draws from.
COMMON_WORDS = 8000
#: GRID's grammar (command colour preposition letter digit adverb; no "w", as in GRID).
GRID_GRAMMAR = (("bin", "lay", "place", "set"), ("blue", "green", "red", "white"),
                ("at", "by", "in", "with"), tuple("abcdefghijklmnopqrstuvxyz"),
                ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine"),
                ("again", "now", "please", "soon"))
#: An everyday grammar (subject verb object place) of common words: every English phone, the
#: ones GRID's vocabulary lacks among them (HH, NG, SH, ZH, ER, OY, UH), and sentences that end
#: on rounded vowels (*window*, *show*, *joy*) as well as on consonants.
EVERYDAY_GRAMMAR = (
    ("the boy", "my mother", "she", "he", "our teacher", "the young girl", "a tall man",
     "your father", "the children", "his brother", "that woman", "every player"),
    ("saw", "took", "pushed", "found", "is reading", "brought", "will measure", "could hear",
     "bought", "threw", "was washing", "has chosen"),
    ("a good book", "the red ball", "her new shoes", "the orange", "a small toy",
     "the hidden treasure", "a fresh fish", "the wooden chair", "three apples", "a bird",
     "a bright kite", "the usual noise"),
    ("at home", "this morning", "in the garden", "by the window", "with joy", "after lunch",
     "on the table", "near the river", "before the show", "in the kitchen", "under the bridge",
     "late at night"),
)
#: A one-character word is used only if it is among this many most frequent words.
COMMON_CHARACTERS = 600

_HANZI = re.compile(r"^[\u4e00-\u9fff]{1,4}$")


# --- combinations ---------------------------------------------------------------------------


def combinations(utterance: Utterance) -> frozenset[Combination]:
    """The (unit, context-class) combinations of an utterance (module docstring)."""
    inventory = get_language(utterance.language)
    units = utterance.units

    def viseme(j: int) -> int:
        return units[j].viseme if 0 <= j < len(units) else inventory.info(SIL).viseme

    return frozenset((u.label, viseme(i - 1), viseme(i + 1)) for i, u in enumerate(units))


def possible_combinations(language: str) -> dict[str, int]:
    """Per label, the number of context-class pairs its unit kind allows (module docstring)."""
    inventory = get_language(language)
    classes: dict[UnitKind, set[int]] = {}
    for info in inventory.units.values():
        classes.setdefault(info.kind, set()).add(info.viseme)
    pause = classes[UnitKind.SIL]
    everything = set().union(*classes.values())
    counts = {}
    for label, info in inventory.units.items():
        if language == "zh":
            finals = classes[UnitKind.FINAL]
            if info.kind is UnitKind.INITIAL:
                before, after = pause | finals, finals
            elif info.kind is UnitKind.FINAL:
                before, after = everything, everything
            else:  # sil: after a final or a pause, before anything
                before, after = pause | finals, everything
        else:
            before = after = everything
        counts[label] = len(before) * len(after)
    return counts


@dataclass(frozen=True)
class Candidate:
    """A pool sentence with its units and combinations."""

    text: str
    labels: tuple[str, ...]
    combinations: frozenset[Combination]

    @property
    def n_units(self) -> int:
        return len(self.labels)


def make_candidates(texts: Iterable[str], language: str, source: str = "the pool"
                    ) -> tuple[list[Candidate], list[str]]:
    """Candidates of the texts the front end can read, and messages about the others.

    Duplicate sentences are kept once.
    """
    from unitsel.text import text_to_utterance

    candidates, skipped, seen = [], [], set()
    for line_number, text in enumerate(texts, start=1):
        text = text.strip()
        if not text or text.startswith("#") or text in seen:
            continue
        seen.add(text)
        try:
            utterance = text_to_utterance(text, language)
        except UnitselError as error:
            skipped.append(f"{source}, line {line_number}: {error}")
            continue
        candidates.append(Candidate(text, tuple(utterance.labels), combinations(utterance)))
    return candidates, skipped


# --- pools ----------------------------------------------------------------------------------


def _jieba_words() -> tuple[list[str], np.ndarray]:
    """The most frequent common words of jieba's dictionary and their frequencies."""
    import jieba

    rows = []
    with jieba.get_dict_file() as f:
        for raw in f:
            parts = raw.decode("utf-8").split()
            if len(parts) == 3 and parts[2] in COMMON_TAGS and _HANZI.match(parts[0]):
                rows.append((int(parts[1]), parts[0]))
    rows.sort(key=lambda r: (-r[0], r[1]))
    # single characters only among the most frequent words (else bound morphemes creep in)
    rows = [r for k, r in enumerate(rows) if len(r[1]) > 1 or k < COMMON_CHARACTERS]
    rows = rows[:COMMON_WORDS]
    return [w for _, w in rows], np.array([f for f, _ in rows], dtype=np.float64)


def builtin_pool(language: str = "zh", size: int = DEFAULT_POOL_SIZE, seed: int = 0) -> list[str]:
    """``size`` distinct candidate sentences the project makes itself (module docstring)."""
    language = get_language(language).code
    rng = np.random.default_rng(seed)
    sentences: list[str] = []
    seen: set[str] = set()
    if language == "zh":
        words, freq = _jieba_words()
        p = np.sqrt(freq)
        p /= p.sum()
        attempts = 0
        while len(sentences) < size and attempts < 20 * size:
            attempts += 1
            target = int(rng.integers(MIN_SYLLABLES, MAX_SYLLABLES + 1))
            chosen, syllables = [], 0
            for index in rng.choice(len(words), size=12, p=p):
                word = words[index]
                if syllables + len(word) > target:
                    continue
                chosen.append(word)
                syllables += len(word)
                if syllables == target:
                    break
            sentence = "".join(chosen)
            if syllables >= MIN_SYLLABLES and sentence not in seen:
                seen.add(sentence)
                sentences.append(sentence)
        return sentences
    grids = _grammar_sentences(GRID_GRAMMAR, size - size // 2, rng)
    everyday = _grammar_sentences(EVERYDAY_GRAMMAR, size // 2, rng)
    for k, sentence in enumerate(grids):  # in turn: GRID's, everyday, GRID's, ...
        sentences.append(sentence)
        if k < len(everyday):
            sentences.append(everyday[k])
    return sentences


def _grammar_sentences(grammar: Sequence[Sequence[str]], n: int, rng: np.random.Generator
                       ) -> list[str]:
    """``n`` distinct sentences of ``grammar`` (one phrase of each group in turn), drawn
    without replacement."""
    total = int(np.prod([len(g) for g in grammar]))
    sentences = []
    for index in rng.permutation(total)[:n]:
        words, rest = [], int(index)
        for group in grammar:
            rest, k = divmod(rest, len(group))
            words.append(group[k])
        sentences.append(" ".join(words))
    return sentences


def read_pool(pool: str | Path, language: str, size: int = DEFAULT_POOL_SIZE, seed: int = 0
              ) -> tuple[list[Candidate], list[str]]:
    """Candidates from a pool file, or the built-in pool for ``"builtin"``."""
    if str(pool) == BUILTIN:
        return make_candidates(builtin_pool(language, size, seed), language, "the built-in pool")
    path = Path(pool)
    if not path.is_file():
        raise UnitselError(f"{path}: no such pool file (give a text file with one sentence per "
                           f"line, or the word {BUILTIN!r})")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as error:
        raise UnitselError(f"{path}: not UTF-8 text (byte {error.start}); save it as "
                           "UTF-8") from None
    candidates, skipped = make_candidates(lines, language, str(path))
    if not candidates:
        detail = f"; first problem: {skipped[0]}" if skipped else ""
        raise UnitselError(f"{path}: no sentence of the pool can be read{detail}")
    return candidates, skipped


# --- selection ------------------------------------------------------------------------------


def select_greedy(candidates: Sequence[Candidate], n: int) -> list[int]:
    """Indices of ``n`` candidates chosen greedily for coverage (module docstring)."""
    counts: dict[Combination, int] = {}
    chosen: list[int] = []
    left = set(range(len(candidates)))
    level = 1

    def gain(i: int, level: int) -> int:
        return sum(counts.get(c, 0) < level for c in candidates[i].combinations)

    while len(chosen) < n and left:
        heap = [(-gain(i, level), candidates[i].n_units, i) for i in sorted(left)]
        heapq.heapify(heap)
        while len(chosen) < n and heap:
            negative, units, i = heapq.heappop(heap)
            fresh = gain(i, level)
            if fresh != -negative:  # stale: gains only shrink, so push back and look again
                heapq.heappush(heap, (-fresh, units, i))
                continue
            if fresh == 0:
                break
            chosen.append(i)
            left.discard(i)
            for c in candidates[i].combinations:
                counts[c] = counts.get(c, 0) + 1
        level += 1
    return chosen


def select_random(candidates: Sequence[Candidate], n: int, seed: int = 0) -> list[int]:
    """``n`` candidates drawn at random (the baseline greedy selection must beat)."""
    rng = np.random.default_rng(seed)
    return [int(i) for i in rng.permutation(len(candidates))[:n]]


@dataclass
class Coverage:
    """Combinations covered by a script, per label (module docstring)."""

    language: str
    covered: dict[str, set[Combination]] = field(default_factory=dict)
    reachable: dict[str, set[Combination]] = field(default_factory=dict)
    possible: dict[str, int] = field(default_factory=dict)

    @property
    def n_covered(self) -> int:
        return sum(len(v) for v in self.covered.values())

    @property
    def n_reachable(self) -> int:
        return sum(len(v) for v in self.reachable.values())

    @property
    def n_possible(self) -> int:
        return sum(self.possible.values())

    def summary(self, per_label: bool = True) -> str:
        """Totals and (optionally) one line per label: covered / reachable / possible."""
        share = self.n_covered / max(self.n_reachable, 1)
        labels_seen = sum(bool(v) for v in self.covered.values())
        lines = [
            f"coverage: {self.n_covered} of {self.n_reachable} (unit, context-class) "
            f"combinations the pool offers ({share:.0%}); {self.n_possible} allowed by the unit "
            f"kinds; {labels_seen} of {len(self.possible)} labels appear",
        ]
        if per_label:
            lines.append("per label: covered/in pool/allowed")
            cells = [f"{label:>5} {len(self.covered.get(label, ())):>3}/"
                     f"{len(self.reachable.get(label, ())):<3}/{self.possible[label]:<4}"
                     for label in self.possible]
            lines.extend("  " + "  ".join(cells[i:i + 6]) for i in range(0, len(cells), 6))
        return "\n".join(lines)


def coverage(candidates: Sequence[Candidate], chosen: Iterable[int], language: str) -> Coverage:
    """How well ``chosen`` covers the combinations of ``candidates``."""
    result = Coverage(language, possible=possible_combinations(language))
    for label in result.possible:
        result.covered[label] = set()
        result.reachable[label] = set()
    for candidate in candidates:
        for c in candidate.combinations:
            result.reachable[c[0]].add(c)
    for i in chosen:
        for c in candidates[i].combinations:
            result.covered[c[0]].add(c)
    return result


@dataclass
class Script:
    """A designed recording script."""

    sentences: list[str]
    coverage: Coverage
    pool_size: int
    skipped: list[str] = field(default_factory=list)

    def write(self, path: str | Path) -> None:
        """One sentence per line, UTF-8."""
        Path(path).write_text("".join(f"{s}\n" for s in self.sentences), encoding="utf-8")


def design_script(pool: str | Path | Sequence[str] = BUILTIN, n: int = 100,
                  language: str = "zh", seed: int = 0,
                  pool_size: int = DEFAULT_POOL_SIZE) -> Script:
    """Choose ``n`` sentences of ``pool`` greedily for coverage.

    Parameters
    ----------
    pool : path, ``"builtin"`` or sequence of str
        A pool file, the built-in pool, or the candidate sentences themselves.
    n : int
        Sentences to choose (fewer if the pool is smaller).
    language : {"zh", "en"}
    seed : int
        Seeds the built-in pool.
    pool_size : int
        Size of the built-in pool.
    """
    language = get_language(language).code
    if n < 1:
        raise UnitselError(f"-n must be at least 1, got {n}")
    if isinstance(pool, str | Path):
        candidates, skipped = read_pool(pool, language, pool_size, seed)
    else:
        candidates, skipped = make_candidates(pool, language)
        if not candidates:
            raise UnitselError("no sentence of the pool can be read")
    chosen = select_greedy(candidates, n)
    return Script([candidates[i].text for i in chosen], coverage(candidates, chosen, language),
                  len(candidates), skipped)


__all__ = [
    "BUILTIN",
    "Candidate",
    "Combination",
    "Coverage",
    "Script",
    "builtin_pool",
    "combinations",
    "coverage",
    "design_script",
    "make_candidates",
    "possible_combinations",
    "read_pool",
    "select_greedy",
    "select_random",
]
