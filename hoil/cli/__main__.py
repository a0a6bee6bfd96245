"""``python -m hoil.cli``: the ``hoil`` command."""

import sys

from hoil.cli import main

sys.exit(main())
