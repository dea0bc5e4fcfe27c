"""`python -m sitl_mock` = the `sitl-mock` console script."""

from __future__ import annotations

import sys

from sitl_mock.cli import main

sys.exit(main())
