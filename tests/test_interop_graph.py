"""Interop with real processes: a user's driver with ``qos_profile_sensor_data`` publishing
sensor_msgs/Imu and FluidPressure (tests/nodes/sensor_driver.py, its own process) feeds
the observer (``inputs.attitude: imu``, ``inputs.depth: pressure``) in the lockstep graph;
its estimate converges as the native-input run's does (the same flight in fast time,
which equals the native graph bit for bit, tests/test_graph.py). An outside subscriber
with the default QoS receives the estimate as nav_msgs/Odometry."""

import sys

import numpy as np
import pytest

import ros_testing
from glider_dynamics import IX

DURATION = 30.0
#: The driver relays the same noisy sensor values (same seed) through a quaternion and a
#: pressure: the estimates may differ by the conversions' round-off and, should a
#: best-effort message be lost, by one step fused without it. Tolerances: the velocity
#: errors after 15 s within 25 % + 0.02 mm/s of the native run's, the estimates within
#: 0.05 mm/s of them at every step.
RMS_FACTOR, RMS_SLACK, EST_TOL = 1.25, 2e-5, 5e-5


@pytest.fixture(scope='module')
def driver_run(tmp_path_factory, request):
    from glider_bringup import demo, launcher
    from glider_bringup.layout import node_specs
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.qos import QoSProfile
    from rclpy.signals import SignalHandlerOptions
    request.getfixturevalue('ros_workspace')
    domain = request.getfixturevalue('ros_domain_id')
    env = ros_testing.isolated_ros_env(domain)
    out = tmp_path_factory.mktemp('interop')
    context = Context()
    rclpy.init(context=context, domain_id=domain,
               signal_handler_options=SignalHandlerOptions.NO)
    user = rclpy.create_node('odometry_user', context=context)
    odometry = []
    sub = user.create_subscription(Odometry, '/glider/estimate/odometry', odometry.append,
                                   QoSProfile(depth=1000))       # the default QoS, deep
    spin = ros_testing.BackgroundSpin(user)
    nodes = demo.graph(out, DURATION, 'estimate', bag=False)
    simulator = nodes[0]
    # The start also waits until the observer's writer of the odometry has matched our
    # (volatile) reader: what it publishes before is not for us. Our side's match is not
    # that (the two participants match each other's endpoints separately; a fresh clone
    # lost the first 43 estimates). So once our reader sees the writer, we call one of the
    # observer's parameter services: its answer reaches us only after the observer matched
    # our response reader, announced after the odometry reader on the same reliable
    # discovery channel. Then we announce it on test/odometry_ready, a topic we publish and
    # read ourselves, as the recorder announces recorder/ready.
    simulator.overrides['lockstep.ready_topics'] = '[estimate/state, truth/state, ' \
        'estimate/odometry, test/odometry_ready]'
    from rcl_interfaces.srv import ListParameters
    from std_msgs.msg import Empty
    client = user.create_client(ListParameters, '/glider/observer/list_parameters')
    ready, calls, ticks = [], [], [0]

    def announce():
        if ready or sub.get_publisher_count() < 1 or not client.service_is_ready():
            return
        if any(call.done() for call in calls):
            ready.append(user.create_publisher(Empty, '/glider/test/odometry_ready', 1))
            user.create_subscription(Empty, '/glider/test/odometry_ready', lambda m: None, 1)
            return
        if ticks[0] % 20 == 0:          # again every 20 ticks: a request sent before the
            calls.append(client.call_async(ListParameters.Request()))   # match is lost
        ticks[0] += 1
    user.create_timer(0.05, announce)
    observer = next(n for n in nodes if n.name == 'observer')
    observer.overrides.update({'inputs.attitude': 'imu', 'inputs.depth': 'pressure'})
    driver = launcher.CommandSpec([sys.executable,
                                   str(ros_testing.TEST_NODES_DIR / 'sensor_driver.py'),
                                   '--ros-args', '-r', '__ns:=/glider'])
    group = launcher.LaunchGroup(node_specs(nodes, 'none') + [driver], env=env,
                                 log_dir=out / 'logs', stop_timeout=10.0, ns='/glider',
                                 sim_time=True, echo=lambda line: None).start()
    try:
        code = group.wait_for_exit('simulator', timeout=120)
    finally:
        group.stop()
        spin.stop()
        from glider_ros.node_tools import destroy_nodes
        destroy_nodes([user])
        context.try_shutdown()
    logs = {name: group.output(name) for name in group.processes}
    yield dict(out=out, code=code, logs=logs, odometry=odometry)


def test_a_sensor_data_driver_feeds_the_observer_like_native_inputs(driver_run, tmp_path):
    from glider_sim import fast_time
    from test_graph import read_trajectory
    assert driver_run['code'] == 0, driver_run['logs']['simulator'][-3000:]
    observer_log = driver_run['logs']['observer']
    # The observer said once per topic what it did and how to avoid it.
    for topic in ('sensors/imu', 'sensors/pressure'):
        lines = [line for line in observer_log.splitlines()
                 if f'/glider/{topic}: a publisher offers best_effort/volatile' in line]
        assert len(lines) == 1, observer_log[-3000:]
        assert 'subscribing best_effort/volatile' in lines[0] and 'DATA_QOS' in lines[0]
    assert 'driver matched' in driver_run['logs']['sensor_driver']

    t, truth, est, _, _ = read_trajectory(driver_run['out'] / 'trajectory.csv')
    native = fast_time.fly(fast_time.load_flight('section4'), duration=DURATION,
                           out_dir=tmp_path)
    assert len(t) == len(native.t) == int(DURATION / 0.1) + 1
    assert np.isfinite(est).all()
    late = t >= 15.0
    for name in ('v1', 'v3'):
        i = IX[name]
        rms = np.sqrt(np.mean((est[late, i] - truth[late, i]) ** 2))
        rms_native = np.sqrt(np.mean((native.estimate[late, i] - native.truth[late, i]) ** 2))
        print(f'{name}: RMS error after 15 s {rms * 1e3:.4f} mm/s with the driver, '
              f'{rms_native * 1e3:.4f} mm/s native')
        assert rms <= RMS_FACTOR * rms_native + RMS_SLACK
        diff = np.max(np.abs(est[:, i] - native.estimate[:, i]))
        print(f'{name}: largest estimate difference {diff * 1e3:.2e} mm/s')
        assert diff <= EST_TOL


def test_a_default_qos_subscriber_receives_the_estimate_as_odometry(driver_run):
    from test_graph import read_trajectory
    t, _, est, cov, _ = read_trajectory(driver_run['out'] / 'trajectory.csv')
    by_stamp = {round(float(ti) * 10): i for i, ti in enumerate(t)}
    received = driver_run['odometry']
    # Volatile: what was published before its reader matched is not replayed to it; the
    # start waited for it, so that is at most the first steps.
    assert len(received) >= len(t) - 5, len(received)
    for msg in received:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        i = by_stamp[round(stamp * 10)]
        assert (msg.header.frame_id, msg.child_frame_id) == ('map_ned', 'base_link_frd')
        p = msg.pose.pose.position
        assert (p.x, p.z) == (est[i, IX['x']], est[i, IX['z']])
        assert msg.twist.twist.linear.x == est[i, IX['v1']]
        assert msg.pose.covariance[14] == cov[i, IX['z'], IX['z']]
