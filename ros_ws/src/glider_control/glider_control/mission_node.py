"""``mission``: flies a yo (sawtooth) plan by publishing control/glide_path leg by leg.

Subscribes: ``sensors/depth`` (validated: :mod:`glider_ros.validation`). Publishes:
``control/glide_path`` (latched) when the measured depth ends a leg; after the last yo it
climbs on to ``surface_depth`` and ends, which ends a launched run. A bad plan is rejected
with one log line at start-up: the node then stays up without flying anything.

A waypoint plan (:mod:`glider_control.waypoints`) also takes ``estimate/navigation`` and
publishes ``control/course`` (glider_msgs/Course) and ``mission/progress``
(glider_msgs/MissionProgress) at each navigation estimate; at the surface it floats (a FLOAT
glide path). A yo plan floats the glider when it ends.

In the lockstep (the simulator's ``lockstep.mission_answers``) it answers each depth sample
and each navigation estimate on ``lockstep/mission`` (glider_msgs/StepMeasurements stamped
with the input, ``header.frame_id`` ``depth`` or ``navigation``, ``measurements`` 1) once
its glide path (delivered) or course for it is published, so
that the step after it carries them, whatever the timing of the processes; when it ends,
or has no plan to fly, it says it left the lockstep (``measurements`` 0).

Parameters: :data:`glider_control.config.MISSION_SCHEMA` (``plan_file``, or ``plan.*``; see
:mod:`glider_control.mission`).
"""

import math
import sys

import rclpy

from glider_msgs.msg import (
    Course, Depth, GlidePath, MissionProgress, Navigation, StepMeasurements)

from glider_control.config import MissionConfig
from glider_ros.conversions import (
    glide_path_to_msg, msg_to_measurement, ns_to_time, time_to_ns)
from glider_ros.node_tools import GliderNode, clock_wait, spin
from glider_ros.qos import DATA_QOS, LATCHED_QOS
from glider_ros.validation import InputGuard

NODE_NAME = 'mission'


class MissionNode(GliderNode):
    """Yo mission node; see the module docstring."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        self.config = cfg = MissionConfig.from_parameters(
            self.parameters.declare_all(MissionConfig.SCHEMA))
        self.take_config(cfg)
        self.path_pub = self.create_publisher(GlidePath, 'control/glide_path', LATCHED_QOS)
        self.answer_pub = self.create_publisher(StepMeasurements, 'lockstep/mission', DATA_QOS)
        self._path_sent = False
        self.core = None
        if cfg.plan is None:
            self.rejections.reject('plan', f'{cfg.plan_error}; not flying')
            self.leave_lockstep(0)
            return
        self.core = cfg.build()
        self.rp3 = cfg.rp3
        # (history within the window taken: run outside the lockstep, its inputs may lag)
        self.guard = InputGuard(cfg.limits, all_history=False)
        self.held = clock_wait(self)
        self.inputs.subscribe(Depth, 'sensors/depth', self.on_depth, DATA_QOS)
        if cfg.waypoints:
            self.course_pub = self.create_publisher(Course, 'control/course', DATA_QOS)
            self.progress_pub = self.create_publisher(MissionProgress, 'mission/progress',
                                                      DATA_QOS)
            self.inputs.subscribe(Navigation, 'estimate/navigation', self.on_navigation,
                                  DATA_QOS)
            self._events = 0
        self.publish_leg(self.core.start(), 0, None)

    def answer(self, t_ns, kind, measurements=1):
        """Answer the input of ``kind`` (``depth``, ``navigation``) stamped ``t_ns`` on
        lockstep/mission. A glide path published for it is delivered first: the controller
        takes it with the estimate after the step this answer completes (one lost sample and
        its resend would arrive after that estimate)."""
        if self._path_sent:
            self._path_sent = False
            self.path_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))
        msg = StepMeasurements(measurements=measurements)
        msg.header.stamp, msg.header.frame_id = ns_to_time(t_ns), kind
        self.answer_pub.publish(msg)

    def leave_lockstep(self, t_ns):
        """Tell the simulator not to wait for this mission any more."""
        self.answer(t_ns, '', 0)
        self.answer_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))

    def publish_leg(self, leg, t_ns, depth):
        name, yo, xi, speed, _ = leg
        where = '' if depth is None else f' at {depth:.2f} m, t = {t_ns / 1e9:.1f} s'
        if name in ('done', 'float'):   # float at the surface
            msg = glide_path_to_msg(0.0, 0.0, self.rp3, t_ns)
            msg.mode = GlidePath.FLOAT
            self.path_pub.publish(msg)
            self._path_sent = True
        if name == 'done':
            self.get_logger().info(f'mission complete: {yo} yos{where}')
            # The FLOAT path is latched: let the controller have it before the process ends.
            self.path_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))
            self.leave_lockstep(t_ns)
            self.end_run(0)
            return
        if name == 'float':
            self.get_logger().info(f'yo {yo}: float at the surface{where}')
            return
        self.get_logger().info(f'yo {yo}: {name} at {math.degrees(xi):.1f} deg, '
                               f'{speed:.2f} m/s{where}')
        if name != 'surface':           # the surface leg goes on at the climb angle
            self.path_pub.publish(glide_path_to_msg(xi, speed, self.rp3, t_ns))
            self._path_sent = True

    def on_navigation(self, msg):
        """Take a navigation estimate within the stamp window (as a depth sample: older than
        the window, history, it is ignored; before the clock runs it is held) and answer it,
        unless it is stamped before the node started (a restarted mission's history)."""
        t_ns = time_to_ns(msg.header.stamp)
        if self.rejections.refuse(self.held.keep(self.guard.window.check(
                'navigation', t_ns, self.get_clock().now().nanoseconds),
                self.on_navigation, msg)):
            return                      # outside the window: no step's (or held)
        try:
            self._navigate(t_ns, msg)
        finally:
            if self.exit_code is None and not self.guard.window.before_start(t_ns):
                self.answer(t_ns, 'navigation')

    def _navigate(self, t_ns, msg):
        values = (msg.x, msg.y, msg.current_x, msg.current_y)
        if not all(math.isfinite(v) for v in values):
            self.rejections.reject('navigation', f'non-finite navigation {list(values)}')
            return
        variances = (msg.variance_x, msg.variance_y)
        if not all(v >= 0.0 for v in variances):    # NaN too (infinite: no position known)
            self.rejections.reject('navigation', f'navigation position variances '
                                   f'{list(variances)} must be >= 0')
            return
        core = self.core
        leg = core.navigate(t_ns, msg.x, msg.y, msg.fixes, (msg.current_x, msg.current_y),
                            msg.current_valid, max(msg.variance_x, msg.variance_y))
        for t, text in core.events[self._events:]:
            self.get_logger().info(f'{text} (t = {t:.1f} s)')
            if text.startswith(('cannot make way', 'cannot reach')):
                self.rejections.reject('cannot make way', text)
        self._events = len(core.events)
        if leg is not None:
            self.publish_leg(leg, t_ns, msg.z)
        course = Course(course=core.course if core.course is not None else 0.0,
                        active=core.course is not None)
        course.header.stamp, course.header.frame_id = ns_to_time(t_ns), 'map_ned'
        self.course_pub.publish(course)
        p = core.progress
        if p is not None:
            out = MissionProgress(leg=p.leg, waypoint=p.waypoint, phase=p.phase,
                                  distance_to_go=p.distance_to_go, bearing=p.bearing,
                                  cross_track=p.cross_track, speed_made_good=p.speed_made_good,
                                  eta=p.eta)
            out.header.stamp, out.header.frame_id = course.header.stamp, 'map_ned'
            self.progress_pub.publish(out)

    def on_depth(self, msg):
        history = False
        try:
            history = self._depth(msg)
        finally:
            if self.exit_code is None and not history:
                self.answer(time_to_ns(msg.header.stamp), 'depth')

    def _depth(self, msg):
        """Take a depth sample; True when it is not answered: ignored as history (the
        simulator asks its current step again after a stall), a repeat or a second sample
        of its stamp (answered when the first came), a stamp outside the window (the
        simulator takes answers to its step's stamp only), or stamped before the node
        started (a restarted mission takes its last 5 s of history: the simulator waits for
        the present step only, and the one sample the old mission answered would come back
        as an extra answer)."""
        t_ns, values, variances = msg_to_measurement('depth', msg, check=False)   # the guard's
        bad = self.held.keep(self.guard.measurement(
            'depth', ('z',), msg.header.frame_id, t_ns, values, variances,
            self.get_clock().now().nanoseconds), self.on_depth, msg)
        before_start = self.guard.window.before_start(t_ns)
        if self.rejections.refuse(bad):
            # answered only as the first sample of its stamp
            return before_start or not bad.arrived
        leg = self.core.update(float(values[0]))
        if leg is not None:
            self.publish_leg(leg, t_ns, float(values[0]))
        return before_start


def main(args=None):
    """Entry point of ``ros2 run glider_control mission``."""
    return spin(MissionNode, args)


if __name__ == '__main__':
    sys.exit(main())
