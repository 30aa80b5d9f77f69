"""``python -m pfields``: the command line."""

from .cli import main

raise SystemExit(main())
