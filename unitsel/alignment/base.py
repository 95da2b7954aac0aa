"""The one interface every alignment reader and writer implements (DESIGN.md §3, §11).

Adding a format is adding one module with an :class:`AlignmentFormat` subclass and listing it in
``unitsel.alignment.FORMATS``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path

from unitsel.text.utterance import Utterance


class AlignmentFormat(ABC):
    """A file format of timed units.

    Attributes
    ----------
    name : str
        Short name used by ``--format`` options (``textgrid``, ``htk``, ``grid``, ``json``).
    suffixes : tuple of str
        File name endings this format claims (lower case, with the dot).
    language : str or None
        The language every file of this format is in (GRID's are English), or None when the
        format holds any language.
    """

    name: str
    suffixes: tuple[str, ...]
    language: str | None = None

    def sniff(self, path: Path, head: bytes) -> bool:
        """Whether a file with these first bytes is in this format (used when the suffix is
        not decisive). The default trusts the suffix."""
        return path.suffix.lower() in self.suffixes

    @abstractmethod
    def read(self, path: Path, language: str) -> Utterance:
        """Read ``path`` into an Utterance; raise ``AlignmentError`` naming the file, tier and
        interval at fault."""

    def write(self, utterance: Utterance, path: Path) -> None:
        """Write ``utterance`` to ``path`` (formats that only read raise NotImplementedError)."""
        raise NotImplementedError(f"the {self.name} format is read-only")
