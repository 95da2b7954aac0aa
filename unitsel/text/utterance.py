"""The timed unit sequence that every front end and alignment reader produces (DESIGN.md §3).

An :class:`Utterance` is a list of :class:`TimedUnit` (label, kind, viseme class, tone, start and
end seconds) plus the words they belong to. Context — the units at offsets −2, −1, +1, +2, with
``sil`` past the edges — is derived from the list, never stored.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

from unitsel.text.inventory import SIL, Language, UnitKind, get_language

CONTEXT_OFFSETS = (-2, -1, 1, 2)

#: Longest utterance accepted (seconds): an alignment, text or audio asking for more is refused
#: with the interval or option at fault before anything is allocated for its frames (three hours
#: is far beyond any sentence to be synthesised or recording to be indexed, yet its per-frame
#: arrays still fit in memory).
MAX_UTTERANCE_SECONDS = 3 * 3600.0


@dataclass(frozen=True)
class TimedUnit:
    """One unit with its times.

    Attributes
    ----------
    label : str
        Unit label in the language's inventory (``zh``, ``iii``, ``AH``, ``sil``).
    kind : UnitKind
        Initial, final, consonant, vowel or sil.
    viseme : int
        Static viseme class.
    start, end : float
        Seconds from the start of the utterance's media.
    tone : int or None
        Tone of a Mandarin final (1–5); None elsewhere.
    word : int or None
        Index into :attr:`Utterance.words` of the word the unit belongs to (None for pauses).
    """

    label: str
    kind: UnitKind
    viseme: int
    start: float
    end: float
    tone: int | None = None
    word: int | None = None

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass(frozen=True)
class Word:
    """A word (or Mandarin syllable group) of the utterance: its text and times."""

    text: str
    start: float
    end: float
    pronunciation: str = ""


@dataclass(frozen=True)
class Utterance:
    """Timed units of one utterance in one language.

    Build one with :meth:`from_labels` (which checks labels against the inventory and fills
    kind and viseme) or by passing ready :class:`TimedUnit` objects.
    """

    language: str
    units: tuple[TimedUnit, ...]
    words: tuple[Word, ...] = ()
    source: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "units", tuple(self.units))
        object.__setattr__(self, "words", tuple(self.words))

    # --- construction -----------------------------------------------------------------------

    @staticmethod
    def make_unit(
        lang: Language | str,
        label: str,
        start: float,
        end: float,
        tone: int | None = None,
        word: int | None = None,
    ) -> TimedUnit:
        """A :class:`TimedUnit` whose kind and viseme come from the inventory.

        Raises ``KeyError`` naming the label when it is not in the inventory.
        """
        inventory = get_language(lang) if isinstance(lang, str) else lang
        info = inventory.info(label)
        return TimedUnit(label, info.kind, info.viseme, float(start), float(end), tone, word)

    @classmethod
    def from_labels(
        cls,
        language: str,
        items: Sequence[tuple[str, float, float]],
        words: Sequence[Word] = (),
        source: str | None = None,
    ) -> Utterance:
        """Utterance from ``(label, start, end)`` triples."""
        inventory = get_language(language)
        units = [cls.make_unit(inventory, label, start, end) for label, start, end in items]
        return cls(language, tuple(units), tuple(words), source)

    # --- access -----------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.units)

    def __iter__(self) -> Iterator[TimedUnit]:
        return iter(self.units)

    def __getitem__(self, index: int) -> TimedUnit:
        return self.units[index]

    @property
    def labels(self) -> list[str]:
        return [u.label for u in self.units]

    @property
    def start(self) -> float:
        return self.units[0].start if self.units else 0.0

    @property
    def end(self) -> float:
        return self.units[-1].end if self.units else 0.0

    @property
    def duration(self) -> float:
        return self.end - self.start

    def context(self, index: int, offset: int) -> str:
        """Label of the unit at ``index + offset``; ``sil`` past the edges."""
        j = index + offset
        if 0 <= j < len(self.units):
            return self.units[j].label
        return SIL

    def contexts(self, index: int) -> dict[int, str]:
        """Labels at offsets −2, −1, +1, +2 of unit ``index``."""
        return {t: self.context(index, t) for t in CONTEXT_OFFSETS}

    def shifted(self, seconds: float) -> Utterance:
        """The same utterance with every time moved by ``seconds``."""
        units = tuple(
            TimedUnit(u.label, u.kind, u.viseme, u.start + seconds, u.end + seconds, u.tone, u.word)
            for u in self.units
        )
        words = tuple(Word(w.text, w.start + seconds, w.end + seconds, w.pronunciation)
                      for w in self.words)
        return Utterance(self.language, units, words, self.source)

    def to_dict(self, details: bool = False) -> dict:
        """The documented JSON form (see ``unitsel.alignment.json_format``).

        With ``details`` (``unitsel units --format json``) each unit also carries its ``kind``,
        static ``viseme`` class and ``viseme_name`` and its ``context`` at -2, -1, +1, +2, and
        times are rounded to the microsecond; the reader accepts (and checks) these keys.
        """
        def t(x: float) -> float:
            return round(x, 6) if details else x

        units = []
        inventory = get_language(self.language) if details else None
        for i, u in enumerate(self.units):
            item = {k: v for k, v in (("label", u.label), ("start", t(u.start)),
                                      ("end", t(u.end)), ("tone", u.tone), ("word", u.word))
                    if v is not None}
            if inventory is not None:
                item.update(kind=u.kind.value, viseme=u.viseme,
                            viseme_name=inventory.viseme_names[u.viseme],
                            context={f"{k:+d}": c for k, c in self.contexts(i).items()})
            units.append(item)
        return {
            "format": "unitsel-utterance",
            "version": 1,
            "language": self.language,
            "units": units,
            "words": [
                {"text": w.text, "start": t(w.start), "end": t(w.end),
                 **({"pronunciation": w.pronunciation} if w.pronunciation else {})}
                for w in self.words
            ],
        }

    def validate(self) -> None:
        """Check that units are sorted, non-overlapping and have non-negative duration.

        Raises ``ValueError`` naming the first unit at fault (1-based).
        """
        previous_end = None
        for n, u in enumerate(self.units, start=1):
            if u.start < 0 or u.end < u.start:
                raise ValueError(f"unit {n} ({u.label}) has bad times {u.start:.3f}–{u.end:.3f}")
            if previous_end is not None and u.start < previous_end - 1e-6:
                raise ValueError(
                    f"unit {n} ({u.label}) starts at {u.start:.3f} s before the previous unit "
                    f"ends ({previous_end:.3f} s)"
                )
            previous_end = u.end

    def describe(self) -> str:
        """A table of the units with viseme classes and context, for people."""
        inventory = get_language(self.language)
        visemes = [f"{u.viseme} {inventory.viseme_names[u.viseme]}" for u in self.units]
        width = max([len("viseme"), *map(len, visemes)]) + 2
        rows = [f"{'#':>3} {'start':>7} {'end':>7}  {'unit':<6}{'kind':<10}{'tone':<5}"
                f"{'viseme':<{width}}context (-2 -1 | +1 +2)"]
        for i, (u, viseme) in enumerate(zip(self.units, visemes, strict=True)):
            ctx = self.contexts(i)
            tone = "" if u.tone is None else str(u.tone)
            rows.append(
                f"{i + 1:>3} {u.start:7.3f} {u.end:7.3f}  {u.label:<6}{u.kind.value:<10}"
                f"{tone:<5}{viseme:<{width}}{ctx[-2]} {ctx[-1]} | {ctx[1]} {ctx[2]}"
            )
        return "\n".join(rows)


__all__ = ["CONTEXT_OFFSETS", "TimedUnit", "UnitKind", "Utterance", "Word"]
