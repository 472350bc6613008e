"""``python -m workbench``: the command line (see :mod:`workbench.cli.main`)."""

import sys

from workbench.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
