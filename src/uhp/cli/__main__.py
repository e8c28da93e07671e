"""``python -m uhp.cli``: the ``uhp`` command, as ``python -m uhp`` (see :mod:`uhp.cli`)."""

import sys

from uhp.cli import main

sys.exit(main())
