"""``python -m uq``: see :mod:`uq.cli`."""

from .cli import main

raise SystemExit(main())
