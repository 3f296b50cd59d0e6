"""``python -m wair.cli``: the ``wair`` command."""

import sys

from .command import main

sys.exit(main())
