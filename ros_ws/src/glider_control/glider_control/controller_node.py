"""``controller``: LQR glide-path control of the glider (section IV of the paper).

Subscribes: ``estimate/state`` (or ``truth/state`` with ``feedback: truth``),
``control/glide_path`` (latched). Publishes: ``control/command``, one per feedback message
and stamped with it; ``control/glide_path`` for a path set through the ``set_glide_path``
service. An infeasible path is rejected and the previous one kept.

Parameters: :data:`glider_control.config.CONTROLLER_SCHEMA` (``period``, ``enable_time``,
``feedback``, ``glide_path.*``, ``lqr.Q``, ``lqr.R``, ``lqr.integral``, ``transition.*``).
"""

import math
import sys

import numpy as np
from glider_msgs.msg import ActuatorCommand, GlidePath, GliderState
from glider_msgs.srv import SetGlidePath

from glider_control.config import ControllerConfig
from glider_dynamics import GliderError
from glider_ros.conversions import (
    BadMessageError, command_to_msg, glide_path_to_msg, msg_to_glide_path, msg_to_state,
    time_to_ns)
from glider_ros.node_tools import GliderNode, spin
from glider_ros.qos import DATA_QOS, LATCHED_QOS

NODE_NAME = 'controller'


class ControllerNode(GliderNode):
    """LQR controller node; see the module docstring."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        self.config = cfg = ControllerConfig.from_parameters(
            self.parameters.declare_all(ControllerConfig.SCHEMA))
        for problem in cfg.problems:
            self.rejections.reject('parameter', problem)
        self.core = cfg.build()
        self._log_path(self.core.eq)
        self._mode = None
        self._last = np.zeros(3)

        self.command_pub = self.create_publisher(ActuatorCommand, 'control/command', DATA_QOS)
        self.path_pub = self.create_publisher(GlidePath, 'control/glide_path', LATCHED_QOS)
        self.create_subscription(GlidePath, 'control/glide_path', self.on_glide_path,
                                 LATCHED_QOS)
        topic = 'estimate/state' if cfg.feedback == 'estimate' else 'truth/state'
        self.create_subscription(GliderState, topic, self.on_state, DATA_QOS)
        self.create_service(SetGlidePath, 'set_glide_path', self.on_set_path)
        self.get_logger().info(
            f'LQR for {cfg.vehicle.name}, period {cfg.period:g} s, feedback from {topic}, '
            f'enabled at {cfg.enable_time:g} s, '
            + (f'integral action (weights {cfg.integral[0]:g}, {cfg.integral[1]:g})'
               if cfg.integral else 'no integral action'))

    def apply_glide_path(self, xi, v, rp3):
        """Design for a new glide path; returns an error string, or '' on success."""
        try:
            eq = self.core.set_glide_path(xi, v, None if not math.isfinite(rp3) else rp3)
        except GliderError as exc:
            message = (f'glide path {math.degrees(xi):.2f} deg at {v:.3f} m/s rejected: '
                       f'{exc}; keeping the previous glide path')
            self.rejections.reject('glide path', message)
            return message
        self._log_path(eq)
        return ''

    def _log_path(self, eq):
        self.get_logger().info(
            f'flying the {math.degrees(eq.xi):.2f} deg, {eq.speed:.3f} m/s glide '
            f'(theta {math.degrees(eq.theta):.2f} deg, m_b {eq.mb:.4f} kg, r_p1 '
            f'{eq.rp1 * 100:.3f} cm)')

    #: A glide path from control/glide_path waiting for its step: ``(stamp [ns], xi, v,
    #: rp3)``. It takes effect from the first feedback stamped after it, whichever of the
    #: two arrives first: the mission's path for the depth sample of step t and the
    #: observer's estimate of t race to the controller, the step after is deterministic.
    _pending_path = None

    def on_state(self, msg):
        try:
            t_ns, s, _ = msg_to_state(msg)
            pending = self._pending_path
            if pending is not None and t_ns > pending[0]:
                self._pending_path = None
                self.apply_glide_path(*pending[1:])
            u, mode = self.core.command(t_ns, s)
            if mode != self._mode:
                self._log_mode(mode, t_ns)
        except (BadMessageError, ValueError) as exc:
            self.rejections.reject('state', f'{exc}; holding the last command')
            t_ns = time_to_ns(msg.header.stamp)
            u = self._last
        self._last = u
        self.command_pub.publish(command_to_msg(u, t_ns, self.config.body_frame))

    def _log_mode(self, mode, t_ns):
        self._mode = mode
        t = t_ns / 1e9
        tr = self.core.transition
        if mode == 'transition':
            self.get_logger().info(
                f'transition to the {math.degrees(self.core.eq.xi):.1f} deg glide from '
                f't = {t:.1f} s: ballast to {self.core.eq.mb:.4f} kg in {tr.duration:.1f} s')
        elif mode == 'blend':
            self.get_logger().info(f'blending to the LQR from t = {t:.1f} s')
        else:
            self.get_logger().info(f'{mode} from t = {t:.1f} s')

    def on_glide_path(self, msg):
        try:
            xi, v, rp3 = msg_to_glide_path(msg)
        except BadMessageError as exc:
            self.rejections.reject('glide path', str(exc))
            return
        self._pending_path = (time_to_ns(msg.header.stamp), xi, v, rp3)

    def on_set_path(self, request, response):
        try:
            xi, v, rp3 = msg_to_glide_path(request.path)
        except BadMessageError as exc:
            self.rejections.reject('glide path', str(exc))
            response.success, response.message = False, str(exc)
            return response
        error = self.apply_glide_path(xi, v, rp3)
        response.success, response.message = not error, error or 'glide path set'
        if not error:
            self.path_pub.publish(glide_path_to_msg(xi, v, rp3, frame_id=''))
        return response


def main(args=None):
    """Entry point of ``ros2 run glider_control controller``."""
    return spin(ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
