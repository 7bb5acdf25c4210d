"""``python -m pegexplore.cli``: the ``pegexplore`` console script."""

import sys

from .main import main

sys.exit(main())
