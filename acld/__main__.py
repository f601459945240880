"""``python -m acld``: the same command line as the ``acld`` script."""

import sys

from .cli import main

sys.exit(main())
