"""``python -m coop_pin`` runs the ``coop-pin`` command line."""

import sys

from coop_pin.cli import main

sys.exit(main())
