"""``python -m fleet.tools`` is the ``fleet`` command."""

import sys

try:
    from fleet.tools.entry import main
except KeyboardInterrupt:  # Ctrl-C while the command loads: exit 130, no traceback
    sys.exit(130)

sys.exit(main())
