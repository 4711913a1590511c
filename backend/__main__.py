"""`python -m backend` is the `synergyfit` command."""

import sys

from backend.cli import main

sys.exit(main())
