#!/usr/bin/env python3
"""``ros2 run glider_bringup plot_plan_view`` as a script (source scripts/env.sh first)."""
import sys

from glider_bringup.plot_plan_view import main

sys.exit(main())
