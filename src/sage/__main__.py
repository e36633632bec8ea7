"""``python -m sage`` is the ``sage`` command."""

from sage.cli import main

raise SystemExit(main())
