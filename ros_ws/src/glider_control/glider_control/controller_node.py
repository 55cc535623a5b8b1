"""Placeholder ``controller`` node: a thin rclpy node that only spins.

Run with ``ros2 run glider_control controller [--ros-args ...]``. The real implementation will
replace the body of :class:`ControllerNode`; the entry point and node name stay.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

NODE_NAME = 'controller'


class ControllerNode(Node):
    """Node named ``controller`` that does nothing but report that it is up."""

    def __init__(self):
        super().__init__(NODE_NAME)
        sim_time = self.get_parameter('use_sim_time').value
        self.get_logger().info(
            f'{self.get_fully_qualified_name()} started (use_sim_time={sim_time})')


def main(args=None):
    """Entry point of ``ros2 run glider_control controller``."""
    rclpy.init(args=args)
    node = None
    try:
        node = ControllerNode()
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
