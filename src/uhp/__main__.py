"""``python -m uhp``: the ``uhp`` command (see :mod:`uhp.cli`)."""

import sys

from uhp.cli import main

sys.exit(main())
