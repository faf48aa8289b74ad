"""``python -m fleet`` is the ``fleet`` command, as ``python -m fleet.tools`` is (for tools that run the
project's command through its interpreter, e.g. ``../shared/tools/stage-bench``). It is the command's
entry point, not part of the kernel: the layer test leaves it out of the kernel's floor."""

import sys

try:
    from fleet.tools.entry import main
except KeyboardInterrupt:  # Ctrl-C while the command loads: exit 130, no traceback
    sys.exit(130)

sys.exit(main())
