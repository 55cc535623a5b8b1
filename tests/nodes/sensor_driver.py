#!/usr/bin/env python3
"""Test-only node ``sensor_driver``: a user's IMU and pressure driver, as ROS drivers are
written: ``sensor_msgs/Imu`` on ``sensors/imu`` and ``sensor_msgs/FluidPressure`` on
``sensors/pressure``, both with ``qos_profile_sensor_data`` (best effort, volatile).

It is fed from the simulator's sensors (``sensors/pitch``, ``sensors/depth``, read with our
QoS): the pitch becomes an orientation quaternion in REP-103's ENU world / FLU body
(heading north, no roll), made with scipy's Rotation (not with the observer's code), and
the depth an absolute pressure p = p_atm + rho g z. Each message keeps the sensor's stamp
and its noise as the covariance / variance. It subscribes to the simulator only once both
of its publishers are matched with a subscriber (the observer has adapted its QoS), so
that no step's measurement is published to nobody. Runs until SIGINT/SIGTERM.

Arguments: ``--density RHO`` [kg/m^3] (default 1025), ``--atmosphere P`` [Pa] (default
101325).
"""

import argparse
import math
import sys

import rclpy
from glider_msgs.msg import Depth, Pitch
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import FluidPressure, Imu

from glider_ros.node_tools import destroy_nodes

OURS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.TRANSIENT_LOCAL)
G = 9.81


class SensorDriver(Node):

    def __init__(self, density, atmosphere):
        super().__init__('sensor_driver')
        self.density, self.atmosphere = density, atmosphere
        self.imu_pub = self.create_publisher(Imu, 'sensors/imu', qos_profile_sensor_data)
        self.pressure_pub = self.create_publisher(FluidPressure, 'sensors/pressure',
                                                  qos_profile_sensor_data)
        self.published = 0
        self._timer = self.create_timer(0.05, self._start)

    def _start(self):
        if self.imu_pub.get_subscription_count() and \
                self.pressure_pub.get_subscription_count():
            self._timer.cancel()
            self.create_subscription(Pitch, 'sensors/pitch', self.on_pitch, OURS)
            self.create_subscription(Depth, 'sensors/depth', self.on_depth, OURS)
            self.get_logger().info('driver matched: relaying pitch and depth')

    def on_pitch(self, msg):
        imu = Imu()
        imu.header.stamp = msg.header.stamp
        imu.header.frame_id = 'imu_link'
        # ENU/FLU: yaw pi/2 is north, a nose-up pitch is negative about the left axis.
        x, y, z, w = Rotation.from_euler('ZYX', [math.pi / 2, -msg.theta, 0.0]).as_quat()
        imu.orientation.x, imu.orientation.y = float(x), float(y)
        imu.orientation.z, imu.orientation.w = float(z), float(w)
        var = msg.variance
        imu.orientation_covariance = [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var]
        imu.angular_velocity_covariance[0] = -1.0       # no rates, no accelerations
        imu.linear_acceleration_covariance[0] = -1.0
        self.imu_pub.publish(imu)
        self.published += 1

    def on_depth(self, msg):
        p = FluidPressure()
        p.header.stamp = msg.header.stamp
        p.header.frame_id = 'pressure_link'
        scale = self.density * G
        p.fluid_pressure = self.atmosphere + scale * msg.z
        p.variance = msg.variance * scale * scale
        self.pressure_pub.publish(p)
        self.published += 1


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--density', type=float, default=1025.0)
    parser.add_argument('--atmosphere', type=float, default=101325.0)
    args, ros_args = parser.parse_known_args()
    rclpy.init(args=[sys.argv[0]] + ros_args)
    node = SensorDriver(args.density, args.atmosphere)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        print(f'sensor_driver: published {node.published} messages', flush=True)
        destroy_nodes([node])
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
