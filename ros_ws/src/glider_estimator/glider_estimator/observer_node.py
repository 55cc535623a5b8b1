"""Placeholder ``observer`` node: a thin rclpy node that only spins.

Run with ``ros2 run glider_estimator observer [--ros-args ...]``. The real implementation will
replace the body of :class:`ObserverNode`; the entry point and node name stay.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

NODE_NAME = 'observer'


class ObserverNode(Node):
    """Node named ``observer`` that does nothing but report that it is up."""

    def __init__(self):
        super().__init__(NODE_NAME)
        sim_time = self.get_parameter('use_sim_time').value
        self.get_logger().info(
            f'{self.get_fully_qualified_name()} started (use_sim_time={sim_time})')


def main(args=None):
    """Entry point of ``ros2 run glider_estimator observer``."""
    rclpy.init(args=args)
    node = None
    try:
        node = ObserverNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
