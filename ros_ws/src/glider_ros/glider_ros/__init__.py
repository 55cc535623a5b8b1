"""ROS 2 plumbing shared by the glider nodes (no model or simulator code)."""
