"""``controller``: LQR glide-path control of the glider (section IV of the paper).

Subscribes: ``estimate/state`` (or ``truth/state`` with ``feedback: truth``),
``control/glide_path`` (latched). Publishes: ``control/command``, one per feedback message
and stamped with it; ``control/glide_path`` for a path set through the ``set_glide_path``
service. An infeasible path is rejected and the previous one kept. A path with mode FLOAT
(on the topic or through the service) holds the glider at the surface. A path (or course)
from a topic takes effect from the first feedback stamped after it; one stamped more than
``validation.max_future`` ahead of the node's clock (the wall clock's stamp under
simulated time) is rejected, the previous one kept.

With ``heading.enabled`` (:mod:`glider_control.heading`) it also takes ``control/course``
(glider_msgs/Course) and ``estimate/navigation`` (glider_msgs/Navigation: heading, its
rate, the current estimate) and commands the rudder or roll-mass angle in the command.

The state is validated first (:mod:`glider_ros.validation`: frame, stamp window, physical
ranges; late-joiner history, stamped before the node's clock started, ignored). On a
state it cannot fly on (non-finite, out of range, a covariance with a negative
variance), or without a usable one for
``safety.stale_after`` of the node's clock, the controller holds the safe command
(:data:`glider_control.safety.SAFE_COMMAND`: no moving-mass force, pump stopped; floating
with the mass held, the hold stays), counts it and reports ERROR on ``diagnostics`` (1 Hz)
until the next good state.

Parameters: :data:`glider_control.config.CONTROLLER_SCHEMA` (``period``, ``enable_time``,
``feedback``, ``glide_path.*``, ``lqr.Q``, ``lqr.R``, ``lqr.integral``, ``transition.*``,
``validation.*``, ``safety.*``).
"""

import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from glider_msgs.msg import ActuatorCommand, Course, GlidePath, GliderState, Navigation
from glider_msgs.srv import SetGlidePath
from rclpy.clock import Clock, ClockType

from glider_control.config import ControllerConfig
from glider_control.safety import SAFE_COMMAND, CommandGuard
from glider_ros.conversions import (
    BadMessageError, command_to_msg, diagnostics_to_msg, glide_path_to_msg, msg_to_glide_path,
    msg_to_state, time_to_ns)
from glider_ros.node_tools import GliderNode, clock_wait, spin
from glider_ros.qos import DATA_QOS, LATCHED_QOS
from glider_ros.validation import NUMERIC_ERRORS, InputGuard, glide_path_equilibrium
from glider_ros.watch import (
    ERROR, OK, Health, PeerWatch, rejections_health, watch_health)

NODE_NAME = 'controller'
NS = 1_000_000_000


class ControllerNode(GliderNode):
    """LQR controller node; see the module docstring."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        self.config = cfg = ControllerConfig.from_parameters(
            self.parameters.declare_all(ControllerConfig.SCHEMA))
        self.take_config(cfg)
        self.core = cfg.build()
        self._log_path(self.core.eq)
        self._mode = None
        self._last = np.zeros(3)
        self.guard = InputGuard(cfg.limits)
        self.held = clock_wait(self)
        self.safety = CommandGuard(int(cfg.stale_after * NS))
        self._answered = None           # the stamp of the last state answered [ns]
        self.watch = PeerWatch(int(cfg.peer_timeout * NS))
        self.steer = cfg.build_heading()
        self._heading = (math.nan, 0.0)

        self.command_pub = self.create_publisher(ActuatorCommand, 'control/command', DATA_QOS)
        self.path_pub = self.create_publisher(GlidePath, 'control/glide_path', LATCHED_QOS)
        self.inputs.subscribe(GlidePath, 'control/glide_path', self.on_glide_path,
                              LATCHED_QOS)
        if self.steer is not None:
            self.inputs.subscribe(Course, 'control/course', self.on_course, DATA_QOS)
            self.inputs.subscribe(Navigation, 'estimate/navigation', self.on_navigation,
                                  DATA_QOS)
        topic = 'estimate/state' if cfg.feedback == 'estimate' else 'truth/state'
        self.inputs.subscribe(GliderState, topic, self.on_state, DATA_QOS)
        self.create_service(SetGlidePath, 'set_glide_path', self.on_set_path)
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.1, self.check_stale, clock=wall)
        self.create_timer(1.0, self.publish_diagnostics, clock=wall)
        self.get_logger().info(
            f'LQR for {cfg.vehicle.name}, period {cfg.period:g} s, feedback from {topic}, '
            f'enabled at {cfg.enable_time:g} s, '
            + (f'integral action (weights {cfg.integral[0]:g}, {cfg.integral[1]:g})'
               if cfg.integral else 'no integral action'))

    def apply_glide_path(self, xi, v, rp3):
        """Design for a new glide path; returns an error string, or '' on success."""
        try:
            glide_path_equilibrium(self.core.vehicle, xi, v, rp3, self.config.limits)
            eq = self.core.set_glide_path(xi, v, None if not math.isfinite(rp3) else rp3)
        except NUMERIC_ERRORS as exc:       # RejectedInput, GliderError, OverflowError, ...
            message = (f'glide path {math.degrees(xi):.2f} deg at {v:.3f} m/s rejected: '
                       f'{exc}; keeping the previous glide path')
            self.rejections.reject('glide path', message)
            return message
        self._log_path(eq)
        return ''

    def _apply_pending(self, xi, v, rp3):
        if xi is None:                          # FLOAT
            self.core.set_float()
        elif not self.apply_glide_path(xi, v, rp3) and self.steer is not None:
            self.steer.set_glide(xi, v)

    def _log_path(self, eq):
        self.get_logger().info(
            f'flying the {math.degrees(eq.xi):.2f} deg, {eq.speed:.3f} m/s glide '
            f'(theta {math.degrees(eq.theta):.2f} deg, m_b {eq.mb:.4f} kg, r_p1 '
            f'{eq.rp1 * 100:.3f} cm)')

    #: A glide path from control/glide_path waiting for its step: ``(stamp [ns], xi, v,
    #: rp3)``, ``xi`` None for FLOAT. It takes effect from the first feedback stamped after
    #: it: the mission's path for the depth sample of step t may reach the controller before
    #: or after the estimate of t, and before the estimate of t + 1, as the mission is in
    #: the lockstep (docs/lockstep.md).
    _pending_path = None
    #: A course from control/course waiting for its step: ``(stamp [ns], course or None)``.
    _pending_course = None

    def on_state(self, msg):
        self.watch.heard('state', time.monotonic_ns())
        t_ns = time_to_ns(msg.header.stamp)
        now = self._now()
        if self.rejections.refuse(self.held.keep(self.guard.window.check('state', t_ns, now),
                                                 self.on_state, msg)):
            return                      # a stamp to answer nothing with
        try:
            t_ns, s, P = msg_to_state(msg)
            bad = self.config.limits.state(msg.header.frame_id, s, P)
            if bad:
                raise BadMessageError(bad.message)
            pending = self._future('glide path', '_pending_path', max(now, t_ns))
            if pending is not None and t_ns > pending[0]:
                self._pending_path = None
                self._apply_pending(*pending[1:])
            course = self._future('course', '_pending_course', max(now, t_ns))
            if course is not None and t_ns > course[0]:
                self._pending_course = None
                self.steer.set_course(course[1])
            u, mode = self.core.command(t_ns, s)
            if not np.all(np.isfinite(u)):
                raise BadMessageError(f'the command for it is not finite: {u.tolist()}')
            if mode != self._mode:
                self._log_mode(mode, t_ns)
        except NUMERIC_ERRORS as exc:       # BadMessageError too
            self._hold(t_ns, f'{exc}')
            return
        self._answered = t_ns
        ended = self.safety.good(t_ns)
        if ended:
            self.get_logger().info(f'flying on the estimate again at {t_ns / NS:.3f} s '
                                   f'(after: {ended})')
        self._last = u
        turn = None
        if self.steer is not None:
            self.steer.active = mode in ('feedback', 'blend')
            out = self.steer.command(*self._heading)
            turn = (out.roll_angle, out.rudder)
        self.command_pub.publish(command_to_msg(u, t_ns, self.config.body_frame, turn,
                                                self.core.hold))

    def _future(self, what, name, now_ns):
        """The pending input held in attribute ``name``, or None: one stamped more than
        ``validation.max_future`` ahead of ``now_ns`` (the node's clock, or the state's
        stamp when that is later) would wait for a state stamped after it for ever (a path
        stamped with the wall clock under simulated time), and is rejected instead, the
        previous one kept."""
        pending = getattr(self, name)
        limit = self.config.limits.max_future_ns
        if pending is None or not limit or pending[0] <= now_ns + limit:
            return pending
        setattr(self, name, None)
        self.rejections.reject(what, f'{what} stamped {pending[0] / NS:.3f} s, more than '
                               f'{limit / NS:g} s (validation.max_future) ahead of the clock '
                               f'({now_ns / NS:.3f} s); keeping the previous {what}')
        return None

    def on_navigation(self, msg):
        values = (msg.heading, msg.heading_rate, msg.current_x, msg.current_y)
        if not all(math.isfinite(v) for v in values[2:]):
            self.rejections.reject('navigation', f'non-finite current {list(values[2:])}')
            return
        self._heading = (float(msg.heading), float(msg.heading_rate))
        self.steer.set_current((msg.current_x, msg.current_y), bool(msg.current_valid))

    def on_course(self, msg):
        course = float(msg.course) if msg.active else None
        if course is not None and not math.isfinite(course):
            self.rejections.reject('course', f'course must be finite (got {course})')
            return
        # As a glide path: from the first feedback stamped after it (the mission's course
        # for the navigation of step t comes before the estimate of t + 1).
        self._pending_course = (time_to_ns(msg.header.stamp), course)

    def _now(self):
        """The node's clock [ns] (simulated time under use_sim_time; 0 before /clock)."""
        return self.get_clock().now().nanoseconds

    def _hold(self, t_ns, reason):
        """Answer stamp ``t_ns`` with the safe command, counted and reported."""
        self.rejections.reject('state', f'{reason}; holding the safe command (u = 0)')
        if self.safety.hold(reason):
            self.publish_diagnostics()
        self._last = SAFE_COMMAND
        self._answered = t_ns
        self.core.skip(t_ns)
        self.command_pub.publish(self._safe_msg(t_ns))

    def _safe_msg(self, t_ns):
        """The safe command at ``t_ns``: no moving-mass force, pump stopped; while floating
        with the mass held (``ControllerCore.hold`` of the last good command), the hold
        stays: the servo keeps the battery where it is, rather than letting it slide."""
        return command_to_msg(SAFE_COMMAND, t_ns, self.config.body_frame,
                              hold=self.core.hold)

    def check_stale(self):
        """Timer: the safe command while the last good estimate is stale (the node's clock
        runs on without estimates: realtime pacing with a dead observer). Not while states
        come and are answered, each refused one with the safe command: in lockstep the
        timer's commands, stamped with the clock, answered steps beside them (a race with
        the answer to the step's state) and made the run's record differ from run to run."""
        now = self._now()
        if self._answered is not None and now - self._answered <= self.safety.stale_after_ns:
            return
        reason = self.safety.stale(now)
        if reason is None:
            return
        if self.safety.hold(reason):
            self.rejections.reject('stale state', f'{reason}; holding the safe command '
                                                  '(u = 0)')
            self.publish_diagnostics()
        self._last = SAFE_COMMAND
        self.core.skip(now)
        self.command_pub.publish(self._safe_msg(now))

    def publish_diagnostics(self):
        """Health on ``diagnostics``: ERROR while the safe command is held or with a silent
        estimate, WARN with rejected inputs, else OK."""
        health = Health(values={'mode': self._mode or 'off', 'safe_holds': self.safety.holds})
        if self.safety.holding:
            health.raise_to(ERROR, f'holding the safe command: {self.safety.holding}')
        watch_health(health, self.watch, time.monotonic_ns(), {'state': 'observer'})
        rejections_health(health, self.rejections)
        self.diag_pub.publish(diagnostics_to_msg(
            f'{self.get_fully_qualified_name()}: control', 'glider_control', health.level,
            health.message if health.level > OK else 'running', health.values, self._now()))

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
        if msg.mode == GlidePath.FLOAT:
            self._pending_path = (time_to_ns(msg.header.stamp), None, 0.0, 0.0)
            return
        try:
            xi, v, rp3 = msg_to_glide_path(msg)
        except BadMessageError as exc:
            self.rejections.reject('glide path', str(exc))
            return
        self._pending_path = (time_to_ns(msg.header.stamp), xi, v, rp3)

    def on_set_path(self, request, response):
        if request.path.mode == GlidePath.FLOAT:     # as on the topic: xi_d, v_d ignored
            self.core.set_float()
            msg = glide_path_to_msg(0.0, 0.0, self.core.eq.rp3, frame_id='')
            msg.mode = GlidePath.FLOAT
            self.path_pub.publish(msg)
            self.get_logger().info('floating at the surface (set_glide_path FLOAT)')
            response.success, response.message = True, 'floating at the surface'
            return response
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
