"""The ``corpus-tools`` command (:func:`main`) and ``unitsel say``, registered on unitsel's
command through the ``unitsel.commands`` entry point (:mod:`corpus_tools.cli.say`).

One module per group of sub-commands: :mod:`~corpus_tools.cli.commands` (build, info, report, and
the parser), :mod:`~corpus_tools.cli.align`, :mod:`~corpus_tools.cli.design`,
:mod:`~corpus_tools.cli.demo`, :mod:`~corpus_tools.cli.say`.
"""

from __future__ import annotations

from collections.abc import Sequence


def build_parser():
    """The ``corpus-tools`` parser (:func:`corpus_tools.cli.commands.build_parser`)."""
    from corpus_tools.cli.commands import build_parser as build

    return build()


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``corpus-tools`` (:func:`corpus_tools.cli.commands.main`); imported on call, so that
    ``unitsel``, which loads :mod:`corpus_tools.cli.say` from this package, does not pay for
    the corpus-tools parser."""
    from corpus_tools.cli.commands import main as run

    return run(argv)

__all__ = ["build_parser", "main"]
