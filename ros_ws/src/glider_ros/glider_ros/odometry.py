"""``nav_msgs/Odometry`` of an estimate: what robot_localization and nav2 users read.

The pose is the position (x, 0, z) and the attitude (roll 0, pitch theta, heading 0: the
glide plane is map_ned's x-z plane) of base_link_frd in map_ned, the twist the body
velocity (v1, 0, v3) and (0, Omega2, 0) in base_link_frd (the child frame), each with its
6 x 6 covariance in the (x, y, z, rotation about x, y, z) order of the message, taken from
the estimate's covariance. The planar model has y = roll = yaw = v2 = Omega1 = Omega3 = 0
exactly, so their variances are 0 (as in ``estimate/velocity``).

Navigating (``navigation.enabled``), the glide plane is not map_ned's x-z plane: the pose is
then the navigator's position (north, east) with the estimate's z, and the attitude
(heading, theta, roll) as ZYX Euler angles, each with its variance (``horizontal``).
"""

import math

import numpy as np
from nav_msgs.msg import Odometry

from glider_dynamics import IX
from glider_ros.conversions import velocity_to_msg

#: The state entries of the pose: x, z, theta -> rows 0, 2, 4 of the pose covariance.
_X, _Z, _THETA = IX['x'], IX['z'], IX['theta']
_STATE_INDEX = np.ix_((_X, _Z, _THETA), (_X, _Z, _THETA))
_POSE_INDEX = np.ix_((0, 2, 4), (0, 2, 4))
_ZT_STATE = np.ix_((_Z, _THETA), (_Z, _THETA))
_ZT_POSE = np.ix_((2, 4), (2, 4))


class OdometryMessage:
    """One ``nav_msgs/Odometry`` refilled for each estimate (building the nested message
    anew costs several times the publish; a published message may be refilled, rclpy
    serializes it in ``publish``).

    Parameters
    ----------
    world_frame, body_frame : str
        ``header.frame_id`` and ``child_frame_id``.
    """

    def __init__(self, world_frame: str, body_frame: str):
        self.msg = Odometry()
        self.msg.header.frame_id = world_frame
        self.msg.child_frame_id = body_frame
        self._cov = np.zeros((6, 6))

    def fill(self, s, P, velocity_msg, horizontal=None) -> Odometry:
        """The message of a state ``s`` (11, :data:`glider_dynamics.STATE_NAMES`) with
        covariance ``P`` (11 x 11), and ``velocity_msg``, the estimate's
        ``TwistWithCovarianceStamped`` (:func:`glider_ros.conversions.velocity_to_msg`,
        in the body frame): its stamp and twist are taken as they are.

        ``horizontal``: a navigating observer's ``(north, east, variance, heading,
        heading_variance, roll, roll_variance)`` [m, m^2, rad, rad^2]
        (:meth:`glider_estimator.navigation.Navigator.pose`), the pose's position and
        attitude then (see the module docstring); None: the planar pose."""
        msg = self.msg
        msg.header.stamp = velocity_msg.header.stamp
        pose = msg.pose.pose
        position = pose.position
        orientation = pose.orientation
        cov = self._cov
        half = 0.5 * float(s[_THETA])
        if horizontal is None:
            position.x, position.z = float(s[_X]), float(s[_Z])
            orientation.y, orientation.w = math.sin(half), math.cos(half)
            cov[_POSE_INDEX] = np.asarray(P, dtype=float)[_STATE_INDEX]
        else:
            north, east, var, heading, var_heading, roll, var_roll = (
                float(v) for v in horizontal)
            position.x, position.y, position.z = north, east, float(s[_Z])
            # q = q_z(heading) q_y(theta) q_x(roll)
            cy, sy = math.cos(0.5 * heading), math.sin(0.5 * heading)
            cp, sp = math.cos(half), math.sin(half)
            cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
            orientation.x = sr * cp * cy - cr * sp * sy
            orientation.y = cr * sp * cy + sr * cp * sy
            orientation.z = cr * cp * sy - sr * sp * cy
            orientation.w = cr * cp * cy + sr * sp * sy
            cov.fill(0.0)
            cov[0, 0] = cov[1, 1] = var
            cov[_ZT_POSE] = np.asarray(P, dtype=float)[_ZT_STATE]
            cov[3, 3], cov[5, 5] = var_roll, var_heading
        msg.pose.covariance = cov.reshape(-1)
        msg.twist = velocity_msg.twist
        return msg


def odometry_to_msg(s, P, velocity, velocity_cov, t_ns: int, world_frame: str,
                    body_frame: str, horizontal=None) -> Odometry:
    """A new ``nav_msgs/Odometry`` of a state ``s`` (11, :data:`glider_dynamics.STATE_NAMES`)
    with covariance ``P`` (11 x 11) and the body velocity ``(v1, v3, omega2)`` with its
    3 x 3 covariance; stamped ``t_ns`` [ns], ``header.frame_id = world_frame``,
    ``child_frame_id = body_frame``; ``horizontal``: navigating, the navigator's pose (see
    :meth:`OdometryMessage.fill`)."""
    return OdometryMessage(world_frame, body_frame).fill(
        s, P, velocity_to_msg(velocity, velocity_cov, t_ns, body_frame), horizontal)
