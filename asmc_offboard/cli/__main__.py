"""`python -m asmc_offboard.cli ...`: the same as the `asmc-offboard` command."""

import sys

from asmc_offboard.cli import main

sys.exit(main())
