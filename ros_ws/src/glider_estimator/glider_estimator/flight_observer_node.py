"""``flight_observer``: speed through the water of a real glider from its logged sensors.

The node around :class:`glider_estimator.flight.FlightObserver` (built by
``FlightObserverConfig.from_parameters``). Subscribes to sensors/pitch (glider_msgs/Pitch),
sensors/buoyancy_change (glider_msgs/BuoyancyChange), sensors/density
(glider_msgs/WaterDensity; optional, else the vehicle's rho0) and sensors/depth
(glider_msgs/Depth). After every depth message it publishes

- estimate/velocity (geometry_msgs/TwistWithCovarianceStamped, body frame, as the onboard
  observer: linear.x = v1, linear.z = v3, angular.y = the measured pitch rate; the speed
  through the water is |(v1, v3)| and its variance follows from the covariance);
- estimate/depth (glider_msgs/Depth): the depth predicted for that measurement before it
  was fused, with the innovation variance as ``variance`` (for consistency checks).

One estimate per depth message, also for a rejected one (so ``replay --lockstep
/glider/estimate/velocity --lockstep-inputs /glider/sensors/depth`` drives it), stamped
with the estimate's time. Bad messages are rejected, logged and counted; the node goes on:
a stamp that is not a time (negative, or nanoseconds of 1e9 or more), a frame other than
``world_frame`` (depth, density) or ``body_frame`` (pitch, buoyancy change), a second
message of a sensor and stamp (the same message again is ignored, counted apart), values
out of range, and stamps the core's time rules refuse (:class:`glider_estimator.flight.
FlightObserver`). Each start again after a jump of the log's time is logged and counted
apart (``ignored.time jump``).
"""

import math

import numpy as np
from geometry_msgs.msg import TwistWithCovarianceStamped  # noqa: F401
from glider_msgs.msg import BuoyancyChange, Depth, Pitch, WaterDensity
from rclpy.qos import QoSProfile

from glider_estimator.flight import SCHEMA, FlightObserverConfig, InputAhead
from glider_ros.conversions import time_to_ns, velocity_to_msg
from glider_ros.node_tools import GliderNode, spin
from glider_ros.qos import DATA_QOS
from glider_ros.validation import DuplicateStamps, InputLimits

NODE_NAME = 'flight_observer'
NS = 1_000_000_000


def _stamp_ns(msg):
    """The header's stamp [ns]; ``ValueError`` for one that is not a time."""
    sec, nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
    if sec < 0 or not 0 <= nanosec < NS:
        raise ValueError(f'stamp sec={sec} nanosec={nanosec} is not a time (sec >= 0, '
                         'nanosec < 1e9)')
    return time_to_ns(msg.header.stamp)


class FlightObserverNode(GliderNode):
    """See the module docstring."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        self.config = FlightObserverConfig.from_parameters(
            self.parameters.declare_all(SCHEMA))
        for problem in self.config.problems:
            self.rejections.reject('parameter', problem)
        self.core = self.config.build()
        self.limits = InputLimits(body_frame=self.config.body_frame,
                                  world_frame=self.config.world_frame)
        self.duplicates = DuplicateStamps()
        out_qos = QoSProfile(history=DATA_QOS.history, depth=self.config.history_depth,
                             reliability=DATA_QOS.reliability, durability=DATA_QOS.durability)
        self.vel_pub = self.create_publisher(
            TwistWithCovarianceStamped, 'estimate/velocity', out_qos)
        self.depth_pub = self.create_publisher(Depth, 'estimate/depth', out_qos)
        self.inputs.subscribe(Pitch, 'sensors/pitch', self.on_pitch, DATA_QOS)
        self.inputs.subscribe(BuoyancyChange, 'sensors/buoyancy_change', self.on_volume,
                              DATA_QOS)
        self.inputs.subscribe(WaterDensity, 'sensors/density', self.on_density, DATA_QOS)
        self.inputs.subscribe(Depth, 'sensors/depth', self.on_depth, DATA_QOS)
        self.get_logger().info(
            f'flight observer on {self.config.vehicle.name}: depth_std '
            f'{self.config.depth_std} m, trim noise {self.config.trim_noise} kg/sqrt(s)')

    def _judge(self, kind, msg, content):
        """The stamp [ns] of a message of sensor ``kind`` that may go to the core, or None
        (refused, counted and logged): a stamp that is a time, the expected frame, not a
        second message of its stamp."""
        try:
            t_ns = _stamp_ns(msg)
        except ValueError as exc:
            self.rejections.reject(kind, str(exc))
            return None
        bad = self.limits.frame(kind, msg.header.frame_id, self.limits.sensor_frame(kind)) or \
            self.duplicates.check(kind, t_ns, content)
        if self.rejections.refuse(bad):
            return None
        return t_ns

    def _input(self, kind, setter, msg, value):
        t_ns = self._judge(kind, msg, (value,))
        if t_ns is None:
            return
        try:
            setter(t_ns, value)
            self.duplicates.taken(kind, t_ns, (value,))
        except InputAhead as exc:       # a gap of the depths: held aside, not an error
            self.duplicates.taken(kind, t_ns, (value,))
            self.rejections.ignore(f'{kind} ahead', str(exc))
        except ValueError as exc:
            self.duplicates.taken(kind, t_ns, (value,), refused=True)
            self.rejections.reject(kind, str(exc))

    def on_pitch(self, msg):
        self._input('pitch', self.core.set_pitch, msg, msg.theta)

    def on_volume(self, msg):
        self._input('buoyancy_change', self.core.set_buoyancy_change, msg, msg.volume)

    def on_density(self, msg):
        self._input('density', self.core.set_density, msg, msg.rho)

    def on_depth(self, msg):
        t_ns = self._judge('depth', msg, (msg.z, msg.variance))
        prior, S = None, math.nan
        if t_ns is not None:
            try:
                if not math.isfinite(msg.variance) or msg.variance < 0.0:
                    raise ValueError(f'depth variance {msg.variance} is not a finite number '
                                     '>= 0')
                restarts, jumps = self.core.restarts, self.core.jumps
                y, S = self.core.update_depth(t_ns, msg.z, msg.variance)
                prior = msg.z - y
                self.duplicates.taken('depth', t_ns, (msg.z, msg.variance))
                if self.core.jumps > jumps:     # rare: each one logged
                    self.rejections.ignored['time jump'] += 1
                    self.get_logger().warn(
                        f'time jump (#{self.rejections.ignored["time jump"]}): the depth at '
                        f'{t_ns / NS:.3f} s is more than max_gap {self.config.max_gap:g} s '
                        'from the estimate before it; the filter starts again there')
                if self.core.restarts > restarts:
                    self.rejections.reject('prediction', f'the flight model gave no usable '
                                           f'prediction to {t_ns / NS:.3f} s (is the vehicle '
                                           'calibrated?); the velocity starts again from '
                                           'rest')
            except ValueError as exc:
                self.duplicates.taken('depth', t_ns, (msg.z, msg.variance), refused=True)
                self.rejections.reject('depth', str(exc))
        velocity, cov = self.core.velocity()
        stamp = self.core.t_ns
        self.vel_pub.publish(velocity_to_msg(velocity, cov, stamp, self.config.body_frame))
        out = Depth(z=float(prior if prior is not None else np.nan), variance=float(S))
        out.header.stamp.sec, out.header.stamp.nanosec = divmod(stamp, NS)
        out.header.frame_id = self.config.world_frame
        self.depth_pub.publish(out)


def main(args=None):
    return spin(FlightObserverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
