"""``python -m alignav`` is the ``alignav`` command."""

import sys

from alignav.cli import main

sys.exit(main())
