"""``python -m pdg_pin``: the same as the ``pdg`` command."""

import sys

from .cli import main

sys.exit(main())
