"""The node graph (simulator, observer, controller, monitor) as real processes, in lockstep,
on this session's isolated DDS domain: the paper's section IV experiment with output
feedback, determinism, and an outside subscriber to the estimated velocity."""

import csv
import json
import time

import numpy as np
import pytest
from scipy.stats import chi2

from glider_bringup import demo
from glider_dynamics import STATE_NAMES, GlideController, IX, paper_glides, rogue, simulate
from ros_testing import BackgroundSpin


def read_trajectory(path):
    """(t, truth, estimate, covariance, command) arrays from a monitor trajectory.csv."""
    with open(path, newline='') as stream:
        rows = list(csv.DictReader(stream))
    t = np.array([float(r['t']) for r in rows])
    truth = np.array([[float(r[f'truth_{f}']) for f in STATE_NAMES] for r in rows])
    est = np.array([[float(r[f'est_{f}']) for f in STATE_NAMES] for r in rows])
    cov = np.array([[float(r[f'cov_{i}_{j}']) for i in range(11) for j in range(11)]
                    for r in rows]).reshape(-1, 11, 11)
    cmd = np.array([[float(r[k]) for k in ('u1', 'u3', 'u4')] for r in rows])
    return t, truth, est, cov, cmd


def glide_deg(s):
    return np.degrees(s[..., IX['theta']] - np.arctan2(s[..., IX['v3']], s[..., IX['v1']]))


def speed(s):
    return np.hypot(s[..., IX['v1']], s[..., IX['v3']])


class Listener:
    """An outside user's node that wants every estimate from the start: reliable,
    transient-local (so nothing published before its reader matched is lost), deep."""

    def __init__(self, node):
        from geometry_msgs.msg import TwistWithCovarianceStamped
        from glider_msgs.msg import GliderState
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node = node
        self.velocity, self.state = [], []
        node.create_subscription(TwistWithCovarianceStamped, '/glider/estimate/velocity',
                                 self.velocity.append, qos)
        node.create_subscription(GliderState, '/glider/estimate/state', self.state.append, qos)
        self._spin = BackgroundSpin(node)

    def stop(self):
        self._spin.stop()


def run_demo(launch_group_factory, out, duration=120.0, extra=None):
    """Fly the demo graph into ``out``; returns (wall seconds, simulator exit code)."""
    specs = demo.specs(out, duration, 'estimate')
    if extra:
        specs[0].args.extend(extra)
    group = launch_group_factory(*specs, ns='/glider', sim_time=True)
    start = time.monotonic()
    code = group.wait_for_exit('simulator', timeout=300)
    wall = time.monotonic() - start
    group.stop()                     # the monitor writes its files on SIGINT
    assert group.stopped_cleanly, {n: group.output(n)[-2000:] for n in group.processes}
    return wall, code


@pytest.fixture(scope='module')
def experiment(tmp_path_factory, request):
    """The 120 s demo run, with an outside listener on the estimated velocity."""
    from glider_bringup import launcher
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    import ros_testing
    request.getfixturevalue('ros_workspace')
    env = ros_testing.isolated_ros_env(request.getfixturevalue('ros_domain_id'))
    out = tmp_path_factory.mktemp('demo')
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('outside_user', context=context)
    listener = Listener(node)
    groups = []

    def factory(*specs, **kwargs):
        group = launcher.LaunchGroup(list(specs), env=env, log_dir=out / 'logs',
                                     stop_timeout=10.0, **kwargs)
        groups.append(group)
        return group.start()

    # The simulator also waits for our listener before it starts.
    wall, code = run_demo(factory, out, extra=[
        '-p', 'lockstep.ready_topics:=[estimate/state, truth/state, estimate/velocity]'])
    deadline = time.monotonic() + 10
    n_expected = sum(1 for _ in open(out / 'trajectory.csv')) - 1
    while len(listener.velocity) < n_expected - 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    listener.stop()
    yield dict(out=out, wall=wall, code=code, listener=listener,
               summary=json.loads((out / 'summary.json').read_text()),
               trajectory=read_trajectory(out / 'trajectory.csv'))
    for group in groups:
        group.stop()
    from glider_ros.node_tools import destroy_nodes
    destroy_nodes([node])
    context.try_shutdown()


def test_demo_flies_every_step_in_lockstep(experiment):
    assert experiment['code'] == 0
    t = experiment['trajectory'][0]
    assert t[0] == 0.0 and t[-1] == pytest.approx(120.0)
    assert np.allclose(np.diff(t), 0.1)
    # The speed is the benchmark's (bench/graph_speed.py: graph_rtf); a wall-clock bound here
    # would measure the machine's load.
    print(f"real-time factor {experiment['summary']['real_time_factor']:.1f}, "
          f"{experiment['wall']:.1f} s wall")


def test_converges_to_the_30_degree_glide_with_output_feedback(experiment):
    t, truth, _, _, _ = experiment['trajectory']
    k = int(np.searchsorted(t, 60.0 - 1e-9))
    assert abs(glide_deg(truth[k]) + 30.0) < 0.5
    assert abs(speed(truth[k]) - 0.30) < 0.005
    assert np.all(glide_deg(truth[:int(np.searchsorted(t, 5.0))]) < -44.5)   # on 45 till 5 s


def pure_model_gaps(t, truth):
    """|glide angle| and |speed| gaps between a graph run and the pure-model closed loop of
    glider_dynamics: full-state feedback, the same discrete LQR switched on at 5 s about the
    line through the position at 5 s, actuator limits, no noise."""
    v = rogue()
    glides = paper_glides(v)
    controller = GlideController.design(v, glides[-30], period=0.1)
    k5 = int(np.searchsorted(t, 5.0 - 1e-9))
    controller.origin = (truth[k5, IX['x']], truth[k5, IX['z']])
    ref = simulate(v, glides[-45].state(), controller, t[-1], dt=0.02, control_period=0.1,
                   enable_time=5.0, limits=True)
    ref_s = ref.s[::5]
    assert len(ref_s) == len(t)
    return (np.abs(glide_deg(truth) - glide_deg(ref_s)), np.abs(speed(truth) - speed(ref_s)))


def test_trajectory_agrees_with_the_pure_model_closed_loop(experiment):
    """With the (default) linear observer, the output-feedback transient right after
    switch-on differs from the full-state loop: the estimate of the pitch rate lags the
    20 deg pitch swing that the linearization about the 30 deg glide misrepresents (up to
    10 deg of glide angle, 3.3 cm/s around t = 8 s). From 15 s the runs agree within 1.5 deg
    and 4 mm/s, from 30 s within 1 deg and 3 mm/s (sensor and actuator noise)."""
    t, truth, _, _, _ = experiment['trajectory']
    dxi, dv = pure_model_gaps(t, truth)
    for start, tol_xi, tol_v in ((0.0, 12.0, 0.040), (15.0, 1.5, 0.004), (30.0, 1.0, 0.003)):
        m = t >= start
        print(f'from {start:.0f} s: max |dxi| {dxi[m].max():.3f} deg, max |dV| '
              f'{dv[m].max() * 1000:.2f} mm/s')
        assert dxi[m].max() < tol_xi and dv[m].max() < tol_v


def test_extended_observer_tracks_the_full_state_loop(launch, tmp_path):
    """``model: extended`` (relinearized about the estimate at each prediction) removes the
    transient gap: the output-feedback run stays within 1.5 deg and 5 mm/s of the
    full-state loop throughout."""
    specs = demo.specs(tmp_path, 60.0, 'estimate')
    specs[1].args.extend(['-p', 'model:=extended'])
    group = launch(*specs, ns='/glider', sim_time=True)
    assert group.wait_for_exit('simulator', timeout=300) == 0
    group.stop()
    t, truth, est, _, _ = read_trajectory(tmp_path / 'trajectory.csv')
    dxi, dv = pure_model_gaps(t, truth)
    print(f'extended observer: max |dxi| {dxi.max():.3f} deg, max |dV| {dv.max() * 1e3:.2f} '
          'mm/s')
    assert dxi.max() < 1.5 and dv.max() < 0.005
    late = t >= 30.0
    assert np.sqrt(np.mean((truth - est)[late][:, IX['v1']] ** 2)) < 0.005


def test_observer_errors_and_consistency(experiment):
    t, truth, est, cov, _ = experiment['trajectory']
    late = t >= 30.0 - 1e-9
    err = truth - est
    rms = np.sqrt(np.mean(err[late] ** 2, axis=0))
    assert rms[IX['v1']] < 0.005 and rms[IX['v3']] < 0.005
    # NEES of the 9 dynamic states (x is not observable), every 2 s after the transient.
    idx = list(range(2, 11))
    samples = np.where(late)[0][::20]
    nees = [err[k, idx] @ np.linalg.solve(cov[k][np.ix_(idx, idx)], err[k, idx])
            for k in samples]
    n = len(samples)
    lo, hi = chi2.ppf([0.025, 0.975], n * len(idx)) / n
    print(f'ANEES {np.mean(nees):.2f} over {n} samples, 95% band [{lo:.2f}, {hi:.2f}]; '
          f'RMS v1 {rms[IX["v1"]] * 1e3:.3f} mm/s, v3 {rms[IX["v3"]] * 1e3:.3f} mm/s')
    assert lo <= np.mean(nees) <= hi
    assert experiment['summary']['anees'] == pytest.approx(np.mean(nees))


def test_an_outside_node_gets_the_estimated_velocity(experiment):
    listener = experiment['listener']
    velocity = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m
                for m in listener.velocity}
    states = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m for m in listener.state}
    # One estimate per step (10 Hz), after the step's four sensor updates.
    assert len(listener.velocity) == len(listener.state) >= 1200
    assert set(velocity) == set(states)
    for stamp in list(states)[::97]:
        v, s = velocity[stamp], states[stamp]
        assert v.header.frame_id == 'base_link_frd'
        assert v.twist.twist.linear.x == s.v1 and v.twist.twist.linear.z == s.v3
        assert v.twist.twist.angular.y == s.omega2
        cov = np.array(v.twist.covariance).reshape(6, 6)
        P = np.array(s.covariance).reshape(11, 11)
        assert cov[0, 0] == P[IX['v1'], IX['v1']] and cov[0, 2] == P[IX['v1'], IX['v3']]


def test_fast_time_equals_the_graph_bit_for_bit(experiment, tmp_path):
    """``python -m glider_sim fly``'s cores, configs and lockstep order in one process give
    the demo graph's trajectory (120 s of the section IV experiment) bit for bit. (It also
    shows the lockstep graph deterministic for a seed, as tests/test_bag_demo.py's composed
    runs do against the separate processes: two graph runs of one seed equal one fast-time
    flight.)"""
    from glider_sim import fast_time
    from test_fast_time import assert_same_trajectory
    run = fast_time.fly(fast_time.load_flight('section4'), out_dir=tmp_path)
    n = assert_same_trajectory(experiment['out'] / 'trajectory.csv',
                               tmp_path / 'trajectory.csv', 'section IV')
    assert n == 1201 and run.lost is None
    print(f'{n} rows equal; fast time {run.real_time_factor:.0f}x real time')
