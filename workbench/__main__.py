"""``python -m workbench``: the command line (as the ``workbench`` script)."""

import sys

from workbench.commands.main import main

sys.exit(main())
