"""The observer node's lockstep bookkeeping, called directly (no spinning, no other
process): one estimate per step once the step's announced measurements are fused, whatever
the order in which the sensor topics deliver them, and a newer step's measurements held
until the controller has answered."""

import math

import pytest

from glider_ros.node_tools import destroy_nodes

NS = 1_000_000_000


@pytest.fixture
def observer(rclpy_context):
    from rclpy.parameter import Parameter

    from glider_estimator.observer_node import ObserverNode
    node = ObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('lockstep.wait_for_commands', value=True),
        Parameter('use_sim_time', value=True)])
    published = []
    node.state_pub.publish = published.append
    node.velocity_pub.publish = lambda msg: None
    yield node, published
    destroy_nodes([node])


def _sensor(name, t_ns, rng):
    from glider_dynamics import rogue, steady_glide
    from glider_ros.conversions import measurement_to_msg
    s = steady_glide(rogue(), -0.5235987755982988, speed=0.3).state(z=10.0)
    values = {'pitch': [s[2]], 'moving_mass': [s[6], s[7]], 'ballast': [s[10]],
              'depth': [s[1]]}[name]
    values = [v + 1e-4 * rng.standard_normal() for v in values]
    frame = 'map_ned' if name == 'depth' else 'base_link_frd'
    return measurement_to_msg(name, values, [1e-6] * len(values), t_ns, frame)


def _pitch(t_ns, rng, theta):
    """A pitch message stamped ``t_ns`` that reads ``theta`` [rad] (a bad one)."""
    msg = _sensor('pitch', t_ns, rng)
    msg.theta = theta
    return msg


def _step(t_ns, count):
    from glider_msgs.msg import StepMeasurements
    msg = StepMeasurements(measurements=count)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, NS)
    return msg


def _command(t_ns):
    from glider_msgs.msg import ActuatorCommand
    msg = ActuatorCommand()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, NS)
    msg.header.frame_id = 'base_link_frd'
    return msg


def _clock(node, t_ns):
    """Set the node's simulated clock (as /clock would)."""
    from rclpy.time import Time
    node.get_clock().set_ros_time_override(Time(nanoseconds=t_ns))


def _step_with_depth(node, t_ns, count, rng):
    """The clock at ``t_ns``, a step of ``count`` announced and its depth sent."""
    _clock(node, t_ns)
    node.on_step(_step(t_ns, count))
    node.on_measurement('depth', _sensor('depth', t_ns, rng))


def _answered_step(node, t_ns, rng):
    """A step of one pitch at ``t_ns``, published and answered by a command."""
    _clock(node, t_ns)
    node.on_step(_step(t_ns, 1))
    node.on_measurement('pitch', _sensor('pitch', t_ns, rng))
    node.on_command(_command(t_ns))


def _pitch_step(node, t_ns, rng):
    """The clock at ``t_ns``, a step of one pitch announced and sent (not answered)."""
    _clock(node, t_ns)
    node.on_step(_step(t_ns, 1))
    node.on_measurement('pitch', _sensor('pitch', t_ns, rng))


def _stamps(published):
    return [m.header.stamp.sec * NS + m.header.stamp.nanosec for m in published]


def test_one_estimate_per_step_whatever_the_arrival_order(observer):
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(7)
    t0, t1 = 10 * NS, 10 * NS + NS // 10
    _clock(node, t0)
    node.on_measurement('pitch', _sensor('pitch', t0, rng))
    node.on_step(_step(t0, 4))                   # the count may come before the rest
    node.on_measurement('depth', _sensor('depth', t0, rng))
    assert published == []
    # The next step's first message overtakes the rest of this one (realtime pacing): it
    # waits, and the rest still completes the step.
    node.on_measurement('pitch', _sensor('pitch', t1, rng))
    node.on_measurement('ballast', _sensor('ballast', t0, rng))
    assert published == []
    node.on_measurement('moving_mass', _sensor('moving_mass', t0, rng))
    assert _stamps(published) == [t0]
    assert node.rejections.total == 0
    # Answered: the held measurement of t1 is fused; t1 is published once it is complete.
    node.on_command(_command(t0))
    assert _stamps(published) == [t0]
    node.on_step(_step(t1, 1))
    assert _stamps(published) == [t0, t1]
    assert node.updates == 5 and node.rejections.total == 0


def test_a_measurement_of_a_step_already_published_is_rejected_as_late(observer):
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(8)
    t0, t1 = 20 * NS, 20 * NS + NS // 10
    _answered_step(node, t0, rng)
    node.on_step(_step(t1, 1))
    node.on_measurement('depth', _sensor('depth', t1, rng))
    assert _stamps(published) == [t0, t1]
    node.on_measurement('ballast', _sensor('ballast', t0, rng))     # too late
    assert node.rejections.counts['late measurement'] == 1
    assert _stamps(published) == [t0, t1]


def test_a_step_whose_only_measurement_the_filter_refuses_is_still_published(observer):
    """The filter raises on the step's one measurement (as a math domain error would): the
    node rejects it, publishes the step's estimate at once and counts it as missing a
    measurement, as fast time does; before, nothing counted the refused measurement and the
    lockstep stalled, the simulator waiting for an answer to an estimate never sent."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(9)
    t0, t1, t2 = 30 * NS, 30 * NS + NS // 10, 30 * NS + 2 * NS // 10
    core, update = node.core, node.core.update

    def update_or_fail(t_ns, sensor, z, R):
        if t_ns == t1:
            raise ValueError('math domain error')
        update(t_ns, sensor, z, R)
    core.update = update_or_fail
    _answered_step(node, t0, rng)
    _step_with_depth(node, t1, 1, rng)
    assert _stamps(published) == [t0, t1]
    assert dict(node.rejections.counts) == {'measurement': 1, 'missing measurement': 1}
    assert node.health.resets == 0
    # The estimate of t1 is predicted to t1 (not t0's state under t1's stamp): it glided on.
    assert node.core.t_ns == t1
    s0 = published[0]
    xdot = s0.v1 * math.cos(s0.theta) + s0.v3 * math.sin(s0.theta)      # the kinematics
    assert published[1].x - s0.x == pytest.approx(0.1 * xdot, rel=0.05)
    node.on_command(_command(t1))
    _clock(node, t2)
    node.on_measurement('depth', _sensor('depth', t2, rng))
    node.on_step(_step(t2, 1))
    assert _stamps(published) == [t0, t1, t2] and node.updates == 2


def test_a_measurement_the_input_checks_refuse_completes_its_step_at_once(observer):
    """A pitch of 10 rad (out of the vehicle's range): rejected before the filter, and its
    step published at once, counted as missing it (before: after lockstep.wait_timeout, 2 s
    of wall time for every such step). A repeat of a good message is not counted."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(10)
    t0, t1 = 40 * NS, 40 * NS + NS // 10
    _step_with_depth(node, t0, 2, rng)
    bad = _pitch(t0, rng, 10.0)
    node.on_measurement('pitch', bad)
    assert _stamps(published) == [t0]
    assert dict(node.rejections.counts) == {'out of range': 1, 'missing measurement': 1}
    # The refused pitch sent again (the simulator asks a stalled step again) is a repeat:
    # counted once, and the step not published again by it.
    node.on_measurement('pitch', bad)
    assert dict(node.rejections.counts) == {'out of range': 1, 'missing measurement': 1}
    assert node.rejections.ignored['repeat'] == 1 and _stamps(published) == [t0]
    node.on_command(_command(t0))
    _clock(node, t1)
    node.on_step(_step(t1, 2))
    depth = _sensor('depth', t1, rng)
    node.on_measurement('depth', depth)
    node.on_measurement('depth', depth)           # a repeat: ignored, counts nothing
    assert _stamps(published) == [t0]
    node.on_measurement('pitch', _sensor('pitch', t1, rng))
    assert _stamps(published) == [t0, t1] and node.updates == 3


@pytest.mark.parametrize('theta, kind', [(10.0, 'out of range'), (math.nan, 'measurement')])
def test_a_refused_measurement_sent_again_while_its_step_waits_counts_once(
        observer, theta, kind):
    """A step of three; its pitch is refused (out of range, or not finite: both judged by
    the input checks, so both complete the step) and sent again while the step waits for
    the rest. The repeat is ignored: it neither counts a second time nor stands for a
    measurement still to come (before, the repeat of a refused pitch published the step
    one measurement early, and a non-finite one was not counted for its step at all)."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(12)
    t0 = 60 * NS
    _clock(node, t0)
    node.on_step(_step(t0, 3))
    bad = _pitch(t0, rng, theta)
    node.on_measurement('pitch', bad)
    node.on_measurement('pitch', bad)           # the same message again
    assert node.rejections.counts[kind] == 1 and node.rejections.ignored['repeat'] == 1
    node.on_measurement('depth', _sensor('depth', t0, rng))
    assert published == []                      # two of the three have come
    node.on_measurement('ballast', _sensor('ballast', t0, rng))
    assert _stamps(published) == [t0]
    assert dict(node.rejections.counts) == {kind: 1, 'missing measurement': 1}


def test_a_fix_is_applied_before_the_first_fused_measurement_even_after_a_refused_one(
        observer):
    """A position fix waits for the first measurement newer than it that the filter fuses:
    a refused pitch that opens the next step (out of range) does not take its turn, so the
    fix still resets x before that step's depth, as fast time applies it."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(11)
    t0, t1 = 50 * NS, 50 * NS + NS // 10
    _answered_step(node, t0, rng)
    node.add_fix(t0, 5.0, 1e-6)
    _clock(node, t1)
    node.on_step(_step(t1, 2))
    bad = _pitch(t1, rng, 10.0)
    node.on_measurement('pitch', bad)
    node.on_measurement('depth', _sensor('depth', t1, rng))
    assert _stamps(published) == [t0, t1] and node.filter.fixes_applied == 1
    assert published[1].x == pytest.approx(5.0, abs=0.05)


def test_a_non_finite_measurement_with_a_stamp_outside_the_window_counts_for_no_step(
        observer):
    """A NaN pitch stamped an hour ahead is rejected as non-finite (whatever its stamp) but
    counts for no step: its stamp is not one the node takes, so the step it would claim
    never moves the lockstep ahead (the next step is not refused as older)."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(13)
    t0, t1 = 70 * NS, 70 * NS + NS // 10
    _step_with_depth(node, t0, 2, rng)
    bad = _pitch(t0 + 3600 * NS, rng, math.nan)
    node.on_measurement('pitch', bad)
    assert dict(node.rejections.counts) == {'measurement': 1} and published == []
    node.on_measurement('pitch', _sensor('pitch', t0, rng))
    node.on_command(_command(t0))
    _step_with_depth(node, t1, 2, rng)
    node.on_measurement('pitch', _sensor('pitch', t1, rng))
    assert _stamps(published) == [t0, t1] and dict(node.rejections.counts) == {
        'measurement': 1}


@pytest.mark.parametrize('first_ok, second', [(True, 'out of range'), (False, 'duplicate')])
def test_a_second_message_of_a_sensor_and_stamp_does_not_count_for_the_step(
        observer, first_ok, second):
    """One message per sensor and stamp stands for the step, taken or refused; a second one
    with other content is refused (out of range) or a duplicate (a good one after a
    refused one), and the step still waits for its other sensor (before: either published
    the step early, and again when the depth came)."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(14)
    t0 = 80 * NS
    _answered_step(node, t0 - NS // 10, rng)       # the filter is at work (no re-init)
    _clock(node, t0)
    node.on_step(_step(t0, 2))
    good, bad = _sensor('pitch', t0, rng), _pitch(t0, rng, 10.0)
    for msg in (good, bad) if first_ok else (bad, good):
        node.on_measurement('pitch', msg)
    assert node.rejections.counts[second] == 1 and _stamps(published) == [t0 - NS // 10]
    node.on_measurement('depth', _sensor('depth', t0, rng))
    assert _stamps(published) == [t0 - NS // 10, t0]


def test_standard_inputs_go_through_the_input_checks(rclpy_context):
    """A converted FluidPressure or Imu is judged as a native message is: a good one that
    comes before the clock is held and then reaches the filter, a depth of 1e8 m or one
    stamped an hour ahead is refused (and never reaches it), and an Imu that cannot be
    read (a zero quaternion) counts as arrived for its lockstep step, which is published
    at once instead of after ``lockstep.wait_timeout``."""
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import FluidPressure, Imu

    from glider_estimator.observer_node import ObserverNode
    from glider_ros.conversions import ns_to_time
    node = ObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('lockstep.wait_for_commands', value=True), Parameter('use_sim_time', value=True),
        Parameter('inputs.depth', value='pressure'), Parameter('inputs.attitude', value='imu')])
    published, fused = [], []
    node.state_pub.publish = published.append
    node.velocity_pub.publish = lambda msg: None
    measure = node.measure
    node.measure = lambda *item: (fused.append(item), measure(*item))
    try:
        t0, t1, t2 = 90 * NS, 90 * NS + NS // 10, 90 * NS + 2 * NS // 10
        node.on_step(_step(t0, 1))
        first = FluidPressure(fluid_pressure=2e5, variance=1.0)
        first.header.stamp = ns_to_time(t0)
        node.standard.on_pressure(first)                       # before the clock: held
        assert len(node.held) == 2 and fused == []
        _clock(node, t0)
        assert [(sensor, t) for sensor, t, _, _ in fused] == [('depth', t0)]
        assert _stamps(published) == [t0]
        node.on_command(_command(t0))
        _clock(node, t1)
        node.on_step(_step(t1, 1))
        imu = Imu()
        imu.header.stamp = ns_to_time(t1)
        imu.orientation.w = 0.0                                 # a zero quaternion
        node.standard.on_imu(imu)
        node.standard.on_imu(imu)                               # sent again: a repeat
        assert node.rejections.counts['imu'] == 1 and node.rejections.ignored['repeat'] == 1
        assert _stamps(published) == [t0, t1]
        node.on_command(_command(t1))
        _clock(node, t2)
        deep = FluidPressure(fluid_pressure=1e12, variance=1.0)
        deep.header.stamp = ns_to_time(t2)
        node.standard.on_pressure(deep)
        assert node.rejections.counts['out of range'] == 1
        ahead = FluidPressure(fluid_pressure=2e5, variance=1.0)
        ahead.header.stamp = ns_to_time(t2 + 3600 * NS)
        node.standard.on_pressure(ahead)
        assert node.rejections.counts['future stamp'] == 1 and len(fused) == 1
    finally:
        destroy_nodes([node])


def test_a_navigating_observer_checks_the_stamp_and_frame_of_its_fixes(rclpy_context):
    """With ``navigation.enabled`` an (x, y) fix is judged as the planar fix is: stamped
    ahead of the clock, in the wrong frame or again with its stamp, it is rejected and never
    held for the filter."""
    from rclpy.parameter import Parameter

    from glider_estimator.observer_node import ObserverNode
    from glider_msgs.msg import PositionFix
    from glider_ros.conversions import ns_to_time
    node = ObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('navigation.enabled', value=True)])
    try:
        t0 = 100 * NS
        _clock(node, t0)

        def fix(t_ns, frame='map_ned'):
            msg = PositionFix(x=10.0, y=20.0, variance=4.0, variance_y=4.0)
            msg.header.stamp, msg.header.frame_id = ns_to_time(t_ns), frame
            return msg

        held = len(node.filter.fixes)
        node.on_position_fix(fix(t0 + 3600 * NS))
        node.on_position_fix(fix(t0, 'base_link_frd'))
        assert dict(node.rejections.counts) == {'future stamp': 1, 'frame': 1}
        node.on_position_fix(fix(t0))
        node.on_position_fix(fix(t0))
        assert node.rejections.counts['duplicate'] == 1
        assert len(node.filter.fixes) == held + 1
    finally:
        destroy_nodes([node])


def test_a_navsatfix_is_judged_by_its_stamp_as_a_native_fix(rclpy_context):
    """A fix converted from a NavSatFix goes through the stamp checks of a native
    PositionFix: one stamped an hour ahead of the clock, one far behind it and the same
    stamp again are rejected (before, all were taken: the future one stayed pending for
    ever, the old one reset x to where the glider was long ago); one that comes before the
    clock runs is held and then taken."""
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import NavSatFix

    from glider_estimator.observer_node import ObserverNode
    from glider_ros.conversions import ns_to_time
    node = ObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('inputs.fix', value='navsatfix'),
        Parameter('inputs.origin', value=[44.5, -63.5])])

    def fix(t_ns):
        msg = NavSatFix(latitude=44.5, longitude=-63.5,
                        position_covariance_type=NavSatFix.COVARIANCE_TYPE_UNKNOWN)
        msg.header.stamp, msg.header.frame_id = ns_to_time(t_ns), 'gps'
        return msg
    try:
        t0 = 100 * NS
        node.standard.on_navsatfix(fix(t0))             # before the clock: held
        assert node.filter.fixes == [] and len(node.held) == 1
        _clock(node, t0)
        assert node.filter.fixes == [(t0, 0.0, 4.0)]
        node.standard.on_navsatfix(fix(t0))
        t1 = t0 + 120 * NS
        _clock(node, t1)
        node.standard.on_navsatfix(fix(t1 + 3600 * NS))
        node.standard.on_navsatfix(fix(t1 - 60 * NS))
        assert dict(node.rejections.counts) == {'future stamp': 1, 'old stamp': 1,
                                                'duplicate': 1}
        assert node.filter.fixes == [(t0, 0.0, 4.0)]
        node.standard.on_navsatfix(fix(t1))
        assert node.filter.fixes == [(t0, 0.0, 4.0), (t1, 0.0, 4.0)]
    finally:
        destroy_nodes([node])


def test_a_navigating_observer_takes_heading_and_roll_from_the_imu(rclpy_context):
    """With ``navigation.enabled`` and ``inputs.attitude: imu`` the Imu's heading and roll
    go to the navigator, as its pitch goes to the filter (the Imu replaces the native
    heading and roll topics as it replaces the pitch one). Before, they were computed and
    dropped: the navigator had no heading and dead-reckoned north whatever the course."""
    from rclpy.parameter import Parameter
    from scipy.spatial.transform import Rotation
    from sensor_msgs.msg import Imu

    from glider_estimator.observer_node import ObserverNode
    from glider_ros.conversions import ns_to_time
    node = ObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('navigation.enabled', value=True),
        Parameter('inputs.attitude', value='imu')])
    try:
        topics = {i.topic for i in node.inputs.inputs}
        assert 'sensors/imu' in topics
        assert not topics & {'sensors/pitch', 'sensors/heading', 'sensors/roll'}
        t0 = 100 * NS
        _clock(node, t0)
        heading, pitch, roll = math.radians(250.0), math.radians(-20.0), math.radians(5.0)
        # REP-103 (ENU world, FLU body): yaw = pi/2 - heading, about the left axis -pitch.
        q = Rotation.from_euler('ZYX', [math.pi / 2 - heading, -pitch, roll]).as_quat()
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = ns_to_time(t0), 'imu_link'
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = \
            (float(v) for v in q)
        imu.orientation_covariance = [1e-4, 0.0, 0.0, 0.0, 1e-6, 0.0, 0.0, 0.0, 4e-4]
        node.standard.on_imu(imu)
        assert node.rejections.total == 0
        assert node.nav.heading == pytest.approx(math.remainder(heading, 2 * math.pi))
        assert node.nav.heading_variance == pytest.approx(4e-4)
        assert node.nav.roll == pytest.approx(roll)
        assert node.core.x[2] == pytest.approx(pitch, abs=1e-3)
    finally:
        destroy_nodes([node])


@pytest.mark.parametrize('again', [100 * NS, NS], ids=['bag-loop', 'restarted-simulator'])
def test_after_the_clock_went_back_the_observer_starts_again(rclpy_context, again):
    """The simulated clock goes back (a bag played again with ``--loop --clock``, or a
    simulator restarted at 1 s): the observer starts again (input checks, lockstep
    bookkeeping, the filter re-initialised at the next measurement) and publishes the new
    run's estimates. Before, every later measurement was refused as late (or ignored as
    history, before the node's start) and nothing more was published."""
    from rclpy.parameter import Parameter

    from glider_estimator.observer_node import ObserverNode
    from glider_ros.conversions import measurement_to_msg
    node = ObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('use_sim_time', value=True)])
    published = []
    node.state_pub.publish = published.append

    def run(t0):
        for k in range(20):
            t = t0 + k * NS // 10
            _clock(node, t)
            node.on_measurement('depth', measurement_to_msg('depth', [10.0 + 0.015 * k],
                                                            [1e-4], t, 'map_ned'))
    try:
        run(100 * NS)
        assert len(published) == 20 and node.rejections.total == 0
        guarded = node.filter
        _clock(node, 101 * NS)                  # back by 0.9 s: not a new run
        assert node.filter is guarded
        run(again)
        assert node.filter is not guarded
        assert len(published) == 40, (dict(node.rejections.counts),
                                      dict(node.rejections.ignored))
        assert _stamps(published)[20:] == [again + k * NS // 10 for k in range(20)]
        assert node.rejections.total == 0 and node.core.t_ns == again + 19 * NS // 10
    finally:
        destroy_nodes([node])


def test_a_navigating_observers_odometry_is_in_map_ned(rclpy_context):
    """Navigating east (heading 90 deg), the odometry's pose is the navigator's: east on
    map_ned's y, the heading in its orientation. Before, it was the planar x (the distance
    along the glide plane) on map_ned's north axis, with no heading."""
    from rclpy.parameter import Parameter
    from scipy.spatial.transform import Rotation

    from glider_estimator.observer_node import ObserverNode
    from glider_ros.conversions import measurement_to_msg
    node = ObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('navigation.enabled', value=True)])
    odometry = []
    node.odometry_pub.publish = odometry.append
    try:
        for k in range(100):
            t = 100 * NS + k * NS // 10
            _clock(node, t)
            node.on_measurement('heading', measurement_to_msg(
                'heading', [math.pi / 2], [1e-4], t, 'base_link_frd'))
            node.on_measurement('depth', measurement_to_msg(
                'depth', [10.0 + 0.015 * k], [1e-4], t, 'map_ned'))
        assert node.rejections.total == 0
        msg = odometry[-1]
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        north, east = node.nav.position
        assert east > 2.0 and (p.x, p.y) == (north, east) and abs(north) < 1e-6 * east
        heading = Rotation.from_quat([o.x, o.y, o.z, o.w]).as_euler('ZYX')[0]
        assert heading == pytest.approx(math.pi / 2, abs=1e-6)
    finally:
        destroy_nodes([node])


def test_a_stray_refused_message_takes_no_stamp_from_the_step(observer):
    """A NaN pitch stamped 0.6 s ahead (a stamp no step has yet) or 0 (history) is refused,
    and takes nothing from a step: the step at that stamp still takes its own pitch, and a
    step asked again still knows its pitch as a repeat (not fused twice)."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(15)
    t0 = 110 * NS
    _answered_step(node, t0, rng)
    t1 = t0 + 6 * NS // 10
    ahead = _pitch(t1, rng, math.nan)
    node.on_measurement('pitch', ahead)
    _clock(node, t1)
    node.on_step(_step(t1, 1))
    good = _sensor('pitch', t1, rng)
    node.on_measurement('pitch', good)
    assert _stamps(published) == [t0, t1] and node.updates == 2
    old = _pitch(0, rng, math.nan)
    node.on_measurement('pitch', old)
    node.on_measurement('pitch', old)                   # sent again: a repeat
    node.on_step(_step(t1, 1))                          # t1 asked again after a stall
    node.on_measurement('pitch', good)
    assert node.updates == 2 and node.rejections.counts['measurement'] == 2
    assert node.rejections.ignored['repeat'] == 2


def test_a_non_finite_measurement_before_the_clock_is_held_and_counted_for_its_step(
        observer):
    """A step's NaN pitch that comes before the node's clock runs is held like the rest of
    the step, then refused and counted as arrived once the clock runs: the step is
    published at once (not after ``lockstep.wait_timeout``)."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(16)
    t0 = 120 * NS
    node.on_step(_step(t0, 2))
    node.on_measurement('depth', _sensor('depth', t0, rng))
    bad = _pitch(t0, rng, math.nan)
    node.on_measurement('pitch', bad)
    assert len(node.held) == 3 and published == [] and not node.rejections.counts
    _clock(node, t0)                                    # releases the held ones
    assert _stamps(published) == [t0] and len(node.held) == 0
    assert dict(node.rejections.counts) == {'measurement': 1, 'missing measurement': 1}


def test_after_a_re_initialisation_the_step_asked_again_is_still_a_repeat(observer):
    """The measurement that re-initialises the filter (more than ``health.reinit_gap`` after
    the estimate) keeps its record: the step asked again is not fused a second time."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(17)
    _answered_step(node, 130 * NS, rng)
    t = 150 * NS
    _clock(node, t)
    node.on_step(_step(t, 2))
    pitch, depth = _sensor('pitch', t, rng), _sensor('depth', t, rng)
    node.on_measurement('pitch', pitch)
    node.on_measurement('depth', depth)
    updates, count = node.updates, len(published)
    node.on_step(_step(t, 2))                           # asked again after a stall
    node.on_measurement('pitch', pitch)
    node.on_measurement('depth', depth)
    assert node.updates == updates and node.rejections.ignored['repeat'] == 2
    assert len(published) == count + 1                  # the estimate again, once


def test_a_stray_that_its_stamp_catches_up_with_is_judged_again(observer):
    """The node's clock 0.6 s behind: the step's NaN pitch is outside the window, refused
    and counted for no step. Asked again once the clock has caught up, the same message is
    judged for its step (not ignored as a repeat of the stray), so the step is published
    at once."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(18)
    t0 = 160 * NS
    _answered_step(node, t0, rng)
    t = t0 + 6 * NS // 10
    bad, depth = _pitch(t, rng, math.nan), _sensor('depth', t, rng)
    node.on_step(_step(t, 2))
    node.on_measurement('pitch', bad)
    node.on_measurement('pitch', bad)                   # still outside: a repeat
    assert node.rejections.ignored['repeat'] == 1
    _clock(node, t)                                     # caught up; the step asked again
    node.on_step(_step(t, 2))
    node.on_measurement('pitch', bad)
    node.on_measurement('depth', depth)
    assert _stamps(published) == [t0, t] and node.rejections.counts['measurement'] == 2


def test_the_same_command_again_is_a_repeat_and_another_one_is_still_taken_late(observer):
    """A restarted controller answers every copy of a step asked again from its late-joiner
    history, some after the filter has moved on: the command of the stamp again, the same
    values, is ignored as a repeat (not applied again, not counted as late); a command of
    that stamp with other values is taken, late, and it is the one repeated from then on.
    (A repeat still answers the gate:
    :func:`test_an_estimate_published_twice_and_answered_twice_alike_does_not_hold_the_next`.)"""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(19)
    t0, t1 = 170 * NS, 170 * NS + NS // 10
    _answered_step(node, t0, rng)
    _pitch_step(node, t1, rng)
    assert _stamps(published) == [t0, t1]
    node.on_command(_command(t0))                       # a copy's answer, after t1
    assert node.rejections.ignored['repeat'] == 1 and not node.rejections.counts
    other = _command(t0)
    other.u4 = 1e-6
    node.on_command(other)
    assert dict(node.rejections.counts) == {'late command': 1}
    node.on_command(other)
    assert node.rejections.ignored['repeat'] == 2 and node.rejections.counts['late command'] == 1


def test_an_estimate_published_twice_and_answered_twice_alike_does_not_hold_the_next(
        observer):
    """The step's estimate goes out incomplete (the gate's timeout), then again when its
    last measurement comes late; the controller answers both with the same command (as the
    safe command after a refused state): the repeat is not applied again but still answers
    the gate, so the next step is published at once (from helper-35's review)."""
    import time

    import numpy as np
    node, published = observer
    rng = np.random.default_rng(20)
    t0, t1 = 180 * NS, 180 * NS + NS // 10
    _clock(node, t0)
    node.on_step(_step(t0, 2))
    node.on_measurement('pitch', _sensor('pitch', t0, rng))
    node.gate.poll(time.monotonic_ns() + 10 * NS)       # timed out: published incomplete
    assert _stamps(published) == [t0]
    node.on_command(_command(t0))
    node.on_measurement('depth', _sensor('depth', t0, rng))     # the rest, late: again
    assert _stamps(published) == [t0, t0]
    node.on_command(_command(t0))                       # the same answer to the second
    assert node.rejections.ignored['repeat'] == 1
    _clock(node, t1)
    node.on_step(_step(t1, 1))
    node.on_measurement('pitch', _sensor('pitch', t1, rng))
    assert _stamps(published) == [t0, t0, t1] and not node.gate.queue


def test_a_command_older_than_the_last_one_taken_is_not_applied(observer):
    """In lockstep, out of order (a second publisher, or a copy after the newer answer):
    applied late at the filter time it would replace the newer command; it is refused
    instead. A command not yet due (stamped ahead) does not lock out the ones before it:
    the next one supersedes it, as before (both from reviews: helper-35, helper-36)."""
    import numpy as np
    node, published = observer
    rng = np.random.default_rng(21)
    t0, t1 = 190 * NS, 190 * NS + NS // 10
    _answered_step(node, t0, rng)
    _pitch_step(node, t1, rng)
    newer = _command(t1)
    newer.u4 = 2e-6
    node.on_command(newer)
    older = _command(t0)
    older.u4 = 1e-6
    node.on_command(older)
    assert node.rejections.counts['command'] == 1 and 'late command' not in node.rejections.counts
    t_in, (u, _) = node.core._inputs[-1]
    assert t_in == t1 and u[2] == 2e-6                  # the newer command still holds
    ahead = _command(t1 + 3 * NS // 10)                 # not yet due, within the window
    ahead.u4 = 3e-6
    node.on_command(ahead)
    node.on_command(_command(t1 + NS // 10))            # the real next one: taken
    assert node.rejections.counts['command'] == 1
    assert node.core._inputs[-1][0] == t1 + NS // 10


def test_in_realtime_pacing_an_older_command_is_applied_late_as_the_plant_does(
        rclpy_context):
    """Without the lockstep the simulator applies commands as they come, whatever their
    stamps (the controller's stale timer stamps its safe command with the clock, ahead of
    the answers to older estimates): the model does the same."""
    import numpy as np
    from rclpy.parameter import Parameter

    from glider_estimator.observer_node import ObserverNode
    node = ObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('use_sim_time', value=True)])
    node.state_pub.publish = node.velocity_pub.publish = lambda msg: None
    try:
        rng = np.random.default_rng(22)
        t0, t1 = 200 * NS, 200 * NS + NS // 10
        _clock(node, t0)
        node.on_measurement('pitch', _sensor('pitch', t0, rng))
        _clock(node, t1)
        node.on_measurement('pitch', _sensor('pitch', t1, rng))
        node.on_command(_command(t1))
        older = _command(t0)
        older.u4 = 1e-6
        node.on_command(older)
        assert dict(node.rejections.counts) == {'late command': 1}
        t_in, (u, _) = node.core._inputs[-1]
        assert t_in == t1 and u[2] == 1e-6
    finally:
        destroy_nodes([node])


def test_an_absurd_mass_hold_is_rejected_as_the_simulator_rejects_it(observer):
    """A command holding the moving mass at 1e6 m: the simulator rejects it (more than
    command_reject_factor x the travel: glider_ros.validation.absurd_command), and the
    observer took it, its model of the mass then far off the travel (the extended model's
    prediction failed at every step). Now the observer rejects it too, with the same line,
    and takes a hold within the factor."""
    from glider_ros.conversions import command_to_msg
    node, _ = observer
    said = []
    reject = node.rejections.reject
    node.rejections.reject = lambda kind, message: (said.append((kind, message)),
                                                    reject(kind, message))
    lim = node.vehicle.actuators
    frame = node.config.body_frame
    t_ns = 2 * NS
    _clock(node, t_ns)
    for rp1 in (1e6, 1e300):
        node.on_command(command_to_msg([0.0, 0.0, 0.0], t_ns, frame,
                                       hold=(rp1, lim.rp3_nominal)))
    assert [k for k, _ in said] == ['command', 'command']
    assert all(m.startswith('absurd mass hold') for _, m in said), said
    assert node._last_command is None                   # neither was taken
    node.on_command(command_to_msg([0.0, 0.0, 0.0], t_ns, frame,
                                   hold=(lim.rp1_max, lim.rp3_nominal)))
    assert len(said) == 2 and node._last_command is not None
