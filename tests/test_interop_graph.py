"""Interop with real processes: a user's driver with ``qos_profile_sensor_data`` publishing
sensor_msgs/Imu and FluidPressure (tests/nodes/sensor_driver.py, its own process) feeds
the observer (``inputs.attitude: imu``, ``inputs.depth: pressure``) in the lockstep graph;
its estimate converges as the native-input run's does (the same flight in fast time,
which equals the native graph bit for bit, tests/test_graph.py)."""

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
    request.getfixturevalue('ros_workspace')
    env = ros_testing.isolated_ros_env(request.getfixturevalue('ros_domain_id'))
    out = tmp_path_factory.mktemp('interop')
    nodes = demo.graph(out, DURATION, 'estimate', bag=False)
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
    logs = {name: group.output(name) for name in group.processes}
    yield dict(out=out, code=code, logs=logs)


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
