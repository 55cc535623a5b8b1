#!/usr/bin/env python3
"""``ros2 run glider_bringup launch`` as a script (source scripts/env.sh first)."""
import sys

from glider_bringup.launcher import main

sys.exit(main())
