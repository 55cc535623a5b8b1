"""Message <-> array conversions: pure functions, no rclpy.init()."""

import math

import numpy as np
import pytest

from glider_msgs.msg import ActuatorCommand, GliderState, MovingMass, Pitch
from glider_ros.conversions import (
    SENSOR_MESSAGES, BadMessageError, command_to_msg, glide_path_to_msg, measurement_to_msg,
    msg_to_command, msg_to_glide_path, msg_to_measurement, msg_to_state, ns_to_time,
    state_to_msg, time_to_ns, velocity_to_msg)


def test_time_round_trip():
    for t in (0, 1, 999_999_999, 1_000_000_000, 123_456_789_012):
        assert time_to_ns(ns_to_time(t)) == t


def test_state_round_trip_with_covariance():
    rng = np.random.default_rng(11)
    s = rng.normal(size=11)
    P = rng.normal(size=(11, 11))
    msg = state_to_msg(s, 5_100_000_000, 'map_ned', P)
    assert isinstance(msg, GliderState) and msg.header.frame_id == 'map_ned'
    assert msg.theta == s[2] and msg.mb == s[10]
    t, s2, P2 = msg_to_state(msg)
    assert t == 5_100_000_000 and np.array_equal(s, s2) and np.array_equal(P, P2)
    assert msg_to_state(state_to_msg(s, 0, ''))[2] is None


def test_bad_state_and_command_are_refused():
    msg = state_to_msg(np.zeros(11), 0, '')
    msg.v1 = math.nan
    with pytest.raises(BadMessageError):
        msg_to_state(msg)
    msg = state_to_msg(np.zeros(11), 0, '')
    msg.covariance = [1.0] * 7
    with pytest.raises(BadMessageError, match='121'):
        msg_to_state(msg)
    cmd = ActuatorCommand(u1=math.inf)
    with pytest.raises(BadMessageError):
        msg_to_command(cmd)


@pytest.mark.parametrize('sensor', sorted(SENSOR_MESSAGES))
def test_measurements_round_trip(sensor):
    n = len(SENSOR_MESSAGES[sensor][1])
    values, variances = np.arange(1.0, n + 1), np.full(n, 0.01)
    msg = measurement_to_msg(sensor, values, variances, 42, 'base_link_frd')
    t, v2, r2 = msg_to_measurement(sensor, msg)
    assert t == 42 and np.array_equal(values, v2) and np.array_equal(variances, r2)


def test_bad_measurements_are_refused():
    with pytest.raises(BadMessageError):
        msg_to_measurement('pitch', Pitch(theta=math.nan, variance=1e-6))
    with pytest.raises(BadMessageError, match='variance'):
        msg_to_measurement('moving_mass', MovingMass(rp1=0.0, rp3=0.0, variance_rp1=-1.0,
                                                     variance_rp3=1.0))


def test_command_and_glide_path_round_trip():
    t, u = msg_to_command(command_to_msg([0.1, -0.2, 0.003], 7, 'base_link_frd'))
    assert t == 7 and u.tolist() == [0.1, -0.2, 0.003]
    assert msg_to_glide_path(glide_path_to_msg(-0.5, 0.3, 0.04)) == (-0.5, 0.3, 0.04)
    bad = glide_path_to_msg(-0.5, math.nan, 0.04)
    with pytest.raises(BadMessageError):
        msg_to_glide_path(bad)
    # A mode neither GLIDE nor FLOAT (a newer sender's, or garbage) was flown as a GLIDE by
    # the controller and linearized about by the observer.
    unknown = glide_path_to_msg(-0.5, 0.3, 0.04)
    unknown.mode = 7
    with pytest.raises(BadMessageError, match='glide path mode 7: neither GLIDE'):
        msg_to_glide_path(unknown)


def test_velocity_message_layout():
    C = np.array([[1.0, 0.1, 0.2], [0.1, 2.0, 0.3], [0.2, 0.3, 3.0]])
    msg = velocity_to_msg([0.29, 0.03, -0.01], C, 9, 'base_link_frd')
    tw = msg.twist.twist
    assert (tw.linear.x, tw.linear.y, tw.linear.z) == (0.29, 0.0, 0.03)
    assert (tw.angular.x, tw.angular.y, tw.angular.z) == (0.0, -0.01, 0.0)
    cov = np.array(msg.twist.covariance).reshape(6, 6)
    assert cov[0, 0] == 1.0 and cov[2, 2] == 2.0 and cov[4, 4] == 3.0
    assert cov[0, 2] == 0.1 and cov[2, 4] == 0.3 and cov[1, 1] == 0.0
