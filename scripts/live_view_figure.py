#!/usr/bin/env python3
"""``ros2 run glider_bringup live_view_figure`` as a script (source scripts/env.sh first)."""
import sys

from glider_bringup.live_view_figure import main

sys.exit(main())
