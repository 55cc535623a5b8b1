"""``mission``: flies a yo (sawtooth) plan by publishing control/glide_path leg by leg.

Subscribes: ``sensors/depth`` (validated: :mod:`glider_ros.validation`). Publishes:
``control/glide_path`` (latched) when the measured depth ends a leg; after the last yo it
climbs on to ``surface_depth`` and ends, which ends a launched run. A bad plan is rejected
with one log line at start-up: the node then stays up without flying anything.

Parameters: :data:`glider_control.config.MISSION_SCHEMA` (``plan_file``, or ``plan.*``; see
:mod:`glider_control.mission`).
"""

import math
import sys

from glider_msgs.msg import Depth, GlidePath

from glider_control.config import MissionConfig
from glider_ros.conversions import BadMessageError, glide_path_to_msg, msg_to_measurement
from glider_ros.node_tools import GliderNode, spin
from glider_ros.qos import DATA_QOS, LATCHED_QOS
from glider_ros.validation import InputGuard

NODE_NAME = 'mission'


class MissionNode(GliderNode):
    """Yo mission node; see the module docstring."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        self.config = cfg = MissionConfig.from_parameters(
            self.parameters.declare_all(MissionConfig.SCHEMA))
        for problem in cfg.problems:
            self.rejections.reject('parameter', problem)
        self.path_pub = self.create_publisher(GlidePath, 'control/glide_path', LATCHED_QOS)
        self.core = None
        if cfg.plan is None:
            self.rejections.reject('plan', f'{cfg.plan_error}; not flying')
            return
        self.core = cfg.build()
        self.rp3 = cfg.rp3
        self.guard = InputGuard(cfg.limits, all_history=False)   # outside the loop
        self.inputs.subscribe(Depth, 'sensors/depth', self.on_depth, DATA_QOS)
        self.publish_leg(self.core.start(), 0, None)

    def publish_leg(self, leg, t_ns, depth):
        name, yo, xi, speed, _ = leg
        where = '' if depth is None else f' at {depth:.2f} m, t = {t_ns / 1e9:.1f} s'
        if name == 'done':
            self.get_logger().info(f'mission complete: {yo} yos{where}')
            self.end_run(0)
            return
        self.get_logger().info(f'yo {yo}: {name} at {math.degrees(xi):.1f} deg, '
                               f'{speed:.2f} m/s{where}')
        if name != 'surface':           # the surface leg goes on at the climb angle
            self.path_pub.publish(glide_path_to_msg(xi, speed, self.rp3, t_ns))

    def on_depth(self, msg):
        try:
            t_ns, values, variances = msg_to_measurement('depth', msg)
        except BadMessageError as exc:
            self.rejections.reject('depth', str(exc))
            return
        if self.rejections.refuse(self.guard.measurement(
                'depth', ('z',), msg.header.frame_id, t_ns, values, variances,
                self.get_clock().now().nanoseconds)):
            return
        leg = self.core.update(float(values[0]))
        if leg is not None:
            self.publish_leg(leg, t_ns, float(values[0]))


def main(args=None):
    """Entry point of ``ros2 run glider_control mission``."""
    return spin(MissionNode, args)


if __name__ == '__main__':
    sys.exit(main())
