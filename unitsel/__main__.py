"""``python -m unitsel``: the same as the ``unitsel`` command."""

from unitsel.cli.main import main

raise SystemExit(main())
