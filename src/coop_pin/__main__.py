"""``python -m coop_pin`` runs the ``coop-pin`` command line."""

import sys

from .cli import main

sys.exit(main())
