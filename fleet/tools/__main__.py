"""``python -m fleet.tools`` is the ``fleet`` command."""

import sys

from fleet.tools.cli import main

sys.exit(main())
