"""``python -m exploratory``: the same as the ``exploratory`` command."""

import sys

from .cli import main

sys.exit(main())
