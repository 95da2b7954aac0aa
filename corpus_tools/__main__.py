"""``python -m corpus_tools``: the same as the ``corpus-tools`` command."""

from corpus_tools.cli import main

raise SystemExit(main())
