"""Interop, ROS-free parts: the QoS choice of the adaptive inputs against the DDS matching
rule, the standard-message conversions against independent answers (scipy's rotations,
the hydrostatic formula, the haversine distance), the odometry message."""

import itertools
import math

import numpy as np
import pytest

from glider_ros.input_qos import (
    BEST_EFFORT, RELIABLE, TRANSIENT_LOCAL, VOLATILE, advice, choose, mismatches)

NS = 1_000_000_000
POLICIES = list(itertools.product((RELIABLE, BEST_EFFORT), (TRANSIENT_LOCAL, VOLATILE)))
#: The DDS request/offer rule, written out: an offer matches when it is at least the
#: request in both policies.
MATCHES = {
    ((RELIABLE, TRANSIENT_LOCAL), (RELIABLE, TRANSIENT_LOCAL)): True,
    ((RELIABLE, VOLATILE), (RELIABLE, TRANSIENT_LOCAL)): False,
    ((BEST_EFFORT, TRANSIENT_LOCAL), (RELIABLE, TRANSIENT_LOCAL)): False,
    ((BEST_EFFORT, VOLATILE), (RELIABLE, TRANSIENT_LOCAL)): False,
    ((RELIABLE, TRANSIENT_LOCAL), (RELIABLE, VOLATILE)): True,
    ((RELIABLE, VOLATILE), (RELIABLE, VOLATILE)): True,
    ((BEST_EFFORT, TRANSIENT_LOCAL), (RELIABLE, VOLATILE)): False,
    ((BEST_EFFORT, VOLATILE), (RELIABLE, VOLATILE)): False,
    ((RELIABLE, TRANSIENT_LOCAL), (BEST_EFFORT, TRANSIENT_LOCAL)): True,
    ((RELIABLE, VOLATILE), (BEST_EFFORT, TRANSIENT_LOCAL)): False,
    ((BEST_EFFORT, TRANSIENT_LOCAL), (BEST_EFFORT, TRANSIENT_LOCAL)): True,
    ((BEST_EFFORT, VOLATILE), (BEST_EFFORT, TRANSIENT_LOCAL)): False,
    ((RELIABLE, TRANSIENT_LOCAL), (BEST_EFFORT, VOLATILE)): True,
    ((RELIABLE, VOLATILE), (BEST_EFFORT, VOLATILE)): True,
    ((BEST_EFFORT, TRANSIENT_LOCAL), (BEST_EFFORT, VOLATILE)): True,
    ((BEST_EFFORT, VOLATILE), (BEST_EFFORT, VOLATILE)): True,
}


def test_mismatches_follow_the_dds_rule():
    for (offered, requested), match in MATCHES.items():
        assert (not mismatches(offered, requested)) == match, (offered, requested)


@pytest.mark.parametrize('n', [0, 1, 2, 3])
def test_choose_is_the_strongest_request_every_offer_matches(n):
    preferred = (RELIABLE, TRANSIENT_LOCAL)
    for offers in itertools.product(POLICIES, repeat=n):
        chosen = choose(offers, preferred)
        assert all(MATCHES[(o, chosen)] for o in offers)
        stronger = [r for r in POLICIES if r != chosen and MATCHES[(chosen, r)] is False
                    and all(MATCHES[(o, r)] for o in offers)]
        assert stronger == [], (offers, chosen)
    assert choose([], preferred) == preferred


def test_choose_for_the_usual_drivers():
    from rclpy.qos import QoSProfile, qos_profile_sensor_data

    from glider_ros.inputs import qos_names
    from glider_ros.qos import DATA_QOS
    ours, default, sensor = (qos_names(q) for q in (DATA_QOS, QoSProfile(depth=10),
                                                    qos_profile_sensor_data))
    assert ours == (RELIABLE, TRANSIENT_LOCAL)
    assert default == (RELIABLE, VOLATILE) and sensor == (BEST_EFFORT, VOLATILE)
    assert choose([ours, ours], ours) == ours            # our graph: unchanged
    assert choose([ours, default], ours) == default
    assert choose([default, sensor], ours) == sensor
    assert choose([('system_default', 'unknown')], ours) == sensor  # unknown: the weaker


def test_advice_names_what_was_offered_and_the_fix():
    line = advice('/glider/sensors/pitch', [(BEST_EFFORT, VOLATILE)],
                  (RELIABLE, TRANSIENT_LOCAL), (BEST_EFFORT, VOLATILE))
    assert 'offers best_effort/volatile' in line and 'subscribing best_effort/volatile' in line
    assert 'DATA_QOS' in line
    stuck = advice('/t', [], (BEST_EFFORT, VOLATILE), None)
    assert 'not heard' in stuck and 'DATA_QOS' in stuck


# -- attitude -----------------------------------------------------------------------------------
def _angles(rng, n=200):
    return zip(rng.uniform(0, 2 * math.pi, n), rng.uniform(-1.5, 1.5, n),
               rng.uniform(-3.1, 3.1, n))


def test_ned_frd_quaternion_gives_scipys_zyx_euler_angles():
    from scipy.spatial.transform import Rotation

    from glider_estimator.standard_inputs import ned_euler
    rng = np.random.default_rng(3)
    for heading, pitch, roll in _angles(rng):
        q = Rotation.from_euler('ZYX', [heading, pitch, roll]).as_quat()   # x, y, z, w
        got = ned_euler(q, 'ned_frd')
        assert got == pytest.approx((roll, pitch, heading), abs=1e-9)


def test_enu_flu_quaternion_of_a_ros_driver():
    # REP-103: yaw counter-clockwise from east, a FLU body pitching nose-up turns
    # negatively about its left axis: (yaw_enu, pitch_flu, roll) = (pi/2 - heading,
    # -pitch, roll).
    from scipy.spatial.transform import Rotation

    from glider_estimator.standard_inputs import imu_attitude, ned_euler
    rng = np.random.default_rng(4)
    for heading, pitch, roll in _angles(rng):
        q = Rotation.from_euler('ZYX', [math.pi / 2 - heading, -pitch, roll]).as_quat()
        got = ned_euler(q, 'enu_flu')
        assert got[:2] == pytest.approx((roll, pitch), abs=1e-9)
        assert math.cos(got[2] - heading) == pytest.approx(1.0, abs=1e-12)
    # Nose 10 deg up, heading north: the pitch and its variance.
    q = Rotation.from_euler('ZYX', [math.pi / 2, -math.radians(10), 0]).as_quat()
    angles, var = imu_attitude(q, [1e-4, 0, 0, 0, 4e-6, 0, 0, 0, 9e-4])
    assert np.degrees(angles) == pytest.approx([0.0, 10.0, 0.0], abs=1e-9)
    assert var.tolist() == [1e-4, 4e-6, 9e-4]


def test_imu_without_orientation_or_covariance():
    from glider_estimator.standard_inputs import StandardInputError, imu_attitude
    with pytest.raises(StandardInputError, match='no orientation'):
        imu_attitude([0, 0, 0, 1], [-1.0] + [0.0] * 8)
    with pytest.raises(StandardInputError, match='unit quaternion'):
        imu_attitude([0, 0, 0, 0], [0.0] * 9)
    with pytest.raises(StandardInputError, match='finite'):
        imu_attitude([0, 0, 0, 1], [math.nan] + [0.0] * 8)
    _, var = imu_attitude([0, 0, 0, 1], [0.0] * 9, default_std=0.01)
    assert var.tolist() == pytest.approx([1e-4] * 3)


def test_an_imu_variance_left_at_zero_is_unknown_on_its_own():
    """An Imu whose orientation covariance gives the heading's variance but leaves roll and
    pitch at 0 (a driver that knows only its yaw uncertainty): the zero entries are unknown
    and take ``default_std``; before, the pitch variance stayed 0 and every such message
    was refused by the input checks (variance not > 0)."""
    from glider_estimator.standard_inputs import imu_attitude
    _, var = imu_attitude([0, 0, 0, 1], [0.0, 0, 0, 0, 0.0, 0, 0, 0, 3e-3], default_std=0.01)
    assert var.tolist() == pytest.approx([1e-4, 1e-4, 3e-3])
    _, var = imu_attitude([0, 0, 0, 1], [2e-6, 0, 0, 0, 5e-6, 0, 0, 0, 3e-3])
    assert var.tolist() == [2e-6, 5e-6, 3e-3]


# -- depth, fixes ---------------------------------------------------------------------------
def test_pressure_to_depth_inverts_the_hydrostatic_pressure():
    from glider_estimator.standard_inputs import (
        STANDARD_ATMOSPHERE, StandardInputError, pressure_to_depth)
    rho, g = 1027.0, 9.81
    for z in (0.0, 1.5, 30.0, 200.0):
        p = STANDARD_ATMOSPHERE + rho * g * z          # p = p_atm + rho g z
        depth, var = pressure_to_depth(p, (rho * g * 0.02) ** 2, rho)
        assert depth == pytest.approx(z, abs=1e-9) and var == pytest.approx(0.02 ** 2)
    # 1 dbar of sea water is about 1 m (0.99 m at 1025 kg/m^3).
    assert pressure_to_depth(STANDARD_ATMOSPHERE + 1e4, 0.0, 1025.0)[0] == \
        pytest.approx(0.9945, abs=1e-4)
    assert pressure_to_depth(2e5, 0.0, 1025.0, atmospheric_pressure=2e5,
                             default_std=0.05) == (0.0, pytest.approx(0.0025))
    with pytest.raises(StandardInputError):
        pressure_to_depth(math.inf, 0.0, 1025.0)


def _haversine(lat0, lon0, lat1, lon1, r=6_371_000.0):
    p0, p1, dl = math.radians(lat0), math.radians(lat1), math.radians(lon1 - lon0)
    a = math.sin((p1 - p0) / 2) ** 2 + math.cos(p0) * math.cos(p1) * math.sin(dl / 2) ** 2
    return 2 * r * math.asin(math.sqrt(a))


def test_navsatfix_projection_along_the_plane():
    from glider_estimator.standard_inputs import navsatfix_to_fix
    origin = (44.5, -63.5)
    cov = [4.0, 0.0, 0.0, 0.0, 9.0, 0.0, 0.0, 0.0, 25.0]    # east 2 m, north 3 m, up 5 m
    lat1 = origin[0] + 0.009                                  # about 1 km north
    x, var, north, east = navsatfix_to_fix(lat1, origin[1], cov, origin, 0.0)
    d_north = _haversine(*origin, lat1, origin[1])
    assert x == pytest.approx(d_north, rel=1e-6)
    assert (north, east, var) == (pytest.approx(x), pytest.approx(0.0), pytest.approx(9.0))
    lon1 = origin[1] + 0.0126                                 # about 1 km east
    x, var, north, east = navsatfix_to_fix(origin[0], lon1, cov, origin, math.pi / 2)
    d_east = _haversine(*origin, origin[0], lon1)
    assert x == pytest.approx(d_east, rel=1e-4)
    assert var == pytest.approx(4.0)
    # North-east of the origin on a plane heading 45 deg: the projection of both.
    x, var, _, _ = navsatfix_to_fix(lat1, lon1, cov, origin, math.pi / 4)
    assert x == pytest.approx((d_north + d_east) / math.sqrt(2), rel=1e-4)
    assert var == pytest.approx(0.5 * 4.0 + 0.5 * 9.0)
    _, unknown, _, _ = navsatfix_to_fix(lat1, lon1, cov, origin, 0.3, default_std=5.0,
                                        covariance_known=False)
    assert unknown == 25.0
    # DIAGONAL_KNOWN: the off-diagonal entries a driver left are not read (they were: the
    # variance along a 45 deg plane took the east-north term too).
    left = [4.0, 3.0, 0.0, 3.0, 9.0, 0.0, 0.0, 0.0, 25.0]
    _, full, _, _ = navsatfix_to_fix(lat1, lon1, left, origin, math.pi / 4)
    assert full == pytest.approx(0.5 * 4.0 + 0.5 * 9.0 + 3.0)              # KNOWN: all of it
    _, diagonal, _, _ = navsatfix_to_fix(lat1, lon1, left, origin, math.pi / 4,
                                         diagonal_only=True)
    assert diagonal == pytest.approx(0.5 * 4.0 + 0.5 * 9.0)


def test_navsatfix_across_the_antimeridian():
    """A fix 0.02 deg of longitude east of an origin at 179.99 deg (at -179.99 deg), or an
    origin given as 190 deg east (the config allows up to 360): 2.2 km east (before: 40 000
    km west)."""
    from glider_estimator.standard_inputs import navsatfix_to_fix
    cov = [4.0, 0.0, 0.0, 0.0, 9.0, 0.0, 0.0, 0.0, 25.0]
    d_east = _haversine(0.0, 179.99, 0.0, -179.99)
    for origin, lon in (((0.0, 179.99), -179.99), ((0.0, 190.0), -169.98)):
        x, _, north, east = navsatfix_to_fix(0.0, lon, cov, origin, math.pi / 2)
        assert east == pytest.approx(d_east, rel=1e-4) and x == pytest.approx(east)
        assert north == 0.0


def test_a_navsatfix_whose_longitude_is_no_position_is_refused():
    """A longitude beyond [-180, 360] deg (the range the origin takes) is no position: it is
    refused. Before, it was taken: as the first fix (no ``inputs.origin``) 1e308 deg became
    the origin, a later fix's x was then NaN, and that NaN raised out of the observer's
    next measurement callback."""
    from glider_estimator.standard_inputs import StandardInputError, navsatfix_to_fix
    cov = [4.0, 0.0, 0.0, 0.0, 9.0, 0.0, 0.0, 0.0, 25.0]
    for lon in (1e308, -1e308, 400.0, -180.5):
        with pytest.raises(StandardInputError, match='longitude'):
            navsatfix_to_fix(44.0, lon, cov, (44.0, -63.5))
    assert navsatfix_to_fix(44.0, 360.0, cov, (44.0, 0.0))[0] == pytest.approx(0.0)


def test_inputs_config_defaults_and_bad_values():
    from glider_estimator.standard_inputs import InputsConfig
    cfg = InputsConfig.from_parameters({})
    assert (cfg.attitude, cfg.depth, cfg.fix, cfg.imu_convention) == \
        ('native', 'native', 'native', 'enu_flu')
    assert cfg.replaced == set() and cfg.origin is None and cfg.problems == ()
    cfg = InputsConfig.from_parameters({
        'inputs.attitude': 'imu', 'inputs.depth': 'pressure', 'inputs.fix': 'navsatfix',
        'inputs.origin': [44.0, -63.0], 'inputs.plane_heading': 90.0, 'model': 'linear'})
    assert cfg.replaced == {'pitch', 'depth', 'position_fix'}
    assert cfg.origin == (44.0, -63.0) and cfg.plane_heading == pytest.approx(math.pi / 2)
    bad = InputsConfig.from_parameters({'inputs.attitude': 'gyro', 'inputs.origin': [95, 0],
                                        'inputs.water_density': -1.0})
    assert bad.attitude == 'native' and bad.origin is None and bad.water_density == 1025.0
    assert len(bad.problems) == 3
    from glider_ros.config import ConfigError
    with pytest.raises(ConfigError, match='inputs.depth'):
        InputsConfig.from_parameters({'inputs.depth': 'sonar'}, strict=True)


def test_a_bad_origin_parameter_is_named_for_what_is_wrong():
    """The origin's problem names the coordinate at fault: a longitude of 400 deg was
    reported as a latitude outside [-90, 90]; half an origin (one NaN) was silently the
    first fix's."""
    from glider_estimator.standard_inputs import InputsConfig
    lon = InputsConfig.from_parameters({'inputs.origin': [44.5, 400.0]})
    assert lon.origin is None
    assert [p for p in lon.problems if 'longitude must be in [-180, 360] deg' in p]
    assert not [p for p in lon.problems if 'latitude' in p]
    lat = InputsConfig.from_parameters({'inputs.origin': [95.0, 0.0]})
    assert [p for p in lat.problems if 'latitude must be in [-90, 90] deg' in p]
    half = InputsConfig.from_parameters({'inputs.origin': [44.5, math.nan]})
    assert half.origin is None and len(half.problems) == 1
    assert 'inputs.origin' in half.problems[0]
    assert InputsConfig.from_parameters({}).problems == ()


def test_a_water_density_parameter_that_is_no_water_density_is_a_problem():
    """``inputs.water_density`` is checked as a density on ``sensors/density`` is (500 to
    2000 kg/m^3): 1.025 (g/cm^3 by mistake) made every depth 1000 times too deep, each one
    then refused as out of range; now it is a parameter problem and 1025 is used."""
    from glider_estimator.standard_inputs import InputsConfig
    cfg = InputsConfig.from_parameters({'inputs.water_density': 1.025})
    assert cfg.water_density == 1025.0 and len(cfg.problems) == 1
    assert cfg.problems[0].startswith('inputs.water_density=1.025')
    assert InputsConfig.from_parameters({'inputs.water_density': 1000.0}).problems == ()


# -- odometry ---------------------------------------------------------------------------------
def test_odometry_message_of_an_estimate():
    from scipy.spatial.transform import Rotation

    from glider_dynamics import IX, STATE_NAMES
    from glider_ros.odometry import odometry_to_msg
    rng = np.random.default_rng(5)
    s = rng.normal(size=len(STATE_NAMES))
    A = rng.normal(size=(11, 11))
    P = A @ A.T
    v, Pv = np.array([0.3, 0.02, -0.01]), np.diag([1e-4, 2e-4, 3e-4])
    msg = odometry_to_msg(s, P, v, Pv, 12_345_000_000, 'map_ned', 'base_link_frd')
    assert (msg.header.frame_id, msg.child_frame_id) == ('map_ned', 'base_link_frd')
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345_000_000)
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    assert (p.x, p.y, p.z) == (s[IX['x']], 0.0, s[IX['z']])
    expected = Rotation.from_euler('ZYX', [0.0, s[IX['theta']], 0.0]).as_quat()
    assert [o.x, o.y, o.z, o.w] == pytest.approx(expected.tolist(), abs=1e-12)
    cov = np.asarray(msg.pose.covariance).reshape(6, 6)
    idx = [IX['x'], IX['z'], IX['theta']]
    assert cov[np.ix_((0, 2, 4), (0, 2, 4))] == pytest.approx(P[np.ix_(idx, idx)])
    assert cov[1].tolist() == [0.0] * 6 and cov[:, 5].tolist() == [0.0] * 6
    t = msg.twist.twist
    assert (t.linear.x, t.linear.z, t.angular.y) == (0.3, 0.02, -0.01)
    assert np.asarray(msg.twist.covariance).reshape(6, 6)[4, 4] == 3e-4


def test_odometry_of_a_navigating_estimate_is_the_navigators_pose():
    """Navigating, the odometry's pose is the navigator's position (north, east) and the
    attitude (heading, pitch, roll) in map_ned, with their variances; before, it was the
    planar (x, 0, z) with the pitch alone: the distance along the glide plane given as
    map_ned's north, whatever the course."""
    from scipy.spatial.transform import Rotation

    from glider_dynamics import IX, STATE_NAMES
    from glider_ros.odometry import odometry_to_msg
    rng = np.random.default_rng(8)
    s = rng.normal(size=len(STATE_NAMES))
    A = rng.normal(size=(11, 11))
    P = A @ A.T
    horizontal = (120.0, -45.0, 9.0, math.radians(250.0), 4e-4, math.radians(5.0), 1e-4)
    msg = odometry_to_msg(s, P, np.array([0.3, 0.02, -0.01]), np.eye(3) * 1e-4, 5 * NS,
                          'map_ned', 'base_link_frd', horizontal)
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    assert (p.x, p.y, p.z) == (120.0, -45.0, s[IX['z']])
    expected = Rotation.from_euler('ZYX', [horizontal[3], s[IX['theta']], horizontal[5]])
    got = Rotation.from_quat([o.x, o.y, o.z, o.w])
    assert (got.inv() * expected).magnitude() == pytest.approx(0.0, abs=1e-12)
    cov = np.asarray(msg.pose.covariance).reshape(6, 6)
    zt = [IX['z'], IX['theta']]
    assert cov[np.ix_((2, 4), (2, 4))] == pytest.approx(P[np.ix_(zt, zt)])
    assert np.diag(cov).tolist() == pytest.approx(
        [9.0, 9.0, P[IX['z'], IX['z']], 1e-4, P[IX['theta'], IX['theta']], 4e-4])
    off = cov - np.diag(np.diag(cov))
    off[2, 4] = off[4, 2] = 0.0
    assert not off.any()


def test_a_refilled_odometry_message_equals_a_new_one():
    from glider_ros.conversions import velocity_to_msg
    from glider_ros.odometry import OdometryMessage, odometry_to_msg
    rng = np.random.default_rng(6)
    template = OdometryMessage('map_ned', 'base_link_frd')
    for k in range(3):
        s, A = rng.normal(size=11), rng.normal(size=(11, 11))
        v, B = rng.normal(size=3), rng.normal(size=(3, 3))
        t_ns = 10 ** 9 * k + 7
        filled = template.fill(s, A @ A.T, velocity_to_msg(v, B @ B.T, t_ns, 'base_link_frd'))
        assert filled == odometry_to_msg(s, A @ A.T, v, B @ B.T, t_ns, 'map_ned',
                                         'base_link_frd')


class _FakeNode:
    """What InputSubscriptions uses of a node, recorded (no rclpy.init, no DDS)."""

    def __init__(self):
        import types
        self.offers, self.destroyed, self.lines, self.timers = [], [], [], []
        self._types = types

    def create_subscription(self, msg_type, topic, callback, qos, event_callbacks=None):
        return self._types.SimpleNamespace(topic_name='/glider/' + topic, qos=qos,
                                           events=event_callbacks)

    def destroy_subscription(self, sub):
        self.destroyed.append(sub)

    def create_timer(self, period, callback, clock=None):
        node = self

        class Timer:
            canceled = False

            def cancel(self):
                self.canceled = True

            def is_canceled(self):
                return self.canceled

            def reset(self):
                self.canceled = False

            def tick(self):
                callback()
        node.timers.append(Timer())
        return node.timers[-1]

    def get_publishers_info_by_topic(self, topic):
        return [self._types.SimpleNamespace(qos_profile=q) for q in self.offers]

    def get_logger(self):
        return self._types.SimpleNamespace(warning=self.lines.append)


def test_input_subscriptions_relax_once_log_once_and_never_tighten():
    from rclpy.qos import QoSProfile, qos_profile_sensor_data

    from glider_ros.inputs import MAX_TRIES, InputSubscriptions
    from glider_ros.qos import DATA_QOS
    node = _FakeNode()
    inputs = InputSubscriptions(node)
    item = inputs.subscribe(object, 'sensors/pitch', print, DATA_QOS)
    first = item.subscription
    # A default-QoS driver appears: relaxed to reliable/volatile on the timer's tick.
    node.offers = [DATA_QOS, QoSProfile(depth=10)]
    first.events.incompatible_qos(None)
    assert item.subscription is first and not node.destroyed    # not inside the event
    node.timers[0].tick()
    assert node.destroyed == [first] and item.requested == (RELIABLE, VOLATILE)
    assert item.subscription.qos.depth == DATA_QOS.depth and inputs.switches == 1
    assert len(node.lines) == 1 and 'subscribing reliable/volatile' in node.lines[0]
    assert node.timers[0].is_canceled()
    # Then a sensor-data one: best effort.
    node.offers.append(qos_profile_sensor_data)
    item.subscription.events.incompatible_qos(None)
    assert not node.timers[0].is_canceled() and len(node.timers) == 1
    node.timers[0].tick()
    assert item.requested == (BEST_EFFORT, VOLATILE) and inputs.switches == 2
    assert inputs.relaxed() == {'/glider/sensors/pitch': (BEST_EFFORT, VOLATILE)}
    # An event with nothing weaker in the graph (the publisher left, or our publishers
    # only): waits for the graph, then says once that it is not heard; never tightens.
    node.offers = [DATA_QOS]
    for _ in range(2):
        item.subscription.events.incompatible_qos(None)
        for _ in range(MAX_TRIES + 1):
            node.timers[0].tick()
    assert item.requested == (BEST_EFFORT, VOLATILE) and inputs.switches == 2
    assert len(node.lines) == 3 and 'not heard' in node.lines[2]
