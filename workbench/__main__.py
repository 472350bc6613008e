"""``python -m workbench``: the command line (see :mod:`workbench.cli.main`)."""

import sys

from workbench.cli.startup import exit_on_signals

if __name__ == "__main__":  # python -m workbench: a signal during the imports ends it now
    exit_on_signals()

from workbench.cli.main import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
