"""`python -m asmc_offboard` runs the command line."""

import sys

from asmc_offboard.cli import main

sys.exit(main())
