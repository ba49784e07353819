"""``python -m hddpg`` runs the command line."""

import sys

from hddpg.cli import main

sys.exit(main())
