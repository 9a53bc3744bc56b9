"""``python -m sphcore``: the same as the ``sphcore`` command."""

from .cli import main

raise SystemExit(main())
