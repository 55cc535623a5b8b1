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
_POSE_STATES = [IX['x'], IX['z'], IX['theta']]
_POSE_INDEX = np.ix_((0, 2, 4), (0, 2, 4))


def pitch_quaternion(theta: float) -> tuple:
    """``(x, y, z, w)`` of a rotation by ``theta`` [rad] about the y axis."""
    return 0.0, math.sin(0.5 * theta), 0.0, math.cos(0.5 * theta)


def odometry_to_msg(s, P, velocity, velocity_cov, t_ns: int, world_frame: str,
                    body_frame: str) -> Odometry:
    """``nav_msgs/Odometry`` of a state ``s`` (11, :data:`glider_dynamics.STATE_NAMES`)
    with covariance ``P`` (11 x 11) and the body velocity ``(v1, v3, omega2)`` with its
    3 x 3 covariance; stamped ``t_ns`` [ns], ``header.frame_id = world_frame``,
    ``child_frame_id = body_frame``."""
    msg = Odometry()
    twist = velocity_to_msg(velocity, velocity_cov, t_ns, body_frame)
    msg.header.stamp = twist.header.stamp
    msg.header.frame_id = world_frame
    msg.child_frame_id = body_frame
    s = np.asarray(s, dtype=float)
    pose = msg.pose.pose
    pose.position.x, pose.position.z = float(s[IX['x']]), float(s[IX['z']])
    o = pose.orientation
    o.x, o.y, o.z, o.w = pitch_quaternion(float(s[IX['theta']]))
    cov = np.zeros((6, 6))
    cov[_POSE_INDEX] = np.asarray(P, dtype=float)[np.ix_(_POSE_STATES, _POSE_STATES)]
    msg.pose.covariance = cov.reshape(-1)
    msg.twist = twist.twist
    return msg
