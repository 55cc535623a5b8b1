"""The flight observer's refusals (docs/real_gliders.md): its time rules, depth range and
step limits in the core, and the node's stamp, frame and duplicate checks. A bad input is
refused with a ValueError (the node: counted and logged), and the estimate is the one the
flight without it gives: nothing taken is lost, no input holds the filter in a prediction,
and no single stamp leaves it stuck."""

import math

import numpy as np
import pytest

NS = 1_000_000_000
T0 = 1_400_000_000 * NS          # a log's epoch
PITCH, VOLUME, RHO = -0.45, -2.0e-4, 1004.0
RATE = 0.167                    # [m/s] the shipped Slocum's steady depth rate at these inputs


def observer(**params):
    from glider_estimator.flight import FlightObserverConfig
    return FlightObserverConfig.from_parameters(params, strict=True).build()


def feed(obs, k, z=None, skip=()):
    """Sample ``k`` of a steady dive at 1 Hz: inputs, then the depth (RATE down from 2 m).
    Returns the innovation."""
    t = T0 + k * NS
    if 'inputs' not in skip:
        obs.set_pitch(t, PITCH)
        obs.set_buoyancy_change(t, VOLUME)
        obs.set_density(t, RHO)
    return obs.update_depth(t, 2.0 + RATE * k if z is None else z, 1e-4)


def offer(obs, k, z=None):
    """Sample ``k`` as a node gives it: the inputs it refuses are left out, then the depth;
    returns the core's innovation."""
    t = T0 + k * NS
    for setter, value in ((obs.set_pitch, PITCH), (obs.set_buoyancy_change, VOLUME),
                          (obs.set_density, RHO)):
        try:
            setter(t, value)
        except ValueError:
            pass
    return obs.update_depth(t, 2.0 + RATE * k if z is None else z, 1e-4)


def flight(n, bad=None):
    """The estimates (x, P) after each of ``n`` samples; ``bad(obs, k)`` is called before
    each sample after the first and must raise ValueError each time (it is refused)."""
    obs = observer()
    out = []
    for k in range(n):
        if bad is not None and k:
            with pytest.raises(ValueError):
                bad(obs, k)
        feed(obs, k)
        out.append((obs.x, obs.P))
    return obs, out


def same(a, b):
    for (x1, P1), (x2, P2) in zip(a, b):
        np.testing.assert_array_equal(x1, x2)
        np.testing.assert_array_equal(P1, P2)


def test_refused_depths_and_inputs_change_nothing():
    """A depth stamped far before the estimate, older than it, at its stamp again or
    outside the envelope, and inputs older than their last sample, far from the estimate
    or out of range: each refused, and the flight is bit for bit the one without them."""
    _, clean = flight(40)
    cases = {
        'depth stamped 0': lambda o, k: o.update_depth(0, 10.0),
        'depth older': lambda o, k: o.update_depth(o.t_ns - NS // 2, 10.0),
        'depth again': lambda o, k: o.update_depth(o.t_ns, 5.0),
        'depth beyond the envelope': lambda o, k: o.update_depth(T0 + k * NS, 1e6),
        'depth above the surface': lambda o, k: o.update_depth(T0 + k * NS, -500.0),
        'depth not a number': lambda o, k: o.update_depth(T0 + k * NS, math.nan),
        'pitch older than the last': lambda o, k: o.set_pitch(T0 + k * NS - 3 * NS // 2, 0.3),
        'pitch far ahead': lambda o, k: o.set_pitch(T0 + (k + 700) * NS, 0.3),
        'pitch out of range': lambda o, k: o.set_pitch(T0 + k * NS, 2.0),
        'volume stamped 0': lambda o, k: o.set_buoyancy_change(0, 1e-3),
        'density out of range': lambda o, k: o.set_density(T0 + k * NS, 5000.0),
    }
    for name, bad in cases.items():
        _, got = flight(40, bad)
        same(got, clean)


def test_late_input_holds_from_the_estimate_and_keeps_the_newer_ones():
    """An input older than the estimate but newer than its last sample holds from the
    estimate's time on; one older than the last is refused and deletes nothing (the
    newer samples used to be dropped for it)."""
    obs = observer()
    for k in range(10):
        feed(obs, k)
    obs.update_depth(T0 + 10 * NS + NS // 2, 2.0 + 10.5 * RATE, 1e-4)   # pitch not yet
    obs.set_pitch(T0 + 10 * NS, -0.40)         # late, but newer than the last pitch
    assert obs.pitch() == -0.40
    obs.set_pitch(obs.t_ns + NS, -0.42)
    obs.set_pitch(obs.t_ns + 2 * NS, -0.43)
    with pytest.raises(ValueError, match='older than the last pitch'):
        obs.set_pitch(obs.t_ns + NS // 2, 0.3)
    obs.set_buoyancy_change(obs.t_ns + 3 * NS, VOLUME)
    obs.update_depth(obs.t_ns + 3 * NS, 2.0 + 13.5 * RATE, 1e-4)
    assert obs.pitch() == -0.43


def test_a_gap_starts_the_filter_again_and_a_clock_set_back_needs_a_second_depth():
    """A gap of an hour: the first depth after it starts the filter again there, at rest at
    its depth with the trim kept, with the inputs of its stamp (refused while the estimate
    was before the gap, kept for the start). A clock set back a day: the first depth is
    refused, the second starts the filter again. Then it flies on from the new inputs as
    it flew from the start."""
    _, clean = flight(60)
    for jump, refused in ((3600 * NS, 0), (-86400 * NS, 1)):
        obs = observer()
        for k in range(60):
            feed(obs, k)
        trim = obs.x[3]
        later = T0 + jump

        def sample(k, z):
            t = later + k * NS
            for setter, value in ((obs.set_pitch, PITCH), (obs.set_buoyancy_change, VOLUME),
                                  (obs.set_density, RHO)):
                try:                # refused while the estimate is before the jump
                    setter(t, value)
                except ValueError:
                    pass
            return obs.update_depth(t, z, 1e-4)
        if refused:
            with pytest.raises(ValueError, match='max_gap'):
                sample(0, 20.0)
            assert obs.jumps == 0 and obs.t_ns == T0 + 59 * NS
        sample(refused, 20.0 + RATE * refused)
        assert obs.jumps == 1 and obs.t_ns == later + refused * NS
        assert obs.x[0] == pytest.approx(20.0 + RATE * refused, abs=0.01)
        assert obs.x[3] == trim and obs.ready() and obs.pitch() == PITCH
        for k in range(refused + 1, 60):
            sample(k, 20.0 + RATE * k)
        assert obs.x[0] == pytest.approx(20.0 + RATE * 59, abs=0.03)
        x = clean[-1][0]              # the flight from the start, at its steady glide
        assert obs.x[1:3] == pytest.approx(x[1:3], abs=0.005) and obs.restarts == 0


def test_one_wrong_stamp_ahead_costs_two_depths_and_never_strands_the_filter():
    """A depth stamped 68 years ahead: the filter starts again there; the next depth, at
    the log's time, is refused; the one after it starts the filter again at the log's
    time, and every later depth is taken (before, every one was older than the wrong
    stamp: refused to the end of the log)."""
    obs = observer()
    for k in range(30):
        feed(obs, k)
    obs.update_depth(T0 + 2 ** 31 * NS, 10.0)
    with pytest.raises(ValueError, match='before the estimate'):
        offer(obs, 30)
    offer(obs, 31)
    assert obs.jumps == 2 and obs.t_ns == T0 + 31 * NS and obs.pitch() == PITCH
    for k in range(32, 40):
        feed(obs, k)
    assert obs.t_ns == T0 + 39 * NS and obs.x[0] == pytest.approx(2.0 + RATE * 39, abs=0.05)


def test_after_a_wrong_stamp_ahead_inputs_logged_once_still_hold():
    """A log that records the pump and the density only when they change: after a depth
    stamped far ahead and the start again at the log's time, they hold as they did (they
    were held from the wrong stamp on, and the filter stayed at rest for the rest of the
    log)."""
    obs = observer()
    obs.set_buoyancy_change(T0, VOLUME)
    obs.set_density(T0, RHO)
    for k in range(30):
        obs.set_pitch(T0 + k * NS, PITCH)
        obs.update_depth(T0 + k * NS, 2.0 + RATE * k, 1e-4)
    obs.update_depth(T0 + 2 ** 31 * NS, 10.0)
    for k in range(30, 60):
        try:
            obs.set_pitch(T0 + k * NS, PITCH)
        except ValueError:
            assert k in (30, 31)        # far before the wrong stamp
        try:
            obs.update_depth(T0 + k * NS, 2.0 + RATE * k, 1e-4)
        except ValueError:
            assert k == 30              # the first depth back, far before the wrong one
    assert obs.jumps == 2 and obs.ready()
    _, clean = flight(30)
    assert obs.x[1:3] == pytest.approx(clean[-1][0][1:3], abs=0.005)


def test_inputs_through_a_gap_of_the_depths_are_held_aside_not_errors():
    """Pitch every minute while the depths are 20 min apart: the pitches beyond max_gap
    after the estimate are not errors (InputAhead) and the last of them is the pitch at
    the next depth."""
    from glider_estimator.flight import InputAhead
    obs = observer()
    ahead = 0
    for minute in range(61):
        t = T0 + minute * 60 * NS
        for setter, value in ((obs.set_pitch, PITCH + 0.001 * minute),
                              (obs.set_buoyancy_change, VOLUME)):
            try:
                setter(t, value)
            except InputAhead:
                ahead += 1
        if minute % 20 == 0:
            obs.update_depth(t, 10.0 + minute / 20, 1e-4)
            assert obs.pitch() == PITCH + 0.001 * minute
    assert ahead == 3 * 10 * 2 and obs.jumps == 3   # minutes 11-20 of each gap, two inputs


def test_a_log_with_depths_further_apart_than_max_gap_is_taken_whole():
    """Depths 20 min apart (a sparse .sbd log): each starts the filter again at rest at
    its depth, none refused."""
    obs = observer()
    for k in range(6):
        offer(obs, 1200 * k, 10.0 + k)
        assert obs.t_ns == T0 + 1200 * k * NS and obs.ready() and obs.pitch() == PITCH
        assert obs.x[0] == pytest.approx(10.0 + k, abs=1e-3)
    assert obs.jumps == 5


def test_inputs_hold_until_the_next_however_old_and_are_kept_bounded_before_the_start():
    """A log records a value when it changes: the last pitch and pump before the first
    depth hold at it however long ago they came, and the filter flies on them; a day of
    pitch without any depth keeps only the last max_gap of it (and one a day ahead of
    the first depth is another clock's: dropped)."""
    obs = observer()
    for k in range(86400 // 60):
        obs.set_pitch(k * 60 * NS, -0.40)
    obs.set_buoyancy_change(0, VOLUME)
    assert len(obs._inputs['pitch']) == 12     # internal: the last 600 s and one before
    obs.update_depth(86400 * NS, 10.0, 1e-4)
    assert obs.pitch() == -0.40 and obs.ready()
    late = observer()
    late.set_pitch(T0, PITCH)
    late.set_buoyancy_change(T0, VOLUME)
    late.set_pitch(T0 + 86400 * NS, 0.3)
    late.update_depth(T0 + NS, 10.0, 1e-4)
    late.update_depth(T0 + 2 * NS, 10.0 + RATE, 1e-4)
    assert late.pitch() == PITCH and late.x[1] > 0.0


def test_no_input_holds_the_filter_in_a_prediction(monkeypatch):
    """A prediction that would take more than MAX_STEPS RK4 steps restarts the velocity
    from rest (counted), and max_step and max_gap refuse values that would ask for
    more."""
    from glider_estimator import flight
    from glider_ros.config import ConfigError
    for bad in ({'max_step': 1e-9}, {'max_step': 0.01}, {'max_gap': 1e6},
                {'max_gap': 0.0}):
        with pytest.raises(ConfigError):
            observer(**bad)
    obs = observer()
    for k in range(5):
        feed(obs, k)
    assert obs.restarts == 0
    monkeypatch.setattr(flight, 'MAX_STEPS', 9)
    obs.set_pitch(T0 + 14 * NS, PITCH)
    obs.update_depth(T0 + 14 * NS, 2.0 + 14 * RATE, 1e-4)   # 10 s of 1 s steps: > 9
    assert obs.restarts == 1 and np.all(np.isfinite(obs.x))
    assert list(obs.x[1:3]) == [0.0, 0.0]


# -- the node ---------------------------------------------------------------------------------
class Recorder:
    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(msg)


def stamped(msg, t_ns, frame):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, NS)
    msg.header.frame_id = frame
    return msg


def test_the_node_refuses_bad_stamps_frames_and_duplicates_and_flies_on(rclpy_context):
    """Messages straight to the node's callbacks: a stamp that is not a time, a frame
    other than map_ned or the body frame, a second depth of one stamp (the same message
    again is ignored), a far-future stamp. Each is counted by kind; every depth gets an
    estimate, stamped with the estimate's time; the estimates are those of the core fed
    only the good messages."""
    from glider_estimator.flight_observer_node import FlightObserverNode
    from glider_msgs.msg import BuoyancyChange, Depth, Pitch, WaterDensity
    from glider_ros.node_tools import destroy_nodes

    node = FlightObserverNode(context=rclpy_context())
    node.vel_pub, node.depth_pub = Recorder(), Recorder()
    body, world = node.config.body_frame, 'map_ned'
    core = observer()

    def good(k):
        t = T0 + k * NS
        node.on_pitch(stamped(Pitch(theta=PITCH), t, body))
        node.on_volume(stamped(BuoyancyChange(volume=VOLUME), t, body))
        node.on_density(stamped(WaterDensity(rho=RHO), t, world))
        node.on_depth(stamped(Depth(z=2.0 + RATE * k, variance=1e-4), t, world))
        feed(core, k)
    try:
        good(0)
        bad_stamp = Depth(z=2.0, variance=1e-4)
        bad_stamp.header.frame_id = world
        bad_stamp.header.stamp.sec, bad_stamp.header.stamp.nanosec = 2 ** 31 - 1, 2 ** 32 - 1
        node.on_depth(bad_stamp)
        node.on_depth(stamped(Depth(z=2.0, variance=1e-4), T0 + NS, body))
        node.on_pitch(stamped(Pitch(theta=0.3), T0 + NS, 'odom'))
        good(1)
        node.on_depth(stamped(Depth(z=2.0 + RATE, variance=1e-4), T0 + NS, world))  # again
        node.on_depth(stamped(Depth(z=9.0, variance=1e-4), T0 + NS, world))    # duplicate
        node.on_depth(stamped(Depth(z=9.0, variance=1e-4), T0 + NS // 2, world))   # older
        for k in range(2, 10):
            good(k)
        assert dict(node.rejections.counts) == {'depth': 2, 'frame': 2, 'duplicate': 1}
        assert dict(node.rejections.ignored) == {'repeat': 1}
        stamps = [m.header.stamp.sec * NS + m.header.stamp.nanosec for m in node.vel_pub.sent]
        assert len(stamps) == 15 and all(s >= T0 for s in stamps)
        assert stamps[-1] == T0 + 9 * NS
        last = node.vel_pub.sent[-1].twist.twist.linear
        assert (last.x, last.z) == pytest.approx((core.x[1], core.x[2]), abs=1e-12)
    finally:
        destroy_nodes([node])


def test_the_world_frame_is_a_parameter_for_depth_in_and_out(rclpy_context):
    """A driver's world frame other than map_ned: with ``world_frame`` set, its depths are
    taken and the predicted depth goes out in that frame; a depth in map_ned is then the
    wrong frame."""
    from rclpy.parameter import Parameter

    from glider_estimator.flight_observer_node import FlightObserverNode
    from glider_msgs.msg import BuoyancyChange, Depth, Pitch
    from glider_ros.node_tools import destroy_nodes

    node = FlightObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('world_frame', value='odom_ned')])
    node.vel_pub, node.depth_pub = Recorder(), Recorder()
    try:
        body = node.config.body_frame
        node.on_pitch(stamped(Pitch(theta=PITCH), T0, body))
        node.on_volume(stamped(BuoyancyChange(volume=VOLUME), T0, body))
        node.on_depth(stamped(Depth(z=2.0, variance=1e-4), T0, 'odom_ned'))
        node.on_depth(stamped(Depth(z=2.0 + RATE, variance=1e-4), T0 + NS, 'map_ned'))
        assert dict(node.rejections.counts) == {'frame': 1}
        assert [m.header.frame_id for m in node.depth_pub.sent] == ['odom_ned'] * 2
        assert node.depth_pub.sent[0].z == 2.0
    finally:
        destroy_nodes([node])


def test_a_bad_parameter_reads_the_default_the_node_uses(rclpy_context):
    """A parameter override that fails its check is rejected once, and the parameter then
    reads the default the node runs with (it read the bad value: ``ros2 param get`` told
    an operator something the node did not use)."""
    from rclpy.parameter import Parameter

    from glider_estimator.flight_observer_node import FlightObserverNode
    from glider_ros.node_tools import destroy_nodes

    node = FlightObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('depth_std', value=-1.0), Parameter('max_step', value=1e-9),
        Parameter('trim_noise', value=3e-4)])
    try:
        assert node.rejections.counts['parameter'] == 2
        assert node.get_parameter('depth_std').value == node.config.depth_std == 0.052
        assert node.get_parameter('max_step').value == node.config.max_step == 1.0
        assert node.get_parameter('trim_noise').value == node.config.trim_noise == 3e-4
    finally:
        destroy_nodes([node])
