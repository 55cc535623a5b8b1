#!/usr/bin/env python3
"""Test-only node ``msg_echo``: echoes every glider_msgs message type and serves
SetGlidePath.

For each message type T it subscribes to ``echo_in/<t>`` and republishes what it gets,
unchanged, on ``echo_out/<t>``. The ``set_glide_path`` service answers success=True with a
message that repeats the request (so the caller can check it arrived intact), or
success=False for a non-finite request. Runs until SIGINT/SIGTERM.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from glider_ros.node_tools import destroy_nodes

import msg_samples

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)


def describe_path(path):
    return (f'xi_d={path.xi_d!r} v_d={path.v_d!r} rp3_d={path.rp3_d!r} '
            f'frame_id={path.header.frame_id!r} stamp={path.header.stamp.sec}.'
            f'{path.header.stamp.nanosec:09d}')


class MsgEcho(Node):

    def __init__(self):
        super().__init__('msg_echo')
        messages, services = msg_samples.interfaces()
        self._keep = []
        for name in messages:
            cls = msg_samples.message_class(name)
            suffix = msg_samples.topic_suffix(name)
            pub = self.create_publisher(cls, f'echo_out/{suffix}', QOS)
            self._keep.append(pub)
            self._keep.append(self.create_subscription(
                cls, f'echo_in/{suffix}', lambda msg, pub=pub: pub.publish(msg), QOS))
        srv_cls = msg_samples.service_class('SetGlidePath')
        self._keep.append(self.create_service(srv_cls, 'set_glide_path', self.on_set_path))
        self.get_logger().info(f'echoing {len(messages)} message types: {", ".join(messages)}; '
                               f'services: {", ".join(services)}')

    def on_set_path(self, request, response):
        response.success = msg_samples.all_finite(request.path)
        response.message = describe_path(request.path)
        return response


def main():
    rclpy.init(args=sys.argv)
    node = None
    try:
        node = MsgEcho()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            destroy_nodes([node])
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
