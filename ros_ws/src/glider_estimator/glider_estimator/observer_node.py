"""``observer``: Kalman filter estimate of the glider state from its sensors and commands.

Subscribes: ``sensors/{pitch,moving_mass,ballast,depth}`` (one update each),
``sensors/position_fix`` (resets x), ``control/command`` (the process input),
``control/glide_path`` (re-linearizes), ``lockstep/step`` (with
``lockstep.wait_for_commands``). Publishes: ``estimate/state`` (GliderState with
covariance), ``estimate/velocity`` (TwistWithCovarianceStamped, body frame) and
``estimate/odometry`` (nav_msgs/Odometry, :mod:`glider_ros.odometry`) after every update,
or in lockstep once per step (:class:`glider_estimator.lockstep.StepGate`).

When the clock goes back by a second or more (a simulator restarted, a bag played again
with ``--loop --clock``) the observer starts again: a new run.

Every input is validated first (:mod:`glider_ros.validation`: frames, stamps within
``validation.*`` of the node's clock, duplicates, the vehicle's physical ranges; late-joiner
history is ignored), and the estimate is checked before it is published
(:mod:`glider_estimator.health`: an unhealthy one is reset, counted and reported as ERROR on
``diagnostics``, 1 Hz, which also names a silent peer).

With ``navigation.enabled`` (:mod:`glider_estimator.navigation`) it also takes
``sensors/heading`` and ``sensors/roll`` (counted in the lockstep step; with
``inputs.attitude: imu`` the Imu's heading and roll instead), fixes of (x, y),
and publishes, before each estimate, ``estimate/navigation`` (glider_msgs/Navigation: the
dead-reckoned position, heading and the current in use) and, at each new current estimate,
``estimate/current`` (geometry_msgs/TwistWithCovarianceStamped, map_ned: linear.x north,
linear.y east [m/s]). A fix that is not finite, or comes while the glider is submerged, is
rejected and counted.

Parameters: :data:`glider_estimator.config.SCHEMA` (``model``, ``input_noise``,
``state_noise``, ``glide_path.*``, ``initial.*``, ``lockstep.*``, ``validation.*``,
``health.*``, ...) and :data:`glider_estimator.standard_inputs.SCHEMA` (``inputs.*``:
sensor_msgs/Imu, FluidPressure and NavSatFix instead of the native pitch, depth and fix;
docs/interop.md).
"""

import math
import sys
import time

import numpy as np
from geometry_msgs.msg import TwistWithCovarianceStamped
from glider_msgs.msg import (
    ActuatorCommand, GlidePath, GliderState, Navigation, PositionFix, StepMeasurements)
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType, JumpThreshold
from rclpy.duration import Duration

from diagnostic_msgs.msg import DiagnosticArray

from glider_estimator.config import ObserverConfig
from glider_estimator.lockstep import StepGate
from glider_estimator.standard_inputs import InputsConfig
from glider_estimator.standard_subscriptions import StandardSubscriptions
from glider_ros.conversions import (
    SENSOR_MESSAGES, BadMessageError, diagnostics_to_msg, msg_to_command, msg_to_glide_path,
    msg_to_hold, msg_to_measurement, ns_to_time, state_to_msg, time_to_ns, velocity_to_msg)
from glider_ros.node_tools import GliderNode, clock_wait, spin
from glider_ros.odometry import OdometryMessage
from glider_ros.qos import DATA_QOS, LATCHED_QOS
from glider_ros.validation import (
    NUMERIC_ERRORS, PLANAR_SENSORS, InputGuard, absurd_command, glide_path_equilibrium,
    hold_in_travel)
from glider_ros.watch import (
    ERROR, OK, Health, PeerWatch, rejections_health, watch_health)

NODE_NAME = 'observer'
NS = 1_000_000_000
#: The clock going back by this much or more is a new run [ns] (a smaller step back heals
#: by itself: the inputs are late only until the clock is past the estimate again).
CLOCK_BACK_NS = NS


class ObserverNode(GliderNode):
    """Kalman filter node; see the module docstring."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        self.config = cfg = ObserverConfig.from_parameters(
            self.parameters.declare_all(ObserverConfig.SCHEMA))
        self.inputs_config = InputsConfig.from_parameters(
            self.parameters.declare_all(InputsConfig.SCHEMA))
        self.take_config(cfg, self.inputs_config)
        replaced = self.inputs_config.replaced       # native inputs a standard one replaces
        self.vehicle = cfg.vehicle
        lim = self.vehicle.actuators
        self._bounds = np.array([lim.u1_max, lim.u3_max, lim.u4_max])
        self._start_run()
        if self.nav is not None and 'pitch' in replaced:
            replaced |= {'heading', 'roll'}             # the Imu's too
        self.held = clock_wait(self)
        self._clock_back = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-CLOCK_BACK_NS)),
            post_callback=self._on_clock_back)
        self.watch = PeerWatch(int(cfg.peer_timeout * NS))
        self._reset_wall = None

        self.state_pub = self.create_publisher(GliderState, 'estimate/state', DATA_QOS)
        self.velocity_pub = self.create_publisher(
            TwistWithCovarianceStamped, 'estimate/velocity', DATA_QOS)
        if self.nav is not None:
            self.nav_pub = self.create_publisher(Navigation, 'estimate/navigation', DATA_QOS)
            self.current_pub = self.create_publisher(
                TwistWithCovarianceStamped, 'estimate/current', DATA_QOS)
        self.odometry_pub = self.create_publisher(Odometry, 'estimate/odometry', DATA_QOS)
        self._odometry = OdometryMessage(cfg.world_frame, cfg.body_frame)
        # The glide path and the command first: an executor that serves ready subscriptions
        # in creation order (rclpy's SingleThreadedExecutor) then takes a path before the
        # next step's sensors waiting with it.
        self.inputs.subscribe(GlidePath, 'control/glide_path', self.on_glide_path,
                              LATCHED_QOS)
        self.inputs.subscribe(ActuatorCommand, 'control/command', self.on_command, DATA_QOS)
        for name, (cls, _, _) in SENSOR_MESSAGES.items():
            if name in replaced or (name not in PLANAR_SENSORS and self.nav is None):
                continue
            self.inputs.subscribe(cls, f'sensors/{name}',
                                  lambda msg, name=name: self.on_measurement(name, msg),
                                  DATA_QOS)
        if 'position_fix' not in replaced:
            self.inputs.subscribe(PositionFix, 'sensors/position_fix', self.on_position_fix,
                                  DATA_QOS)
        self.standard = StandardSubscriptions(self, self.inputs_config, self.on_converted,
                                              self.on_gps_fix, self.on_unreadable,
                                              navigating=self.nav is not None)
        if cfg.wait_for_commands:
            self.inputs.subscribe(StepMeasurements, 'lockstep/step', self.on_step, DATA_QOS)
        self.create_timer(0.1, lambda: self.gate.poll(time.monotonic_ns()),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        self.create_timer(1.0, self.publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'observing {self.vehicle.name} ({cfg.model} model) about the '
            f'{math.degrees(cfg.glide.xi):.1f} deg, {cfg.glide.speed:.3f} m/s glide')

    def _start_run(self):
        """The state of one run: the navigator, the filter behind its health checks, the
        lockstep gate and the input checks (at start-up, and again when the clock goes
        back)."""
        cfg = self.config
        self.nav = cfg.build_navigator()
        self.filter = cfg.build_guarded(on_reset=self._on_reset,
                                        on_reject=self.rejections.reject, nav=self.nav,
                                        on_fix=self._on_fix)
        self.core = self.filter.core
        self.health = self.filter.health
        self.gate = StepGate(self._fuse, self._publish, self.rejections.reject,
                             cfg.wait_for_commands, int(cfg.wait_timeout * NS))
        self.guard = InputGuard(cfg.limits)
        self._current_updates = 0
        self._last_command = None       # (stamp, u, hold) of the last command taken

    def _on_clock_back(self, jump):
        """The clock went back by :data:`CLOCK_BACK_NS` or more (a simulator restarted, a
        bag played again with ``--loop --clock``): a new run. Its inputs would all be older
        than the estimate (late) or than the node's start (history): the run's state starts
        again, the filter on the last glide path heard, re-initialised at the first
        measurement."""
        try:
            eq = self.core.eq
            self._start_run()
            if self.core.eq is not eq:
                self.core.set_glide(eq)
            self.get_logger().warn(f'the clock went back by {-jump.delta.nanoseconds / NS:.3f} '
                                   's: starting the estimate again (a new run)')
        except Exception as exc:        # noqa: BLE001 (a jump callback must not raise)
            self.get_logger().error(f'starting again after the clock went back failed: '
                                    f'{exc!r}')

    @property
    def updates(self):
        """Measurements fused so far."""
        return self.gate.updates

    # -- inputs -------------------------------------------------------------------------------
    def _now(self):
        """The node's clock [ns] (simulated time under use_sim_time; 0 before /clock)."""
        return self.get_clock().now().nanoseconds

    def on_measurement(self, sensor, msg):
        self.watch.heard('sensors', time.monotonic_ns())
        # The guard judges the values (non-finite ones too), so that a refused message sent
        # again is known as the same one.
        t_ns, values, variances = msg_to_measurement(sensor, msg, check=False)
        self.judge(sensor, msg.header.frame_id, t_ns, values, variances,
                   self.on_measurement, sensor, msg)

    def on_converted(self, sensor, t_ns, values, variances):
        """A measurement converted from a standard message (in the sensor's frame)."""
        self.watch.heard('sensors', time.monotonic_ns())
        self.judge(sensor, self.guard.limits.sensor_frame(sensor), t_ns, values, variances,
                   self.on_converted, sensor, t_ns, values, variances)

    def on_unreadable(self, sensor, kind, message, t_ns):
        """A standard message of ``sensor`` that could not be converted."""
        self.watch.heard('sensors', time.monotonic_ns())
        self._refused(self.held.keep(self.guard.unreadable(
            sensor, kind, message, t_ns, self._now()), self.on_unreadable, sensor, kind,
            message, t_ns), t_ns)

    def judge(self, sensor, frame_id, t_ns, values, variances, callback, *args):
        """The input checks, then the filter; ``callback(*args)`` again once the clock
        runs, for a measurement that came before it."""
        bad = self.held.keep(self.guard.measurement(
            sensor, SENSOR_MESSAGES[sensor][1], frame_id, t_ns, values, variances,
            self._now()), callback, *args)
        if not self._refused(bad, t_ns):
            self.measure(sensor, t_ns, values, variances)

    def _refused(self, bad, t_ns) -> bool:
        if not self.rejections.refuse(bad):
            return False
        if bad.arrived:                     # it came: its step waits for it no longer
            self.gate.refused(t_ns, time.monotonic_ns())
        return True

    def measure(self, sensor, t_ns, values, variances):
        """A measurement of ``sensor`` (native, validated, or converted from a standard
        message)."""
        self.gate.measurement(t_ns, (sensor, values, variances), time.monotonic_ns())

    def on_step(self, msg):
        t_ns = time_to_ns(msg.header.stamp)
        if not self.rejections.refuse(self.held.keep(self.guard.stamped(
                'lockstep step', None, None, t_ns, self._now()), self.on_step, msg)):
            self.gate.step(t_ns, msg.measurements, time.monotonic_ns())

    def on_command(self, msg):
        self.watch.heard('control/command', time.monotonic_ns())
        try:
            t_ns, u = msg_to_command(msg)
            hold = msg_to_hold(msg)
        except BadMessageError as exc:
            self.rejections.reject('command', str(exc))
            return
        # the content first, then the stamp (as the simulator judges it)
        if self.rejections.refuse(absurd_command(self.vehicle.actuators, u, hold,
                                                 self.config.command_reject_factor)):
            return
        if self.rejections.refuse(self.held.keep(self.guard.stamped(
                'command', msg.header.frame_id, self.config.body_frame, t_ns, self._now()),
                self.on_command, msg)):
            return
        if self._apply_command(t_ns, u, hold):
            self.gate.command(t_ns, time.monotonic_ns())

    def _apply_command(self, t_ns, u, hold) -> bool:
        """Give a command that passed the input checks to the filter, unless it is a repeat
        or out of order; False when it answers no estimate either (too old)."""
        taken = (t_ns, tuple(u.tolist()), hold)
        if taken == self._last_command:
            # A step asked again, answered again (a restarted controller answers every copy
            # in its late-joiner history): applied when it first came, not again (it would be
            # late); still an answer for the gate (an estimate published twice is answered
            # twice, the same command both times after a refused state).
            self.rejections.ignore('repeat', f'command stamped {t_ns / 1e9:.3f} s again, the '
                                             'same values: applied when it first came')
            return True
        delay = (self.core.t_ns - t_ns) / 1e9
        if delay > self.config.max_command_delay:
            self.rejections.reject('command', f'command stamped {t_ns / 1e9:.3f} s is '
                                              f'{delay:.3f} s older than the estimate')
            return False
        last = self._last_command
        if self.config.wait_for_commands and last is not None and t_ns < last[0] \
                and t_ns < self.core.t_ns:
            # In lockstep the simulator applies its step's command only: an older one that
            # comes after a newer one was taken, applied late, would replace it from the
            # filter time on. (In realtime pacing the simulator applies commands as they
            # come, and so does the model of it; one not yet due supersedes what was given
            # after it, as in set_input.)
            self.rejections.reject('command', f'command stamped {t_ns / 1e9:.3f} s is older '
                                              f'than the last one taken ({last[0] / 1e9:.3f} '
                                              's) and the estimate: not applied')
            return True
        self._last_command = taken
        # The plant saturates its actuators; so does the model of it. (The simulator's servo
        # holds a mass beyond its travel at the end of the travel, hold_in_travel; the model
        # drove r_p1 to the hold, off the travel.)
        if hold is not None:
            hold = hold_in_travel(self.vehicle, hold)
        if not self.core.set_input(t_ns, np.clip(u, -self._bounds, self._bounds), hold):
            self.rejections.reject('late command',
                                   f'command stamped {t_ns / 1e9:.3f} s applied late')
        return True

    def on_position_fix(self, msg):
        x, var = float(msg.x), float(msg.variance)
        if self.nav is not None:
            y, var_y = float(msg.y), float(msg.variance_y)
            if not all(math.isfinite(v) for v in (x, y, var, var_y)) or not (
                    var > 0.0 and var_y > 0.0):
                self.rejections.reject('position fix', f'x={x}, y={y}, variance={var}, '
                                       f'variance_y={var_y}: need finite values and variances '
                                       '> 0')
                return
        elif not (math.isfinite(x) and math.isfinite(var) and var > 0.0):
            self.rejections.reject('position fix', f'x={x}, variance={var}: need finite '
                                                   'values and a variance > 0')
            return
        t_ns = time_to_ns(msg.header.stamp)
        if self.rejections.refuse(self.held.keep(self.guard.stamped(
                'position fix', msg.header.frame_id, self.config.world_frame, t_ns,
                self._now(), source='position_fix'), self.on_position_fix, msg)):
            return
        if self.nav is not None:
            self.filter.add_fix((t_ns, x, y, 0.5 * (var + var_y)))
        else:
            self.add_fix(t_ns, x, var)

    def on_gps_fix(self, t_ns, x, var):
        """A position fix converted from a NavSatFix: its stamp judged as a native fix's
        (the window, duplicates; its frame is the receiver's, not checked), then
        :meth:`add_fix`."""
        if self.rejections.refuse(self.held.keep(self.guard.stamped(
                'gps fix', None, None, t_ns, self._now(), source='gps_fix'), self.on_gps_fix,
                t_ns, x, var)):
            return
        self.add_fix(t_ns, x, var)

    def add_fix(self, t_ns, x, var):
        """A position fix x [m] with variance [m^2] (native or from a NavSatFix)."""
        if self.nav is not None:            # navigating: (x, y) fixes on sensors/position_fix
            self.rejections.reject('gps fix', 'a fix along the glide plane only; with '
                                   'navigation.enabled the observer takes (x, y) fixes on '
                                   'sensors/position_fix')
            return
        self.filter.add_fix((t_ns, x, var))

    def on_glide_path(self, msg):
        if msg.mode == GlidePath.FLOAT:
            return                      # floating: no glide to linearize about
        old = self.core.eq
        try:
            xi, v, rp3 = msg_to_glide_path(msg)
            eq = glide_path_equilibrium(self.vehicle, xi, v, rp3, self.config.limits)
            self.core.set_glide(eq)
        except NUMERIC_ERRORS as exc:           # BadMessageError and RejectedInput too
            self.rejections.reject('glide path', f'{exc}; keeping the previous glide path')
            if self.core.eq is not old:
                self.core.set_glide(old)
            return
        self.get_logger().info(f're-linearized about the {math.degrees(xi):.1f} deg, '
                               f'{v:.3f} m/s glide')

    # -- the gate's callbacks -----------------------------------------------------------------
    def _fuse(self, t_ns, item):
        return self.filter.measurement(t_ns, *item)

    def _on_reset(self, t_ns, problem, source, reinit):
        """After the filter's reset (GuardedFilter): log it, or report it as a rejection."""
        self.guard.duplicates.forget(before=t_ns)
        self._reset_wall = time.monotonic()
        if reinit:
            self.get_logger().warn(f're-initialised the estimate at {t_ns / NS:.3f} s to '
                                   f'{source}: {problem}')
            return
        self.rejections.reject('estimator health', f'{problem} at {t_ns / NS:.3f} s: '
                                                   f'estimate reset to {source}')
        self.publish_diagnostics()

    def _publish(self, t_ns):
        cfg = self.config
        x, P = self.filter.estimate(t_ns)
        horizontal = None
        if self.nav is not None:
            self._publish_navigation(t_ns)
            horizontal = self.nav.pose()            # the odometry's pose in map_ned
        self.state_pub.publish(state_to_msg(x, t_ns, cfg.world_frame, P))
        v, Pv = self.core.velocity()
        velocity = velocity_to_msg(v, Pv, t_ns, cfg.body_frame)
        self.velocity_pub.publish(velocity)
        self.odometry_pub.publish(self._odometry.fill(x, P, velocity, horizontal))

    def publish_diagnostics(self):
        """Health on ``diagnostics``: ERROR after a reset (for 5 s) or with a silent peer,
        WARN with rejected inputs, else OK."""
        health = Health(values={'t': f'{self.core.t_ns / NS:.3f}', 'updates': self.updates,
                                'resets': self.health.resets})
        if self._reset_wall is not None and time.monotonic() - self._reset_wall < 5.0:
            health.raise_to(ERROR, f'estimate reset: {self.health.last_problem}')
        watch_health(health, self.watch, time.monotonic_ns(),
                     {'sensors': 'simulator', 'control/command': 'controller'})
        rejections_health(health, self.rejections)
        self.diag_pub.publish(diagnostics_to_msg(
            f'{self.get_fully_qualified_name()}: estimate', 'glider_estimator', health.level,
            health.message if health.level > OK else 'running', health.values, self._now()))

    def _publish_navigation(self, t_ns):
        nav, cfg = self.nav, self.config
        x, y = nav.step(t_ns, self.core.x).tolist()
        msg = Navigation(x=x, y=y, z=nav.z, variance_x=nav.position_var,
                         variance_y=nav.position_var, roll=nav.roll, speed=nav.speed,
                         current_x=float(nav.current[0]), current_y=float(nav.current[1]),
                         current_valid=nav.current_valid, fixes=nav.fixes,
                         at_surface=nav.at_surface)
        if nav.heading is not None:
            msg.heading, msg.heading_rate = nav.heading, nav.heading_rate
            msg.variance_heading = nav.heading_variance
        else:
            msg.heading = msg.heading_rate = math.nan
        msg.header.stamp, msg.header.frame_id = ns_to_time(t_ns), cfg.world_frame
        self.nav_pub.publish(msg)
        if nav.current_updates != self._current_updates:
            first = self._current_updates == 0
            self._current_updates = nav.current_updates
            cur = TwistWithCovarianceStamped()
            cur.header.stamp, cur.header.frame_id = msg.header.stamp, cfg.world_frame
            cur.twist.twist.linear.x = float(nav.current[0])
            cur.twist.twist.linear.y = float(nav.current[1])
            cov = np.zeros((6, 6))
            cov[:2, :2] = nav.current_P
            cur.twist.covariance = cov.reshape(-1)
            self.current_pub.publish(cur)
            if first or nav.current_kind == 'dive':
                self.get_logger().info(
                    f'current estimate ({nav.current_kind}) at {t_ns / NS:.1f} s: '
                    f'({nav.current[0]:.4f}, {nav.current[1]:.4f}) m/s +- '
                    f'{math.sqrt(nav.current_P[0, 0]):.4f}')

    def _on_fix(self, fix, what):
        """After the filter applied a position fix (GuardedFilter): log the first, every
        10th and, navigating, each current from a dive."""
        n = self.filter.fixes_applied
        if self.nav is not None:
            if what == 'current from the dive' or n == 1:
                self.get_logger().info(f'position fix at {fix[0] / NS:.1f} s ({fix[1]:.1f}, '
                                       f'{fix[2]:.1f}) m: {what}')
        elif n == 1 or n % 10 == 0:
            self.get_logger().info(f'position fix at {fix[0] / NS:.1f} s: {what}')


def main(args=None):
    """Entry point of ``ros2 run glider_estimator observer``."""
    return spin(ObserverNode, args)


if __name__ == '__main__':
    sys.exit(main())
