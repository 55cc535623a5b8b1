"""Pure conversions between glider_msgs messages and numpy arrays (no rclpy.init needed).

Times are integer nanoseconds. States are the 11-entry arrays of glider_dynamics, in the
field order of ``glider_msgs/GliderState``.

They run for every message of the lockstep graph, so the arrays go into the messages in
the forms the generated setters take without checking element by element (``array.array``
for sequences, float64 numpy arrays for fixed-size arrays): the same values, cheaper.
"""

import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistWithCovarianceStamped
from glider_msgs.msg import (
    ActuatorCommand, Ballast, Depth, GlidePath, GliderState, Heading, MovingMass, Pitch, Roll)

from glider_dynamics import STATE_NAMES
from glider_ros.validation import SENSOR_QUANTITIES, not_finite

NS = 1_000_000_000
#: The fields of ``glider_msgs/GliderState`` that hold the state: the model's state names.
STATE_FIELDS = STATE_NAMES

#: Message type and (value, variance) fields of each sensor.
SENSOR_MESSAGES = {
    'pitch': (Pitch, SENSOR_QUANTITIES['pitch'], ('variance',)),
    'moving_mass': (MovingMass, SENSOR_QUANTITIES['moving_mass'],
                    ('variance_rp1', 'variance_rp3')),
    'ballast': (Ballast, SENSOR_QUANTITIES['ballast'], ('variance',)),
    'depth': (Depth, SENSOR_QUANTITIES['depth'], ('variance',)),
    'heading': (Heading, SENSOR_QUANTITIES['heading'], ('variance',)),
    'roll': (Roll, SENSOR_QUANTITIES['roll'], ('variance',)),
}


class BadMessageError(ValueError):
    """A message holds a non-finite, negative-variance or otherwise unusable value."""


def ns_to_time(t_ns):
    """``builtin_interfaces/Time`` of an integer time [ns] (>= 0)."""
    t_ns = int(t_ns)
    return Time(sec=t_ns // NS, nanosec=t_ns % NS)


def time_to_ns(stamp):
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


def _stamp(msg, t_ns, frame_id):
    t_ns = int(t_ns)
    header = msg.header
    stamp = header.stamp            # filled in place: cheaper than a new Time
    stamp.sec, stamp.nanosec = t_ns // NS, t_ns % NS
    header.frame_id = frame_id
    return msg


def state_to_msg(s, t_ns, frame_id, covariance=None):
    """``GliderState`` of a state array; ``covariance`` (11 x 11) for an estimate."""
    msg = _stamp(GliderState(), t_ns, frame_id)
    for name, value in zip(STATE_FIELDS, np.asarray(s, dtype=float).tolist()):
        setattr(msg, name, value)
    if covariance is not None:
        cov = array.array('d')
        cov.frombytes(np.ascontiguousarray(covariance, dtype=np.float64).tobytes())
        msg.covariance = cov
    return msg


def msg_to_state(msg):
    """``(t_ns, s, P)`` of a ``GliderState``; P is None when the covariance is empty.

    Raises
    ------
    BadMessageError
        On a non-finite value or a covariance that is not empty or 11 x 11.
    """
    values = [getattr(msg, name) for name in STATE_FIELDS]
    if not all(map(math.isfinite, values)):
        raise BadMessageError(f'state has non-finite values: {values}')
    s = np.array(values, dtype=float)
    cov = np.asarray(msg.covariance, dtype=float)
    if cov.size == 0:
        P = None
    elif cov.size == len(STATE_FIELDS) ** 2 and np.isfinite(cov).all():
        P = cov.reshape(len(STATE_FIELDS), len(STATE_FIELDS))
    else:
        raise BadMessageError(f'covariance must be empty or 121 finite values '
                              f'(got {cov.size})')
    return time_to_ns(msg.header.stamp), s, P


def measurement_to_msg(sensor, values, variances, t_ns, frame_id):
    """Sensor message of ``sensor`` (a key of :data:`SENSOR_MESSAGES`)."""
    cls, fields, var_fields = SENSOR_MESSAGES[sensor]
    msg = _stamp(cls(), t_ns, frame_id)
    for name, value in zip(fields, values):
        setattr(msg, name, float(value))
    for name, value in zip(var_fields, variances):
        setattr(msg, name, float(value))
    return msg


def msg_to_measurement(sensor, msg, check: bool = True):
    """``(t_ns, values, variances)`` of a sensor message; with ``check=False`` as they are,
    for a node whose :class:`glider_ros.validation.InputGuard` judges them (it refuses the
    same, and knows the same message sent again).

    Raises
    ------
    BadMessageError
        With ``check``, on non-finite values or variances that are not finite and > 0.
    """
    _, fields, var_fields = SENSOR_MESSAGES[sensor]
    values = [getattr(msg, name) for name in fields]
    variances = [getattr(msg, name) for name in var_fields]
    bad = not_finite(sensor, values, variances) if check else None
    if bad is not None:
        raise BadMessageError(bad.message)
    return (time_to_ns(msg.header.stamp), np.array(values, dtype=float),
            np.array(variances, dtype=float))


def command_to_msg(u, t_ns, frame_id, turn=None, hold=None):
    """``ActuatorCommand`` of ``u = (u1, u3, u4)`` [N, N, kg/s], the turning settings
    ``turn = (roll_angle, rudder)`` [rad] (default 0) and the mass hold ``hold = (rp1,
    rp3)`` [m] (``mass_mode`` HOLD; default None: FORCE)."""
    msg = _stamp(ActuatorCommand(), t_ns, frame_id)
    msg.u1, msg.u3, msg.u4 = (float(v) for v in u)
    if turn is not None:
        msg.roll_angle, msg.rudder = float(turn[0]), float(turn[1])
    if hold is not None:
        msg.mass_mode = ActuatorCommand.HOLD
        msg.rp1, msg.rp3 = float(hold[0]), float(hold[1])
    return msg


def msg_to_hold(msg):
    """The mass hold ``(rp1, rp3)`` [m] of an ``ActuatorCommand`` (``mass_mode`` HOLD), or
    None (FORCE: u1 and u3 drive the mass).

    Raises
    ------
    BadMessageError
        On an unknown mode or a non-finite position.
    """
    mode = int(msg.mass_mode)
    if mode == ActuatorCommand.FORCE:
        return None
    if mode != ActuatorCommand.HOLD:
        raise BadMessageError(f'unknown mass_mode {mode} (FORCE=0, HOLD=1)')
    hold = (float(msg.rp1), float(msg.rp3))
    if not (math.isfinite(hold[0]) and math.isfinite(hold[1])):
        raise BadMessageError(f'mass hold is not finite: {list(hold)}')
    return hold


def msg_to_turn(msg):
    """``(roll_angle, rudder)`` [rad] of an ``ActuatorCommand``.

    Raises
    ------
    BadMessageError
        On a non-finite angle.
    """
    turn = (float(msg.roll_angle), float(msg.rudder))
    if not (math.isfinite(turn[0]) and math.isfinite(turn[1])):
        raise BadMessageError(f'turn settings are not finite: {list(turn)}')
    return turn


def msg_to_command(msg):
    """``(t_ns, u)`` of an ``ActuatorCommand``.

    Raises
    ------
    BadMessageError
        On a non-finite component.
    """
    u = [msg.u1, msg.u3, msg.u4]
    if not all(map(math.isfinite, u)):
        raise BadMessageError(f'command has non-finite values: {u}')
    return time_to_ns(msg.header.stamp), np.array(u, dtype=float)


def glide_path_to_msg(xi_d, v_d, rp3_d, t_ns=0, frame_id=''):
    """``GlidePath`` of a glide angle [rad], speed [m/s] and r_p3 [m]."""
    msg = _stamp(GlidePath(), t_ns, frame_id)
    msg.xi_d, msg.v_d, msg.rp3_d = float(xi_d), float(v_d), float(rp3_d)
    return msg


def msg_to_glide_path(msg):
    """``(xi_d, v_d, rp3_d)`` of a ``GlidePath``.

    Raises
    ------
    BadMessageError
        On a non-finite field, or a ``mode`` that is neither GLIDE nor FLOAT (it was flown
        as a GLIDE).
    """
    if msg.mode not in (GlidePath.GLIDE, GlidePath.FLOAT):
        raise BadMessageError(f'glide path mode {msg.mode}: neither GLIDE ({GlidePath.GLIDE}) '
                              f'nor FLOAT ({GlidePath.FLOAT})')
    values = (msg.xi_d, msg.v_d, msg.rp3_d)
    if not all(math.isfinite(v) for v in values):
        raise BadMessageError(f'glide path has non-finite values: {list(values)}')
    return values


def velocity_to_msg(velocity, covariance, t_ns, frame_id):
    """``TwistWithCovarianceStamped`` in the body frame from ``(v1, v3, omega2)``.

    linear.x = v1, linear.z = v3, angular.y = Omega2. The planar model has v2 = Omega1 =
    Omega3 = 0 exactly, so their variances are 0.
    """
    msg = TwistWithCovarianceStamped()
    _stamp(msg, t_ns, frame_id)
    v1, v3, w = (float(v) for v in velocity)
    msg.twist.twist.linear.x = v1
    msg.twist.twist.linear.z = v3
    msg.twist.twist.angular.y = w
    cov = np.zeros((6, 6))
    cov[_TWIST_INDEX] = np.asarray(covariance, dtype=float)
    msg.twist.covariance = cov.reshape(-1)
    return msg


#: linear.x, linear.z, angular.y in the 6 x 6 twist covariance.
_TWIST_INDEX = np.ix_((0, 2, 4), (0, 2, 4))


def diagnostics_to_msg(name, hardware_id, level, message, values, t_ns):
    """``diagnostic_msgs/DiagnosticArray`` with one status: ``level`` (0 OK, 1 WARN,
    2 ERROR), a one-line ``message`` and ``values`` ({key: str}), stamped ``t_ns``."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    status = DiagnosticStatus(name=name, hardware_id=hardware_id, level=bytes([int(level)]),
                              message=message)
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = ns_to_time(max(int(t_ns), 0))
    return msg
