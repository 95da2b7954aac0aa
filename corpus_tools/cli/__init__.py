"""The ``corpus-tools`` command (:func:`main`) and ``unitsel say``, registered on unitsel's
command through the ``unitsel.commands`` entry point (:mod:`corpus_tools.cli.say`).

One module per group of sub-commands: :mod:`~corpus_tools.cli.main` (build, info, report, and
the parser), :mod:`~corpus_tools.cli.align`, :mod:`~corpus_tools.cli.design`,
:mod:`~corpus_tools.cli.demo`, :mod:`~corpus_tools.cli.say`.
"""

from corpus_tools.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
