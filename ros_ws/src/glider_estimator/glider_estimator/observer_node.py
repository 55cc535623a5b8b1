"""``observer``: Kalman filter estimate of the glider state from its sensors and commands.

Subscribes to sensors/{pitch,moving_mass,ballast,depth} (each one an update when it
arrives), control/command (the process input) and control/glide_path (re-linearizes the
model); publishes estimate/state (GliderState with covariance) and estimate/velocity
(TwistWithCovarianceStamped, body frame: linear.x = v1, linear.z = v3, angular.y = Omega2)
after every update, or in lockstep once per step. ``state_noise`` (default none) adds white
process noise per state for model uncertainty, e.g. on v1 and v3 when the hydrodynamic
coefficients are uncertain.

With ``lockstep.wait_for_commands`` (the estimate-feedback lockstep of the simulator) the
observer publishes one estimate per step: once it has fused as many measurements stamped t
as the simulator's lockstep/step message for t announces (in whatever order the sensor
topics deliver them), or after ``lockstep.wait_timeout`` with what it has. A measurement
newer than the last estimate waits until the controller has answered it, so that the
prediction always uses the command the plant got.
"""

import math
import sys
import time
from collections import Counter, deque

import numpy as np
from geometry_msgs.msg import TwistWithCovarianceStamped
from glider_msgs.msg import (
    ActuatorCommand, GlidePath, GliderState, PositionFix, StepMeasurements)
from rclpy.clock import Clock, ClockType

from glider_dynamics import STATE_NAMES, GliderError, load_vehicle, steady_glide
from glider_estimator.core import GlideObserver, LateMeasurementError
from glider_ros.conversions import (
    SENSOR_MESSAGES, BadMessageError, msg_to_command, msg_to_glide_path, msg_to_measurement,
    state_to_msg, velocity_to_msg)
from glider_ros.node_tools import GliderNode, one_of, positive, spin
from glider_ros.qos import DATA_QOS, LATCHED_QOS

NODE_NAME = 'observer'


def _nonneg_list(n):
    def check(value):
        if len(value) != n or not all(math.isfinite(v) and v >= 0.0 for v in value):
            return f'must be {n} finite numbers >= 0'
        return None
    return check


_three_nonneg = _nonneg_list(3)


class ObserverNode(GliderNode):
    """Kalman filter node; see the module docstring."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        p = self.parameters.declare
        vehicle_file = p('vehicle_file', '', 'assumed vehicle YAML (empty: ROGUE)')
        angle = p('glide_path.angle', -30.0, 'initial glide path angle [deg]')
        speed = p('glide_path.speed', 0.3, 'initial glide path speed [m/s]', positive)
        rp3 = p('glide_path.rp3', math.nan, 'initial glide path r_p3 [m] (NaN: nominal)')
        input_noise = p('input_noise', [0.001, 0.001, 1e-5],
                        'std of applied minus commanded (u1, u3, u4)', _three_nonneg)
        noise_period = p('noise_period', 0.1, 'hold period of the input errors [s]',
                         positive)
        state_noise = p('state_noise', [0.0] * len(STATE_NAMES),
                        'extra white process noise per state (x, z, theta, omega2, v1, v3, '
                        'rp1, rp3, pp1, pp3, mb), a std growth [SI/sqrt(s)]: model '
                        'uncertainty', _nonneg_list(len(STATE_NAMES)))
        model = p('model', 'linear', 'linear: KF on the linearization about the glide path; '
                  'extended: relinearized about the estimate at each prediction',
                  one_of('linear', 'extended'))
        x0 = p('initial.x', 0.0, 'initial horizontal position [m] (e.g. a GPS fix)')
        x_std = p('initial.x_std', 1.0, 'its standard deviation [m]', positive)
        self.wait = p('lockstep.wait_for_commands', False,
                      'hold newer measurements until every estimate is answered')
        self.wait_timeout = p('lockstep.wait_timeout', 2.0,
                              'wall time to wait for the answers before going on [s]',
                              positive)
        self.reject_factor = p('command_reject_factor', 100.0,
                               'commands beyond this multiple of the limits are rejected',
                               positive)
        self.max_delay = p('max_command_delay', 1.0,
                           'older commands are rejected; newer late ones apply from now [s]',
                           positive)
        self.body_frame = p('body_frame', 'base_link_frd', 'body frame id')
        self.world_frame = p('world_frame', 'map_ned', 'inertial frame id')

        try:
            self.vehicle = load_vehicle(vehicle_file)
        except GliderError as exc:
            self.rejections.reject('parameter', f'vehicle_file: {exc}; assuming ROGUE')
            self.vehicle = load_vehicle(None)
        eq = self._glide(math.radians(angle), speed, rp3)
        if eq is None:
            eq = steady_glide(self.vehicle, -math.pi / 6, speed=0.3)
        x0 = eq.state(x=x0 if math.isfinite(x0) else 0.0)
        self.core = GlideObserver(self.vehicle, eq, input_noise=input_noise,
                                  noise_period=noise_period, x0=x0, p0_std={'x': x_std},
                                  model=model, state_noise=dict(zip(STATE_NAMES, state_noise)))

        self.state_pub = self.create_publisher(GliderState, 'estimate/state', DATA_QOS)
        self.velocity_pub = self.create_publisher(
            TwistWithCovarianceStamped, 'estimate/velocity', DATA_QOS)
        self.sensor_subs = [
            self.create_subscription(cls, f'sensors/{name}',
                                     lambda msg, name=name: self.on_measurement(name, msg),
                                     DATA_QOS)
            for name, (cls, _, _) in SENSOR_MESSAGES.items()]
        self.command_sub = self.create_subscription(
            ActuatorCommand, 'control/command', self.on_command, DATA_QOS)
        self.path_sub = self.create_subscription(
            GlidePath, 'control/glide_path', self.on_glide_path, LATCHED_QOS)
        self.fix_sub = self.create_subscription(
            PositionFix, 'sensors/position_fix', self.on_position_fix, DATA_QOS)
        self.step_sub = (self.create_subscription(
            StepMeasurements, 'lockstep/step', self.on_step, DATA_QOS) if self.wait else None)
        self._fixes = []
        self.updates = 0
        self.fixes_applied = 0
        self._published = Counter()     # estimates published per stamp
        self._answered = Counter()      # commands heard per stamp
        self._fused = 0                 # measurements fused at the last stamp (lockstep)
        self._announced = {}            # measurements of a stamp, per the simulator
        self._pending_since = None      # wall time since the last stamp awaits the rest
        self._queue = deque()
        self._queued_since = None
        self._last_stamp = None
        self._timer = self.create_timer(0.1, self.on_timer,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'observing {self.vehicle.name} ({model} model) about the '
            f'{math.degrees(eq.xi):.1f} deg, {eq.speed:.3f} m/s glide')

    def _glide(self, xi, speed, rp3):
        try:
            return steady_glide(self.vehicle, xi, speed=speed,
                                rp3=rp3 if math.isfinite(rp3) else None)
        except GliderError as exc:
            self.rejections.reject('glide path', f'{exc}; keeping the previous glide path')
            return None

    # -- inputs -------------------------------------------------------------------------------
    def on_measurement(self, sensor, msg):
        try:
            item = msg_to_measurement(sensor, msg)
        except BadMessageError as exc:
            self.rejections.reject('measurement', str(exc))
            return
        # Only newer measurements wait: the rest of the current stamp's complete it (in
        # realtime pacing the next step's can arrive before them).
        newer = self._last_stamp is None or item[0] > self._last_stamp
        if self.wait and newer and (self._queue or self._must_wait(item[0])):
            self._queue.append((sensor, item))
            self._queued_since = self._queued_since or time.monotonic()
            return
        self._fuse(sensor, *item)

    def _must_wait(self, t_ns):
        last = self._last_stamp
        return last is not None and t_ns > last and (
            self._pending_since is not None or self._answered[last] < self._published[last])

    def _drain(self, force=False):
        while self._queue and (force or not self._must_wait(self._queue[0][1][0])):
            sensor, item = self._queue.popleft()
            self._fuse(sensor, *item)
        self._queued_since = time.monotonic() if self._queue else None

    def _fuse(self, sensor, t_ns, values, variances):
        if self._pending_since is not None and t_ns > self._last_stamp:
            self._publish(self._last_stamp, incomplete=True)
        if self._fixes and (self._last_stamp is None or t_ns > self._last_stamp):
            self._apply_fixes(t_ns)
        try:
            self.core.update(t_ns, sensor, values, variances)
        except LateMeasurementError as exc:
            self.rejections.reject('late measurement', str(exc))
            return
        except ValueError as exc:
            self.rejections.reject('measurement', str(exc))
            return
        self.updates += 1
        if self._last_stamp is not None and t_ns != self._last_stamp:
            self._forget_before(t_ns)
        self._last_stamp = t_ns
        if not self.wait:
            self._publish(t_ns)
            return
        self._fused += 1
        if self._pending_since is None:
            self._pending_since = time.monotonic()
        self._publish_if_complete(t_ns)

    def _forget_before(self, t_ns):
        self._published.pop(self._last_stamp, None)
        self._answered = Counter({k: v for k, v in self._answered.items() if k >= t_ns})
        self._fused = 0
        self._announced = {k: v for k, v in self._announced.items() if k >= t_ns}

    def on_step(self, msg):
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self._last_stamp is not None and t_ns < self._last_stamp:
            self.rejections.reject('lockstep step', f'step at {t_ns / 1e9:.3f} s is older '
                                                    'than the estimate')
            return
        self._announced[t_ns] = int(msg.measurements)
        self._publish_if_complete(t_ns)

    def _publish_if_complete(self, t_ns):
        if self._pending_since is not None and t_ns == self._last_stamp \
                and self._fused >= self._announced.get(t_ns, math.inf):
            self._publish(t_ns)

    def _publish(self, t_ns, incomplete=False):
        """Publish the estimate of stamp ``t_ns`` (the last one)."""
        if incomplete:
            self.rejections.reject(
                'missing measurement', f'{self._fused} of '
                f'{self._announced.get(t_ns, "?")} measurements at {t_ns / 1e9:.3f} s: '
                'publishing the estimate without the rest')
        self._pending_since = None
        self._published[t_ns] += 1
        x, P = self.core.x, self.core.P
        self.state_pub.publish(state_to_msg(x, t_ns, self.world_frame, P))
        v, Pv = self.core.velocity()
        self.velocity_pub.publish(velocity_to_msg(v, Pv, t_ns, self.body_frame))

    def on_command(self, msg):
        try:
            t_ns, u = msg_to_command(msg)
        except BadMessageError as exc:
            self.rejections.reject('command', str(exc))
            return
        lim = self.vehicle.actuators
        bounds = np.array([lim.u1_max, lim.u3_max, lim.u4_max])
        if np.any(np.abs(u) > bounds * self.reject_factor):
            self.rejections.reject('command', f'absurd command {u.tolist()} (more than '
                                              f'{self.reject_factor:g} x the limits)')
            return
        delay = (self.core.t_ns - t_ns) / 1e9
        if delay > self.max_delay:
            self.rejections.reject('command', f'command stamped {t_ns / 1e9:.3f} s is '
                                              f'{delay:.3f} s older than the estimate')
            return
        # The plant saturates its actuators; so does the model of it.
        if not self.core.set_input(t_ns, np.clip(u, -bounds, bounds)):
            self.rejections.reject('late command',
                                   f'command stamped {t_ns / 1e9:.3f} s applied late')
        self._answered[t_ns] += 1
        if self._queue:
            self._drain()

    def on_position_fix(self, msg):
        x, var = float(msg.x), float(msg.variance)
        if not (math.isfinite(x) and math.isfinite(var) and var > 0.0):
            self.rejections.reject('position fix', f'x={x}, variance={var}: need finite '
                                                   'values and a variance > 0')
            return
        self._fixes.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                            x, var))

    def _apply_fixes(self, t_ns):
        # A fix is applied before the first measurement newer than it, so the estimate of
        # every stamp is the same whatever the fix's arrival order among that stamp's data.
        keep = []
        for stamp, x, var in self._fixes:
            if stamp < t_ns:
                before = self.core.x[0]
                self.core.reset_x(x, var)
                self.fixes_applied += 1
                if self.fixes_applied == 1 or self.fixes_applied % 10 == 0:
                    self.get_logger().info(f'position fix at {stamp / 1e9:.1f} s: x reset '
                                           f'from {before:.2f} m to {x:.2f} m')
            else:
                keep.append((stamp, x, var))
        self._fixes = keep

    def on_glide_path(self, msg):
        try:
            xi, v, rp3 = msg_to_glide_path(msg)
        except BadMessageError as exc:
            self.rejections.reject('glide path', str(exc))
            return
        eq = self._glide(xi, v, rp3)
        if eq is not None:
            self.core.set_glide(eq)
            self.get_logger().info(f're-linearized about the {math.degrees(xi):.1f} deg, '
                                   f'{v:.3f} m/s glide')

    def on_timer(self):
        if self._pending_since is not None \
                and time.monotonic() - self._pending_since > self.wait_timeout:
            self._publish(self._last_stamp, incomplete=True)
        if self._queue and time.monotonic() - self._queued_since > self.wait_timeout:
            self.rejections.reject(
                'missing command', f'no command for the estimate at '
                f'{self._last_stamp / 1e9:.3f} s within {self.wait_timeout:g} s: predicting '
                'with the last command heard')
            self._drain(force=True)


def main(args=None):
    """Entry point of ``ros2 run glider_estimator observer``."""
    return spin(ObserverNode, args)


if __name__ == '__main__':
    sys.exit(main())
