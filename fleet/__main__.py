"""``python -m fleet`` is the ``fleet`` command, as ``python -m fleet.tools`` is (for tools that run the
project's command through its interpreter, e.g. ``../shared/tools/stage-bench``). It is the command's
entry point, not part of the kernel: the layer test leaves it out of the kernel's floor."""

import sys

from fleet.tools.cli import main

sys.exit(main())
