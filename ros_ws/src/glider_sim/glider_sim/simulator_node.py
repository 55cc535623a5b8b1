"""``simulator``: the glider plant over ROS 2 topics.

Publishes: ``/clock``, ``sensors/{pitch,moving_mass,ballast,depth}`` (each at its rate, with
Gaussian noise), ``sensors/position_fix`` (near the surface), ``lockstep/step`` (the number
of sensor messages of a step), ``truth/state``, ``diagnostics`` (saturation counts, stalls,
rejected inputs, control latency; 1 Hz). Subscribes: ``control/command``.

With ``model: 3d`` (:class:`glider_sim.core3d.SimulatorCore3D`) also ``sensors/heading``
(glider_msgs/Heading) and ``sensors/roll`` (glider_msgs/Roll), ``truth/pose``
(geometry_msgs/PoseStamped, map_ned) and ``truth/transform`` (geometry_msgs/TransformStamped
map_ned -> base_link_frd: tf2_msgs has no PyPI wheel, so there is no /tf); the position fixes
carry y; the command's ``roll_angle`` and ``rudder`` turn the vehicle; ``truth/state`` is the
vertical-plane view of the glide (x the distance through the water along the heading).

Pacing ``lockstep`` (default) steps once the step's command has arrived, and with
``lockstep.mission_answers`` the mission's answers on ``lockstep/mission`` too
(:class:`glider_sim.lockstep.StepBarrier`); after a stall (``lockstep.stall_action: wait``)
it asks again: the step's /clock, sensor messages and ``lockstep/step`` are published once
more, so that a restarted observer or controller rejoins the run. ``realtime`` steps on a
wall timer with the latest command, and reports a controller silent for
``diagnostics.peer_timeout`` as ERROR on diagnostics. A command in another frame than
``body_frame``, or stamped beyond ``validation.max_future`` ahead of the step, or beyond
``command_reject_factor`` times the limits (a mass hold: times the travel), is rejected; a
mass hold beyond the travel is held at its end.
A run with a ``duration`` ends with one ``finished: {json}`` line on stdout.

Parameters: :data:`glider_sim.config.SCHEMA` (``pacing``, ``duration``, ``seed``,
``initial.*``, ``sensors.*``, ``actuator.*``, ``disturbance.current``, ``mismatch.*``,
``lockstep.*``, ...).
"""

import json
import math
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TransformStamped
from glider_msgs.msg import ActuatorCommand, GliderState, PositionFix, StepMeasurements
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg

from glider_ros.conversions import (
    SENSOR_MESSAGES, BadMessageError, measurement_to_msg, msg_to_command, msg_to_hold,
    msg_to_turn, ns_to_time, state_to_msg, time_to_ns)
from glider_ros.node_tools import GliderNode, spin
from glider_ros.qos import CLOCK_QOS, DATA_QOS
from glider_ros.validation import PLANAR_SENSORS, Rejection, absurd_command
from glider_ros.watch import PeerWatch
from glider_sim.config import SimulatorConfig
from glider_sim.core import NS, ControlLatency, PlantDivergedError
from glider_sim.lockstep import (
    COMMAND, COMPLETE, EXTRA, IGNORED, MISSION_KINDS, StepBarrier, expected_answers)

NODE_NAME = 'simulator'
#: Steps after the graph is ready before the control latency is measured.
LATENCY_WARMUP = 10
#: Wall time after the graph is ready before it is measured in realtime pacing [s].
LATENCY_WARMUP_WALL = 2.0
#: Lockstep steps that ask for nothing (no sensor due with estimate feedback) integrated in
#: one callback: then the poll timer goes on with them, and the executor serves the rest
#: (a stop, the diagnostics) in between.
FREE_STEPS = 1000


class SimulatorNode(GliderNode):
    """The simulated glider; see the module docstring for topics and pacing."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        self.config = cfg = SimulatorConfig.from_parameters(
            self.parameters.declare_all(SimulatorConfig.SCHEMA))
        self.take_config(cfg)
        self.core = cfg.build()
        self.pacing, self.feedback = cfg.pacing, cfg.feedback
        self.barrier = StepBarrier(int(cfg.stall_timeout * NS), int(cfg.clock_again * NS))
        self.latency = ControlLatency()
        self.watch = PeerWatch(int(cfg.peer_timeout * NS))
        self._asked = []                # the messages of the step waiting for its answer
        self._clock_msg = None          # the /clock of the current step
        self.reasks = 0
        self.clock_resent = 0           # a waiting step's /clock sent again (bags hold them)

        self.three_d = cfg.model == '3d'
        self.sensor_pubs = {name: self.create_publisher(cls, f'sensors/{name}', DATA_QOS)
                            for name, (cls, _, _) in SENSOR_MESSAGES.items()
                            if name in PLANAR_SENSORS or name in self.core.sensors}
        self.fix_pub = self.create_publisher(PositionFix, 'sensors/position_fix', DATA_QOS)
        self.step_pub = self.create_publisher(StepMeasurements, 'lockstep/step', DATA_QOS)
        self.truth_pub = self.create_publisher(GliderState, 'truth/state', DATA_QOS)
        if self.three_d:
            self.pose_pub = self.create_publisher(PoseStamped, 'truth/pose', DATA_QOS)
            self.tf_pub = self.create_publisher(TransformStamped, 'truth/transform', DATA_QOS)
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', CLOCK_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        self.command_sub = self.inputs.subscribe(
            ActuatorCommand, 'control/command', self.on_command, DATA_QOS)
        if cfg.mission_answers != 'none' and self.pacing == 'lockstep':
            self.inputs.subscribe(StepMeasurements, 'lockstep/mission', self.on_mission_answer,
                                  DATA_QOS)

        self._started = False
        self._step_on = False           # lockstep: finish_step stopped after FREE_STEPS
        self._said_no_mission = False
        self._t_start = None
        self._t_end = None              # realtime: the wall time the last step was taken
        self._drain_until = None        # realtime: waiting for the last answers until then
        # Latency is measured from LATENCY_WARMUP steps after the graph is ready, in realtime
        # pacing from LATENCY_WARMUP_WALL seconds after (it starts at once, and the peers
        # first catch up with what was sent before they were there).
        self._latency_from = None
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        if self.pacing == 'lockstep':
            self.create_timer(0.01, self.on_poll, clock=wall)
        else:
            period = self.core.step_ns / NS / cfg.realtime_factor
            self.create_timer(period, self.on_realtime_tick, clock=wall)
        self.create_timer(1.0, self.publish_diagnostics, clock=wall)
        if cfg.mismatch:
            self.get_logger().warn('true vehicle differs from its file: ' + ', '.join(
                f'{k} x{v:g}' for k, v in cfg.mismatch))
        self.get_logger().info(
            f'simulating {cfg.true_vehicle.name}{" in 3-D" if self.three_d else ""} from a '
            f'{math.degrees(cfg.initial_glide_angle):.1f} deg glide, {self.pacing} pacing, '
            f'step {self.core.step_ns / NS:g} s, feedback {self.feedback}, sensors '
            + ', '.join(f'{n} {NS / (per * self.core.step_ns):g} Hz'
                        for n, (per, _, _) in self.core.sensors.items() if per))

    @property
    def stalls(self):
        """Stalls reported so far."""
        return self.barrier.stalls

    # -- lockstep -----------------------------------------------------------------------------
    def graph_ready(self):
        """True once every topic of the step has its peers."""
        due = [n for n, (per, _, _) in self.core.sensors.items() if per]
        if self.feedback == 'estimate':
            if any(self.sensor_pubs[n].get_subscription_count() == 0 for n in due):
                return False
        elif self.truth_pub.get_subscription_count() == 0:
            return False
        if self.command_sub.subscription.get_publisher_count() == 0:
            return False
        if self.config.mission_answers != 'none' and self.count_publishers(
                'lockstep/mission') == 0:
            if not self._said_no_mission:
                self._said_no_mission = True
                self.get_logger().info(
                    'waiting for a mission on lockstep/mission (lockstep.mission_answers: '
                    f'{self.config.mission_answers})')
            return False
        return all(self.count_publishers(t) > 0 and self.count_subscribers(t) > 0
                   for t in self.config.ready_topics)

    def on_poll(self):
        if self._step_on:                       # the steps that ask for nothing go on
            self._step_on = False
            self.finish_step()
            return
        if not self._started:
            if self.graph_ready():
                self._started = True
                self._t_start = time.monotonic()
                self._latency_from = self.core.k + LATENCY_WARMUP
                self.get_logger().info('graph ready: lockstep starts')
                self.publish_step()
            return
        now = time.monotonic_ns()
        if self.barrier.clock_again(now):
            self.clock_resent += 1
            self.clock_pub.publish(self._clock_msg)
        stall = self.barrier.poll(now)
        if stall is None:
            return
        action = self.config.stall_action
        again = action == 'wait' and bool(self._asked)
        who = ' and '.join(f'the {kind}' for kind in (
            'controller' if COMMAND in stall.missing else None,
            'mission' if set(MISSION_KINDS) & set(stall.missing) else None) if kind)
        self.get_logger().error(
            f'lockstep stalled at t = {stall.t_ns / NS:.3f} s: {stall.answers} of '
            f'{stall.expected} answers received after {stall.waited_ns / NS:.1f} s '
            f'(is {who or "the controller"} running?); action: {action}'
            + ('; the step is asked again' if again else ''))
        self.publish_diagnostics()
        if again:
            self.reasks += 1
            self.barrier.reask()
            for pub, msg in self._asked:
                pub.publish(msg)
        if action == 'hold':
            self.finish_step()
        elif action == 'shutdown':
            self.end_run(3)

    def publish_step(self, final=False):
        """Publish /clock, the sensors due and the truth at the current time; unless
        ``final``, wait for the answers (lockstep), or step on at once when none is asked."""
        if self._publish(final):
            self.finish_step()

    def _publish(self, final):
        """:meth:`publish_step`'s publications; True when the lockstep steps on at once
        (nothing asked: no sensor due with estimate feedback)."""
        core, cfg = self.core, self.config
        t_ns = core.t_ns
        clock = self._clock_msg = ClockMsg(clock=ns_to_time(t_ns))
        self.clock_pub.publish(clock)
        asked = [(self.clock_pub, clock)]
        due = core.sensors_due()
        by_estimate = self.feedback == 'estimate'
        latency = self.latency if self._latency_from is not None \
            and core.k >= self._latency_from else None
        if latency and self.pacing == 'realtime' and time.monotonic() < self._latency_wall:
            latency = None
        for name in due:
            values, variances = core.measure(name)
            frame = cfg.world_frame if name == 'depth' else cfg.body_frame
            msg = measurement_to_msg(name, values, variances, t_ns, frame)
            if by_estimate and latency:
                latency.sent(t_ns, time.monotonic_ns())
            self.sensor_pubs[name].publish(msg)
            asked.append((self.sensor_pubs[name], msg))
        if by_estimate and due:
            step = StepMeasurements(measurements=len(due))
            step.header.stamp = ns_to_time(t_ns)
            self.step_pub.publish(step)
            asked.append((self.step_pub, step))
        self._asked = asked if by_estimate else []
        fix = core.position_fix()
        if fix is not None:
            if len(fix) == 3:
                msg = PositionFix(x=float(fix[0]), y=float(fix[1]), variance=float(fix[2]),
                                  variance_y=float(fix[2]))
            else:
                msg = PositionFix(x=float(fix[0]), variance=float(fix[1]))
            msg.header.stamp, msg.header.frame_id = ns_to_time(t_ns), cfg.world_frame
            self.fix_pub.publish(msg)
        if self.three_d:
            self.publish_pose(t_ns)
        msg = state_to_msg(core.state, t_ns, cfg.world_frame)
        if not by_estimate and latency:
            latency.sent(t_ns, time.monotonic_ns())
        self.truth_pub.publish(msg)
        if self.pacing == 'lockstep' and not final:
            expected = expected_answers(due, by_estimate, cfg.mission_answers)
            return not self.barrier.ask(t_ns, expected, time.monotonic_ns())
        return False

    def publish_pose(self, t_ns):
        """truth/pose and truth/transform of the 3-D plant."""
        cfg = self.config
        (x, y, z), (qw, qx, qy, qz) = (v.tolist() for v in self.core.pose())
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = ns_to_time(t_ns), cfg.world_frame
        p, q = pose.pose.position, pose.pose.orientation
        p.x, p.y, p.z, q.w, q.x, q.y, q.z = x, y, z, qw, qx, qy, qz
        self.pose_pub.publish(pose)
        tf = TransformStamped()
        tf.header.stamp, tf.header.frame_id = pose.header.stamp, cfg.world_frame
        tf.child_frame_id = cfg.body_frame
        tr, r = tf.transform.translation, tf.transform.rotation
        tr.x, tr.y, tr.z, r.w, r.x, r.y, r.z = x, y, z, qw, qx, qy, qz
        self.tf_pub.publish(tf)

    def finish_step(self):
        """Integrate one step with the held command, then publish the next or stop; the
        steps that ask for nothing are integrated in turn (a loop: in a chain of calls, one
        of 500 such steps raised RecursionError), at most :data:`FREE_STEPS` in one call,
        the timer going on with the rest."""
        for _ in range(FREE_STEPS):
            if not (self._integrate() and self._publish(False)):
                return
        self._step_on = True

    def _integrate(self):
        """Integrate one step; True when the lockstep publishes the next one."""
        self.barrier.stepped()
        core = self.core
        try:
            report = core.advance()
        except PlantDivergedError as exc:
            self.get_logger().error(f'{exc}: stopping the run')
            self.publish_diagnostics()
            self.end_run(4)
            return False
        if report.saturated and core.k % 50 == 1:
            self.get_logger().warn(f'saturated at t = {core.t:.2f} s: '
                                   + ', '.join(report.saturated))
        duration = self.config.duration
        if duration > 0.0 and core.t_ns >= int(round(duration * NS)):
            self._publish(final=True)
            if self.pacing == 'realtime' and self.latency.pending:
                # The answers to the last steps are still on their way: the run ends when
                # they are in (or after lockstep.stall_timeout), not with them lost.
                self._t_end = time.monotonic()
                self._drain_until = self._t_end + self.config.stall_timeout
                return False
            self.finish_run()
            return False
        return self.pacing == 'lockstep'

    def finish_run(self):
        end = self._t_end if self._t_end is not None else time.monotonic()
        wall = end - (self._t_start or end)
        rtf = self.core.t / wall if wall > 0 else math.inf
        self.publish_diagnostics()
        # Exit once every reliable reader has acknowledged every message of every writer
        # (a reader drops what it has not yet acknowledged when the writer goes: the
        # recorder lost the last /clock ticks). Small samples are acknowledged only on the
        # writer's periodic heartbeat (3 s by Fast DDS's default, 0.1 s with the sessions'
        # glider_bringup config/fastdds.xml): bounded by the stall timeout.
        deadline = time.monotonic() + self.config.stall_timeout
        unacked = [pub.topic_name for pub in list(self.sensor_pubs.values()) + [
            self.truth_pub, self.step_pub, self.fix_pub, self.clock_pub, self.diag_pub]
            if not pub.wait_for_all_acked(rclpy.duration.Duration(
                seconds=max(0.0, deadline - time.monotonic())))]
        if unacked:
            self.get_logger().warn(f'not acknowledged by every reader: {", ".join(unacked)}')
        lat = self.latency.summary()
        lat_text = (f'; control latency p50 {lat["p50"]:.3f} ms, p99 {lat["p99"]:.3f} ms over '
                    f'{lat["n"]} cycles' if lat['n'] else '')
        self.get_logger().info(
            f'finished {self.core.t:.1f} s of simulated time in {wall:.2f} s wall '
            f'(real-time factor {rtf:.1f}); saturation steps {dict(self.core.saturation_counts)}'
            f'; rejected inputs {dict(self.rejections.counts)}{lat_text}')
        print('finished: ' + json.dumps({
            't_end': self.core.t, 'steps': self.core.k, 'wall_s': wall, 'real_time_factor': rtf,
            'pacing': self.pacing, 'realtime_factor': self.config.realtime_factor,
            'feedback': self.feedback, 'latency_ms': lat, 'stalls': self.stalls,
            'clock_resent': self.clock_resent, 'reasks': self.reasks,
            'saturation_steps': dict(self.core.saturation_counts),
            'rejected': dict(self.rejections.counts)}), flush=True)
        self.end_run(0)

    # -- realtime -----------------------------------------------------------------------------
    def on_realtime_tick(self):
        if self._drain_until is not None:
            if not self.latency.pending or time.monotonic() >= self._drain_until:
                self._drain_until = None
                self.finish_run()
            return
        wait = self.config.realtime_wait_for_graph
        if self._latency_from is None and self.graph_ready():
            self._latency_from = self.core.k + LATENCY_WARMUP
            self._latency_wall = time.monotonic() + (0.0 if wait else LATENCY_WARMUP_WALL)
            if wait:
                self.get_logger().info('graph ready: realtime pacing starts')
        if self._t_start is None:
            if wait and self._latency_from is None:
                return
            self._t_start = time.monotonic()
            self.publish_step()
            return
        self.finish_step()
        if self.exit_code is None:
            self.publish_step()

    # -- commands -----------------------------------------------------------------------------
    def on_command(self, msg):
        arrival = time.monotonic_ns()
        try:
            t_ns, u = msg_to_command(msg)
            hold = msg_to_hold(msg)
        except BadMessageError as exc:
            self.rejections.reject('command', str(exc))
            return
        # the content first, then the stamp (as the observer judges it)
        if self.rejections.refuse(absurd_command(self.core.vehicle.actuators, u, hold,
                                                 self.config.command_reject_factor)):
            return
        limits = self.config.limits
        bad = limits.frame('command', msg.header.frame_id, limits.body_frame)
        if bad is None and limits.max_future_ns and t_ns > self.core.t_ns + limits.max_future_ns:
            bad = Rejection('future stamp', f'command stamped {t_ns / NS:.3f} s, ahead of the '
                            f'simulation ({self.core.t:.3f} s)')
        if self.rejections.refuse(bad):
            return
        self.watch.heard('control/command', arrival)
        turn = None
        if self.three_d:
            try:
                turn = msg_to_turn(msg)
            except BadMessageError as exc:
                self.rejections.reject('command', str(exc))
                return
            if max(abs(turn[0]), abs(turn[1])) > math.pi:
                self.rejections.reject('command', f'absurd turn settings {list(turn)} (more '
                                                  'than pi rad)')
                return
        self.latency.answered(t_ns, arrival)
        if self.pacing == 'realtime':
            self.core.set_command(u)
            self.core.set_mass_hold(hold)
            if turn is not None:
                self.core.set_turn(*turn)
            return
        verdict = self.barrier.answer(t_ns, COMMAND)
        if verdict == EXTRA:
            self.rejections.reject('extra command', f'a second command stamped '
                                   f'{t_ns / NS:.3f} s: one per step is expected (does the '
                                   'observer run with lockstep.wait_for_commands?)')
            return
        if verdict == IGNORED:
            return          # an answer to an earlier step, or to nothing we asked
        self.core.set_command(u)
        self.core.set_mass_hold(hold)
        if turn is not None:
            self.core.set_turn(*turn)
        if verdict == COMPLETE:
            self.finish_step()

    def on_mission_answer(self, msg):
        """The mission answered its input of kind header.frame_id (``depth`` or
        ``navigation``) stamped header.stamp (measurements 1), or left the lockstep
        (measurements 0: it ended, the steps no longer wait for it)."""
        t_ns = time_to_ns(msg.header.stamp)
        if msg.measurements == 0:
            self.get_logger().info(f'the mission left the lockstep at {t_ns / NS:.3f} s')
            verdicts = [self.barrier.leave(kind) for kind in MISSION_KINDS]
            verdict = COMPLETE if COMPLETE in verdicts else IGNORED
        elif msg.header.frame_id not in MISSION_KINDS:
            self.rejections.reject('mission answer', f'a mission answer to '
                                   f'{msg.header.frame_id!r}: expected one of '
                                   f'{", ".join(MISSION_KINDS)}')
            return
        else:
            verdict = self.barrier.answer(t_ns, msg.header.frame_id)
        if verdict == EXTRA:
            self.rejections.reject('extra mission answer', f'a second mission answer to the '
                                   f'{msg.header.frame_id} stamped {t_ns / NS:.3f} s')
        elif verdict == COMPLETE:
            self.finish_step()

    # -- diagnostics --------------------------------------------------------------------------
    def publish_diagnostics(self):
        status = DiagnosticStatus(name=f'{self.get_fully_qualified_name()}: plant',
                                  hardware_id='glider_sim')
        sat = {k: v for k, v in self.core.saturation_counts.items() if v}
        status.level = DiagnosticStatus.ERROR if self.barrier.stalled \
            else (DiagnosticStatus.WARN if sat or self.rejections.total else DiagnosticStatus.OK)
        status.message = 'stalled' if status.level == DiagnosticStatus.ERROR else 'running'
        silent = self.watch.silent(time.monotonic_ns()) if self.pacing == 'realtime' else []
        if silent:
            status.level = DiagnosticStatus.ERROR
            status.message = '; '.join(f'no {name} for {s:.1f} s (is the controller running?)'
                                       for name, s in silent)
        values = {'t': f'{self.core.t:.3f}', 'stalls': str(self.stalls),
                  'reasks': str(self.reasks)}
        values.update({f'saturated_steps.{k}': str(v) for k, v in
                       self.core.saturation_counts.items()})
        values.update({f'rejected.{k}': str(v) for k, v in self.rejections.counts.items()})
        lat = self.latency.summary(last=10000) if self.latency.count else {'n': 0}
        if lat['n']:
            values.update({'latency_p50_ms': f'{lat["p50"]:.3f}',
                           'latency_p99_ms': f'{lat["p99"]:.3f}',
                           'latency_samples': str(lat['n'])})
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = ns_to_time(self.core.t_ns)
        self.diag_pub.publish(msg)


def main(args=None):
    """Entry point of ``ros2 run glider_sim simulator``."""
    return spin(SimulatorNode, args)


if __name__ == '__main__':
    sys.exit(main())
