"""``python -m cryocooler_ros.cli``: the ``cryocooler`` command."""

import sys

from . import main

sys.exit(main())
