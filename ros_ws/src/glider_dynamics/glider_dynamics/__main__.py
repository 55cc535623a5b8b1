"""``python -m glider_dynamics``: the design-analysis CLI (see :mod:`glider_dynamics.cli`)."""

import sys

from .cli import main

sys.exit(main())
