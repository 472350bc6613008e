"""``python -m workbench.site``: build the course site (see :mod:`workbench.site.build`)."""

import sys

from workbench.site.build import main

sys.exit(main())
