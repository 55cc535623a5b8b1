"""Interop in one process: the observer hears drivers with the default QoS and with
``qos_profile_sensor_data`` (its inputs relax once, saying so), the inputs our graph uses
stay reliable and transient-local, and a default-QoS subscriber receives
``estimate/odometry``."""

import math

import pytest

import ros_testing

from glider_ros.node_tools import destroy_nodes

NS = 1_000_000_000


@pytest.fixture
def graph(rclpy_context):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from glider_estimator.observer_node import ObserverNode
    context = rclpy_context()
    observer = ObserverNode(context=context, parameter_overrides=[
        Parameter('inputs.depth', value='pressure')])
    import rclpy
    driver = rclpy.create_node('driver', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(observer)
    executor.add_node(driver)
    yield observer, driver, executor
    executor.shutdown()
    destroy_nodes([observer, driver])


def test_default_and_sensor_data_drivers_are_heard_and_odometry_reaches_a_default_subscriber(
        graph):
    from glider_msgs.msg import Pitch
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from sensor_msgs.msg import FluidPressure

    from glider_ros.input_qos import BEST_EFFORT, RELIABLE, TRANSIENT_LOCAL, VOLATILE
    observer, driver, executor = graph
    pitch_pub = driver.create_publisher(Pitch, 'sensors/pitch', QoSProfile(depth=10))
    pressure_pub = driver.create_publisher(FluidPressure, 'sensors/pressure',
                                           qos_profile_sensor_data)
    odometry = []
    driver.create_subscription(Odometry, 'estimate/odometry', odometry.append,
                               QoSProfile(depth=10))
    heard = {'pitch': 0, 'depth': 0}
    measure = observer.measure

    def counting(sensor, *args):
        heard[sensor] += 1
        measure(sensor, *args)
    observer.standard._measure = counting
    observer.measure = counting     # the native subscriptions call it through on_measurement

    k = 0

    def publish_and_spin():
        nonlocal k
        k += 1
        # Valid native input (glider_ros.validation): stamped by the observer's clock (wall
        # time here), in the body frame.
        stamp = divmod(observer.get_clock().now().nanoseconds, NS)
        pitch = Pitch(theta=math.radians(-25.0), variance=1e-6)
        pitch.header.stamp.sec, pitch.header.stamp.nanosec = stamp
        pitch.header.frame_id = 'base_link_frd'
        pitch_pub.publish(pitch)
        p = FluidPressure(fluid_pressure=101325.0 + 1025.0 * 9.81 * 10.0, variance=1.0e4)
        p.header.stamp.sec, p.header.stamp.nanosec = stamp
        pressure_pub.publish(p)
        for _ in range(5):
            executor.spin_once(timeout_sec=0.02)
        return heard['pitch'] and heard['depth'] and odometry

    ros_testing.wait_until(publish_and_spin, timeout=30, interval=0.0,
                           message=f'heard {heard}, {len(odometry)} odometry messages')
    relaxed = {topic.rsplit('/', 2)[-2] + '/' + topic.rsplit('/', 1)[-1]: qos
               for topic, qos in observer.inputs.relaxed().items()}
    assert relaxed == {'sensors/pitch': (RELIABLE, VOLATILE),
                       'sensors/pressure': (BEST_EFFORT, VOLATILE)}
    assert observer.inputs.switches == 2
    strict = [i for i in observer.inputs.inputs if not i.relaxed]
    assert {i.topic for i in strict} >= {'control/command', 'sensors/ballast'}
    assert all(i.requested == (RELIABLE, TRANSIENT_LOCAL) for i in strict
               if i.topic != 'control/glide_path') and strict
    msg = odometry[-1]
    assert (msg.header.frame_id, msg.child_frame_id) == ('map_ned', 'base_link_frd')
    assert math.isfinite(msg.pose.pose.position.z) and msg.pose.covariance[14] > 0.0


def test_the_controller_hears_a_glide_path_from_a_default_qos_publisher(rclpy_context):
    """``ros2 topic pub control/glide_path ...`` offers the default QoS (volatile): the
    controller's latched input relaxes to it and takes the path."""
    import rclpy
    from glider_msgs.msg import GlidePath
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    from glider_control.controller_node import ControllerNode
    from glider_ros.input_qos import RELIABLE, VOLATILE
    context = rclpy_context()
    controller = ControllerNode(context=context)
    user = rclpy.create_node('user', context=context)
    executor = SingleThreadedExecutor(context=context)
    for node in (controller, user):
        executor.add_node(node)
    try:
        pub = user.create_publisher(GlidePath, 'control/glide_path', QoSProfile(depth=10))
        path = GlidePath(xi_d=math.radians(-25.0), v_d=0.35, rp3_d=0.04)

        def heard():
            pub.publish(path)
            for _ in range(5):
                executor.spin_once(timeout_sec=0.02)
            return controller._pending_path is not None

        ros_testing.wait_until(heard, timeout=30, interval=0.0,
                               message='the controller never heard the glide path')
        assert controller._pending_path[1:3] == (path.xi_d, path.v_d)
        assert list(controller.inputs.relaxed().values()) == [(RELIABLE, VOLATILE)]
    finally:
        executor.shutdown()
        destroy_nodes([controller, user])


def test_imu_and_navsatfix_inputs_reach_the_filter(rclpy_context):
    """A sensor-data Imu becomes the pitch measurement, a default-QoS NavSatFix a fix along
    the plane (1 km north of the origin parameter: x = 1 km on a plane heading north)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from scipy.spatial.transform import Rotation
    from sensor_msgs.msg import Imu, NavSatFix

    from glider_estimator.observer_node import ObserverNode
    context = rclpy_context()
    origin = [44.5, -63.5]
    observer = ObserverNode(context=context, parameter_overrides=[
        Parameter('inputs.attitude', value='imu'), Parameter('inputs.fix', value='navsatfix'),
        Parameter('inputs.origin', value=origin), Parameter('use_sim_time', value=True)])
    from rclpy.time import Time
    observer.get_clock().set_ros_time_override(Time(nanoseconds=7 * NS))    # the stamps' time
    driver = rclpy.create_node('driver', context=context)
    executor = SingleThreadedExecutor(context=context)
    for node in (observer, driver):
        executor.add_node(node)
    seen = []
    observer.standard._measure = lambda *item: seen.append(item)
    try:
        imu_pub = driver.create_publisher(Imu, 'sensors/imu', qos_profile_sensor_data)
        fix_pub = driver.create_publisher(NavSatFix, 'sensors/gps_fix', QoSProfile(depth=10))
        imu = Imu()
        x, y, z, w = Rotation.from_euler('ZYX', [math.pi / 2, math.radians(20.0), 0]).as_quat()
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = \
            float(x), float(y), float(z), float(w)
        imu.orientation_covariance = [1e-5, 0.0, 0.0, 0.0, 2e-5, 0.0, 0.0, 0.0, 3e-5]
        imu.header.stamp.sec = 7
        fix = NavSatFix(latitude=origin[0] + 1000.0 / 6_371_000.0 * 180.0 / math.pi,
                        longitude=origin[1],
                        position_covariance_type=NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN)
        fix.position_covariance[4] = 9.0
        fix.header.stamp.sec = 7

        def heard():
            imu_pub.publish(imu)
            fix_pub.publish(fix)
            for _ in range(5):
                executor.spin_once(timeout_sec=0.02)
            return seen and observer.filter.fixes

        ros_testing.wait_until(heard, timeout=30, interval=0.0,
                               message=f'measurements {seen}, fixes {observer.filter.fixes}')
        sensor, t_ns, values, variances = seen[0]
        # ENU/FLU pitch +20 deg about the left axis is 20 deg nose-down.
        assert (sensor, t_ns) == ('pitch', 7 * NS)
        assert math.degrees(values[0]) == pytest.approx(-20.0, abs=1e-9)
        assert variances[0] == 2e-5
        t_fix, x_fix, var_fix = observer.filter.fixes[0]
        assert t_fix == 7 * NS and x_fix == pytest.approx(1000.0, abs=1e-6)
        assert var_fix == 9.0
    finally:
        executor.shutdown()
        destroy_nodes([observer, driver])


def test_a_navsatfix_that_is_no_position_does_not_become_the_origin(rclpy_context,
                                                                    monkeypatch):
    """Without ``inputs.origin`` the first fix is the map origin: a first NavSatFix with a
    NaN latitude (a driver without a fix that does not say STATUS_NO_FIX) is rejected and
    not taken as the origin, so the next good fix is (before, the origin was NaN and every
    later fix was lost)."""
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import NavSatFix

    from glider_estimator.observer_node import ObserverNode
    from rclpy.time import Time
    observer = ObserverNode(context=rclpy_context(), parameter_overrides=[
        Parameter('inputs.fix', value='navsatfix'), Parameter('use_sim_time', value=True)])
    observer.get_clock().set_ros_time_override(Time(nanoseconds=8 * NS))    # the stamps' time
    try:
        bad = NavSatFix(latitude=math.nan, longitude=-63.5,
                        position_covariance_type=NavSatFix.COVARIANCE_TYPE_UNKNOWN)
        bad.header.stamp.sec = 7
        observer.standard.on_navsatfix(bad)
        assert observer.standard.origin is None and observer.filter.fixes == []
        assert observer.rejections.counts['gps fix'] == 1
        good = NavSatFix(latitude=44.5, longitude=-63.5,
                         position_covariance_type=NavSatFix.COVARIANCE_TYPE_UNKNOWN)
        good.header.stamp.sec = 8
        observer.standard.on_navsatfix(good)
        assert observer.standard.origin == (44.5, -63.5)
        assert observer.filter.fixes == [(8 * NS, 0.0, 4.0)]        # the 2 m default std
        # DIAGONAL_KNOWN with off-diagonal entries left in (a cross-term of 3 m^2 along
        # north-up): the variance along the plane's x (north) is the diagonal's north
        # variance alone, as for KNOWN here (x is north: the cross-term is not on it), and
        # the node reads the type (DIAGONAL_KNOWN: diagonal_only).
        diagonal = NavSatFix(latitude=44.5, longitude=-63.5, position_covariance=[
            4.0, 3.0, 0.0, 3.0, 9.0, 0.0, 0.0, 0.0, 25.0],
            position_covariance_type=NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN)
        diagonal.header.stamp.sec = 8
        diagonal.header.stamp.nanosec = 500_000_000
        import glider_estimator.standard_subscriptions as subs
        seen = []
        real = subs.navsatfix_to_fix

        def spy(*args):
            seen.append(args[-1])
            return real(*args)
        monkeypatch.setattr(subs, 'navsatfix_to_fix', spy)
        observer.standard.on_navsatfix(diagonal)
        assert seen == [True] and observer.filter.fixes[-1] == (8_500_000_000, 0.0, 9.0)
    finally:
        destroy_nodes([observer])
