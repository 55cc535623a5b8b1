"""``controller``: LQR glide-path control of the glider (section IV of the paper).

Answers every feedback message (estimate/state by default, truth/state as an option) with
one control/command stamped with the feedback's stamp: ``u = -K (x - x_d)``, saturated to
the vehicle limits, zero before ``enable_time``; with ``lqr.integral`` weights, plus the
integral action on the speed and r_p3 errors (see :mod:`glider_control.core`). The glide
path comes from the parameters, then from control/glide_path (latched; any node may
publish it) or the ``set_glide_path`` service, which also republishes it. An infeasible
path is rejected and the previous one kept.
"""

import math
import sys

import numpy as np
from glider_msgs.msg import ActuatorCommand, GlidePath, GliderState
from glider_msgs.srv import SetGlidePath

from glider_control.core import ControllerCore
from glider_dynamics import PAPER_Q, PAPER_R, GliderError, load_vehicle
from glider_ros.conversions import (
    BadMessageError, command_to_msg, glide_path_to_msg, msg_to_glide_path, msg_to_state)
from glider_ros.node_tools import GliderNode, non_negative, one_of, positive, spin
from glider_ros.qos import DATA_QOS, LATCHED_QOS

NODE_NAME = 'controller'


def _weights(n):
    def check(value):
        if len(value) != n or not all(math.isfinite(v) and v >= 0.0 for v in value):
            return f'must be {n} finite numbers >= 0'
        return None
    return check


class ControllerNode(GliderNode):
    """LQR controller node; see the module docstring."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        p = self.parameters.declare
        vehicle_file = p('vehicle_file', '', 'assumed vehicle YAML (empty: ROGUE)')
        period = p('period', 0.1, 'control period of the discrete LQR design [s]', positive)
        enable_time = p('enable_time', 0.0, 'commands are zero before this time [s]',
                        non_negative)
        feedback = p('feedback', 'estimate', 'estimate or truth', one_of('estimate', 'truth'))
        angle = p('glide_path.angle', -30.0, 'initial glide path angle [deg]')
        speed = p('glide_path.speed', 0.3, 'initial glide path speed [m/s]', positive)
        rp3 = p('glide_path.rp3', math.nan, 'initial glide path r_p3 [m] (NaN: nominal)')
        q = p('lqr.Q', np.diag(PAPER_Q).tolist(), 'diagonal of Q for (zp, theta, omega2, '
              'v1, v3, rp1, rp3, pp1, pp3, mb)', _weights(10))
        r = p('lqr.R', np.diag(PAPER_R).tolist(), 'diagonal of R for (u1, u3, u4)',
              _weights(3))
        integral = p('lqr.integral', [0.0, 0.0], 'weights of the integrals of the speed '
                     'error and the r_p3 error (both > 0: integral action; both 0: none, the '
                     "paper's LQR)", _weights(2))
        feedforward = p('transition.feedforward', True,
                        'fly glide changes across dive/climb as feedforward transitions')
        threshold = p('transition.threshold', 15.0,
                      'glide-angle change [deg] above which a change is a transition',
                      non_negative)
        fraction = p('transition.rate_fraction', 0.8,
                     'fraction of the pump limit a transition uses', positive)
        blend = p('transition.blend', 10.0, 'feedforward-to-LQR blend time [s]', non_negative)
        self.frame = p('body_frame', 'base_link_frd', 'body frame id of the command')
        if min(r) <= 0.0:
            self.rejections.reject('parameter', 'lqr.R must be > 0; using the paper\'s R')
            r = np.diag(PAPER_R).tolist()

        try:
            vehicle = load_vehicle(vehicle_file)
        except GliderError as exc:
            self.rejections.reject('parameter', f'vehicle_file: {exc}; assuming ROGUE')
            vehicle = load_vehicle(None)
        if min(integral) == 0.0 < max(integral):
            self.rejections.reject('parameter', 'lqr.integral needs both weights > 0 (or '
                                                'both 0); flying without integral action')
            integral = [0.0, 0.0]
        if fraction > 1.0:
            self.rejections.reject('parameter', 'transition.rate_fraction must be <= 1; '
                                                'using 0.8')
            fraction = 0.8
        self.core = ControllerCore(vehicle, period, np.diag(q), np.diag(r), enable_time,
                                   feedforward, math.radians(threshold), fraction, blend,
                                   integral if min(integral) > 0.0 else None)
        self._mode = None
        if self.apply_glide_path(math.radians(angle), speed, rp3):
            self.apply_glide_path(-math.pi / 6, 0.3, math.nan)
        self._last = np.zeros(3)

        self.command_pub = self.create_publisher(ActuatorCommand, 'control/command', DATA_QOS)
        self.path_pub = self.create_publisher(GlidePath, 'control/glide_path', LATCHED_QOS)
        topic = 'estimate/state' if feedback == 'estimate' else 'truth/state'
        self.state_sub = self.create_subscription(GliderState, topic, self.on_state, DATA_QOS)
        self.path_sub = self.create_subscription(
            GlidePath, 'control/glide_path', self.on_glide_path, LATCHED_QOS)
        self.service = self.create_service(SetGlidePath, 'set_glide_path', self.on_set_path)
        self.get_logger().info(
            f'LQR for {vehicle.name}, period {period:g} s, feedback from {topic}, enabled at '
            f'{enable_time:g} s, '
            + (f'integral action (weights {integral[0]:g}, {integral[1]:g})'
               if min(integral) > 0.0 else 'no integral action'))

    def apply_glide_path(self, xi, v, rp3):
        """Design for a new glide path; returns an error string, or '' on success."""
        try:
            eq = self.core.set_glide_path(xi, v, None if not math.isfinite(rp3) else rp3)
        except GliderError as exc:
            message = (f'glide path {math.degrees(xi):.2f} deg at {v:.3f} m/s rejected: '
                       f'{exc}; keeping the previous glide path')
            self.rejections.reject('glide path', message)
            return message
        self.get_logger().info(
            f'flying the {math.degrees(eq.xi):.2f} deg, {eq.speed:.3f} m/s glide '
            f'(theta {math.degrees(eq.theta):.2f} deg, m_b {eq.mb:.4f} kg, r_p1 '
            f'{eq.rp1 * 100:.3f} cm)')
        return ''

    def on_state(self, msg):
        try:
            t_ns, s, _ = msg_to_state(msg)
            u, mode = self.core.command(t_ns, s)
            if mode != self._mode:
                self._log_mode(mode, t_ns)
        except (BadMessageError, ValueError) as exc:
            self.rejections.reject('state', f'{exc}; holding the last command')
            t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            u = self._last
        self._last = u
        self.command_pub.publish(command_to_msg(u, t_ns, self.frame))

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
        self.apply_glide_path(xi, v, rp3)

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
