"""``nav_msgs/Odometry`` of an estimate: what robot_localization and nav2 users read.

The pose is the position (x, 0, z) and the attitude (roll 0, pitch theta, heading 0: the
glide plane is map_ned's x-z plane) of base_link_frd in map_ned, the twist the body
velocity (v1, 0, v3) and (0, Omega2, 0) in base_link_frd (the child frame), each with its
6 x 6 covariance in the (x, y, z, rotation about x, y, z) order of the message, taken from
the estimate's covariance. The planar model has y = roll = yaw = v2 = Omega1 = Omega3 = 0
exactly, so their variances are 0 (as in ``estimate/velocity``).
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

    def fill(self, s, P, velocity_msg) -> Odometry:
        """The message of a state ``s`` (11, :data:`glider_dynamics.STATE_NAMES`) with
        covariance ``P`` (11 x 11), and ``velocity_msg``, the estimate's
        ``TwistWithCovarianceStamped`` (:func:`glider_ros.conversions.velocity_to_msg`,
        in the body frame): its stamp and twist are taken as they are."""
        msg = self.msg
        msg.header.stamp = velocity_msg.header.stamp
        pose = msg.pose.pose
        position = pose.position
        position.x, position.z = float(s[_X]), float(s[_Z])
        half = 0.5 * float(s[_THETA])
        orientation = pose.orientation
        orientation.y, orientation.w = math.sin(half), math.cos(half)
        cov = self._cov
        cov[_POSE_INDEX] = np.asarray(P, dtype=float)[_STATE_INDEX]
        msg.pose.covariance = cov.reshape(-1)
        msg.twist = velocity_msg.twist
        return msg


def odometry_to_msg(s, P, velocity, velocity_cov, t_ns: int, world_frame: str,
                    body_frame: str) -> Odometry:
    """A new ``nav_msgs/Odometry`` of a state ``s`` (11, :data:`glider_dynamics.STATE_NAMES`)
    with covariance ``P`` (11 x 11) and the body velocity ``(v1, v3, omega2)`` with its
    3 x 3 covariance; stamped ``t_ns`` [ns], ``header.frame_id = world_frame``,
    ``child_frame_id = body_frame`` (see :class:`OdometryMessage`)."""
    return OdometryMessage(world_frame, body_frame).fill(
        s, P, velocity_to_msg(velocity, velocity_cov, t_ns, body_frame))
