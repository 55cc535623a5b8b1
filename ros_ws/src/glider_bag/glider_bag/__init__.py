"""MCAP recording and replay of the glider topics.

``glider_bag.writer`` and ``glider_bag.reader`` are ROS-free (they work without rclpy.init);
``glider_bag.recorder_node`` and ``glider_bag.replay`` are the ROS 2 executables.
"""

__version__ = '0.1.0'
