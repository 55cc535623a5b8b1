"""The demo's bag, end to end with real processes on this session's DDS domain: the demo
writes one MCAP bag into --out DIR and prints its path; independent readers (rosbags,
mcap_ros2) decode every message from the schemas in the file; the bag holds every message
the graph published; replaying its sensor and command topics into a fresh observer gives
the recorded estimates again; and the plots render."""

import csv
import json
import subprocess
import sys
from collections import Counter

import pytest

from bench.benchlib import json_line
from glider_bringup import demo
from glider_dynamics import STATE_NAMES
from ros_testing import REPO_ROOT, BackgroundSpin

NS = 1_000_000_000
STEPS = 1201                       # 120 s at 0.1 s, both ends included
SENSORS = ('pitch', 'moving_mass', 'ballast', 'depth')
REPLAY = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
BRINGUP = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bringup' / 'lib' / 'glider_bringup'


def run_demo(out, request, *args):
    """``ros2 run glider_bringup demo --out DIR ARGS`` as a user runs it (120 s of
    simulated time; ./scripts/demo.sh runs the same), on this session's domain."""
    import ros_testing
    request.getfixturevalue('ros_workspace')
    env = ros_testing.isolated_ros_env(request.getfixturevalue('ros_domain_id'))
    return subprocess.run([str(BRINGUP / 'demo'), '--out', str(out), *args],
                          capture_output=True, text=True, env=env, timeout=300)


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory, request):
    """The demo with every node in a process of its own (the default)."""
    out = tmp_path_factory.mktemp('demo_bag') / 'run'
    result = run_demo(out, request)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    bags = sorted(out.glob('*.mcap'))
    return dict(out=out, stdout=result.stdout, bags=bags, bag=bags[0] if bags else None)


def finished(out):
    """The ``finished`` line of the simulator of the run in ``out`` (docs/lockstep.md)."""
    for path in sorted((out / 'logs').glob('*.log')):
        line = json_line(path.read_text(errors='replace'), 'finished')
        if line is not None:
            return line
    raise AssertionError(f'no finished line in {out / "logs"}')


def clock_resent(out):
    """How many times the simulator of the run in ``out`` sent a waiting step's /clock
    again: the bag holds those ticks too."""
    return finished(out)['clock_resent']


def reasks(out):
    """Steps the simulator of the run in ``out`` asked again after a stall (a loaded
    machine): it published the step's /clock, sensors and lockstep step again, and the
    nodes that had answered it answered again, with the same estimate and command."""
    return finished(out)['reasks']


def bag_stamps(path):
    """``{topic: [stamp, ...]}`` of every message of the bag, in its order: the header's
    stamp, /clock's clock [ns]."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            t = msg.clock if channel.topic == '/clock' else msg.header.stamp
            out.setdefault(channel.topic, []).append(t.sec * NS + t.nanosec)
    return out


def first_of_each_stamp(messages):
    """``messages`` without the copies of a stamp sent again (a step asked again), which
    must equal the first."""
    out = {}
    for msg in messages:
        first = out.setdefault(stamp(msg), msg)
        assert state_values(first) == state_values(msg), stamp(msg)
    return list(out.values())


def stamp(msg):
    from glider_ros.conversions import time_to_ns
    return time_to_ns(msg.header.stamp)


def state_values(msg):
    return [getattr(msg, f) for f in STATE_NAMES] + list(msg.covariance)


def bag_messages(path, topic, cls):
    from glider_bag.reader import BagReader
    from rclpy.serialization import deserialize_message
    return [deserialize_message(m.data, cls) for m in BagReader(path).messages([topic])]


def test_demo_specs_add_the_recorder_and_the_start_handshake(tmp_path):
    with_bag = demo.specs(tmp_path, 10.0, 'estimate')
    assert [(s.package, s.executable) for s in with_bag][-1] == ('glider_bag', 'recorder')
    assert 'lockstep.ready_topics:=[estimate/state, truth/state, recorder/ready]' in \
        with_bag[0].args
    assert f'output_dir:={tmp_path}' in with_bag[-1].args
    without = demo.specs(tmp_path, 10.0, 'estimate', bag=False)
    assert 'recorder' not in [s.executable for s in without]
    assert 'lockstep.ready_topics:=[estimate/state, truth/state]' in without[0].args


def test_demo_writes_one_bag_into_out_and_prints_its_path(demo_run):
    out, bags = demo_run['out'], demo_run['bags']
    assert len(bags) == 1
    assert bags[0].name.startswith('glider_') and bags[0].suffix == '.mcap'
    assert f'bag: {bags[0]}' in demo_run['stdout'].splitlines()
    assert demo_run['stdout'].startswith('demo.sh: ROS domain ')     # its own, printed
    assert (out / 'trajectory.csv').is_file() and (out / 'summary.json').is_file()
    assert bags[0].name in demo_run['stdout'].splitlines()[-1]          # the outputs line


def test_rosbags_decodes_every_message_of_every_topic_from_the_stored_schemas(demo_run):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    counts, types = Counter(), {}
    # An empty default typestore: every type must come from the schemas in the file.
    with AnyReader([demo_run['bag']], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] += 1
            types[connection.topic] = connection.msgtype
            if connection.topic == '/glider/estimate/state':
                assert len(msg.covariance) == 121
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert types['/glider/sensors/pitch'] == 'glider_msgs/msg/Pitch'
    assert types['/glider/estimate/velocity'] == 'geometry_msgs/msg/TwistWithCovarianceStamped'
    assert types['/clock'] == 'rosgraph_msgs/msg/Clock'
    assert counts['/glider/truth/state'] == STEPS and sum(counts.values()) > 10 * STEPS
    profile = qos['/glider/sensors/pitch'][0]
    assert (profile.reliability.name, profile.durability.name) == ('RELIABLE', 'TRANSIENT_LOCAL')
    assert qos['/clock'][0].durability.name == 'VOLATILE'


def test_mcap_ros2_decodes_every_message(demo_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(demo_run['bag'], 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        total = reader.get_summary().statistics.message_count
        decoded = Counter(channel.topic for _, channel, _, _ in reader.iter_decoded_messages())
    assert sum(decoded.values()) == total
    assert decoded['/glider/sensors/depth'] == STEPS + reasks(demo_run['out'])


def test_bag_holds_every_message_the_graph_published(demo_run):
    """4 sensors x 1201 steps; the lockstep step, the truth and /clock once per step; one
    estimate (state and velocity) per step and one command per estimate: all in the bag, and
    agreeing with what the monitor recorded. On a loaded machine a step can stall and be
    asked again: its /clock, sensors and lockstep step are then in the bag twice, and the
    estimate and command of a node that had answered it too."""
    from glider_bag.reader import BagReader
    from glider_msgs.msg import GliderState
    bag = demo_run['bag']
    info = BagReader(bag).scan()
    assert info.finished and not info.problems
    counts = {name: t.count for name, t in info.topics.items()}
    stamps = bag_stamps(bag)
    again = reasks(demo_run['out'])
    for topic in [f'/glider/sensors/{s}' for s in SENSORS] + ['/glider/lockstep/step']:
        assert len(set(stamps[topic])) == STEPS and counts[topic] == STEPS + again, topic
    assert len(set(stamps['/clock'])) == STEPS
    assert counts['/clock'] == STEPS + again + clock_resent(demo_run['out'])
    for topic in ('/glider/estimate/state', '/glider/estimate/velocity',
                  '/glider/estimate/odometry', '/glider/control/command'):
        assert len(set(stamps[topic])) == STEPS and STEPS <= counts[topic] <= STEPS + again
        counts[topic] = len(set(stamps[topic]))
    for topic in [f'/glider/sensors/{s}' for s in SENSORS] + ['/glider/lockstep/step',
                                                              '/clock']:
        counts[topic] = len(set(stamps[topic]))
    expected = {f'/glider/sensors/{s}': STEPS for s in SENSORS}
    expected.update({'/glider/truth/state': STEPS, '/clock': STEPS,
                     '/glider/lockstep/step': STEPS,
                     '/glider/estimate/state': STEPS, '/glider/estimate/velocity': STEPS,
                     '/glider/estimate/odometry': STEPS,
                     '/glider/control/command': STEPS,
                     # published by the controller only on a set_glide_path request
                     '/glider/control/glide_path': 0})
    # The GPS fix: once a second while the truth is within 0.5 m of the surface.
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(bag, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        expected['/glider/sensors/position_fix'] = sum(
            1 for _, _, _, m in reader.iter_decoded_messages(topics=['/glider/truth/state'])
            if m.header.stamp.nanosec == 0 and m.z <= 0.5)
    assert expected['/glider/sensors/position_fix'] >= 1
    for topic, n in expected.items():
        assert counts.pop(topic) == n, topic
    assert set(counts) == {'/glider/diagnostics'} and counts['/glider/diagnostics'] >= 1
    # The recorder's own account: everything it received was written.
    log = (demo_run['out'] / 'logs' / 'recorder.log').read_text()
    report = json_line(log, 'recorded')
    assert all(c['received'] == c['written'] for c in report['topics'].values())
    assert report['topics']['/glider/estimate/state']['written'] == \
        len(stamps['/glider/estimate/state'])
    # Against the monitor: one row per truth stamp, the last estimate of each stamp.
    with open(demo_run['out'] / 'trajectory.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == STEPS
    truth = {stamp(m): m for m in bag_messages(bag, '/glider/truth/state', GliderState)}
    estimate = {stamp(m): m for m in first_of_each_stamp(
        bag_messages(bag, '/glider/estimate/state', GliderState))}
    assert len(truth) == len(estimate) == STEPS
    for row in rows:
        t = round(float(row['t']) * NS)
        assert [float(row[f'truth_{f}']) for f in STATE_NAMES] == \
            [getattr(truth[t], f) for f in STATE_NAMES]
        est = estimate[t]
        assert [float(row[f'est_{f}']) for f in STATE_NAMES] == \
            [getattr(est, f) for f in STATE_NAMES]
    # Log times are simulated time, from the first step on: the recorder's clock at each
    # arrival, which can lag the last stamp when a step's messages come before its /clock
    # tick (two topics: no order between them; run 120: 119.9 s).
    assert info.start_time == 0 and 0 < info.end_time <= 120 * NS


class Listener:
    """Collects estimates in a thread (an executor on its own context). Transient-local,
    as the observer offers them: discovery is not symmetric, so the observer's writer may
    match this reader after the reader saw the writer (and after the first estimates)."""

    def __init__(self, node, topic):
        from glider_msgs.msg import GliderState
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        self.messages = []
        self.subscription = node.create_subscription(
            GliderState, topic, self.messages.append,
            QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._spin = BackgroundSpin(node)

    def stop(self):
        self._spin.stop()


def test_replay_into_a_fresh_observer_reproduces_the_recorded_estimates(
        demo_run, launch, ros_node, ros_env, wait_until):
    """Only the sensor, lockstep-step and command topics are played, in lockstep with the
    observer (one estimate per step message), so the result does not depend on the load:
    every estimate equals the recorded one, bit for bit and in order."""
    from glider_msgs.msg import GliderState, PositionFix
    from glider_bringup.launcher import NodeSpec
    bag = demo_run['bag']
    recorded = bag_messages(bag, '/glider/estimate/state', GliderState)
    listener = Listener(ros_node('estimate_listener'), '/glider/estimate/state')
    group = launch(NodeSpec('glider_estimator', 'observer', [
        '--ros-args', '--params-file', demo.config('glider_estimator', 'observer.yaml')]),
        ns='/glider', sim_time=True)
    try:
        # The listener must have matched the observer's publisher before the replay: with
        # the writer's history (1000) it then gets every estimate, however late the match.
        wait_until(lambda: listener.subscription.get_publisher_count() >= 1, 60,
                   message='the listener never matched the observer')
        result = subprocess.run(
            [str(REPLAY), str(bag), '--topics', '/glider/sensors/*', '/glider/lockstep/step',
             '/glider/control/command', '--clock', '--rate', '1000', '--wait-for-subscribers',
             '--lockstep', '/glider/estimate/state', '--lockstep-inputs',
             '/glider/lockstep/step'],
            capture_output=True, text=True, env=ros_env, timeout=240)
        assert result.returncode == 0, result.stderr
        assert 'lockstep timeouts' not in result.stdout, result.stdout
        fixes = len(bag_messages(bag, '/glider/sensors/position_fix', PositionFix))
        # A step asked again in the recorded run is played twice (its sensors, its step
        # and the command answered again): the observer publishes its estimate again.
        again = reasks(demo_run['out'])
        played = 5 * (STEPS + again) + fixes + len(bag_stamps(bag)['/glider/control/command'])
        assert f'played {played} messages on 7 topics' in result.stdout
        wait_until(lambda: len({stamp(m) for m in listener.messages}) >= STEPS, 30,
                   message=f'{len(listener.messages)} of {len(recorded)} estimates')
    finally:
        listener.stop()
    replayed, recorded = first_of_each_stamp(listener.messages), first_of_each_stamp(recorded)
    assert len(replayed) == len(recorded) == STEPS
    assert [stamp(m) for m in replayed] == [stamp(m) for m in recorded]
    different = [stamp(a) for a, b in zip(recorded, replayed)
                 if state_values(a) != state_values(b)]
    assert not different, f'{len(different)} stamps differ, first at {different[0] / NS} s'
    assert 'rejected' not in group.output('observer')


def test_the_demo_draws_figures_8_to_10_into_its_run_folder(demo_run, tmp_path):
    # plot_bag's figures, drawn by the demo from its bag (glider_bringup.demo.draw_figures;
    # ``plot_bag BAG`` draws the same with the same function).
    names = ['demo_glide_path.png', 'demo_motion.png', 'demo_actuators.png']
    for name in names:
        data = (demo_run['out'] / name).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 20000
    assert ', '.join(names) in demo_run['stdout'].splitlines()[-1]      # the outputs line
    bad = tmp_path / 'not_a_bag.mcap'
    bad.write_text('hello')
    result = subprocess.run([sys.executable, str(REPO_ROOT / 'scripts' / 'plot_bag.py'),
                             str(bad)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert len(result.stderr.splitlines()) == 1 and 'not an MCAP file' in result.stderr


def test_a_looping_vehicles_measured_pitch_dots_sit_on_its_unwrapped_pitch():
    """The pitch sensor reads +-pi; the states are unwrapped. Through two loops the dots are
    moved by whole turns onto the truth's curve (the estimate's without a truth), and left as
    measured with neither."""
    import numpy as np

    from glider_bringup.plot_bag import curves
    t = np.linspace(0.0, 100.0, 401)
    theta = np.linspace(-0.5, 4.0 * np.pi, t.size)           # two loops and a bit
    states = np.zeros((t.size, len(STATE_NAMES)))
    states[:, STATE_NAMES.index('theta')] = theta
    measured = np.angle(np.exp(1j * (theta[::4] + 0.01)))     # wrapped, 0.01 rad off
    assert measured.max() < np.pi and np.ptp(theta[::4] - measured) > 12.0
    for key in ('truth', 'estimate'):
        data = {key: (t.tolist(), states.tolist()), 'pitch': (t[::4].tolist(),
                                                              measured[:, None].tolist())}
        dots = {c.label: c for c in curves(data)}['pitch measured'].values['theta']
        assert np.allclose(dots, theta[::4] + 0.01, atol=1e-9)
    alone = curves({'pitch': (t[::4].tolist(), measured[:, None].tolist())})
    assert np.array_equal(alone[0].values['theta'], measured)
    # A truth that is not finite somewhere leaves those dots as measured, not lost.
    states[200:, STATE_NAMES.index('theta')] = np.nan
    data = {'truth': (t.tolist(), states.tolist()), 'pitch': (t[::4].tolist(),
                                                              measured[:, None].tolist())}
    dots = {c.label: c for c in curves(data)}['pitch measured'].values['theta']
    assert np.allclose(dots[:50], theta[:200:4] + 0.01, atol=1e-9)
    assert np.array_equal(dots[51:], measured[51:])


@pytest.mark.parametrize('compose', ['onboard', 'all'])
def test_composed_demo_gives_the_same_outputs(demo_run, compose, tmp_path_factory, request):
    """``--compose onboard`` (observer and controller in one process) and ``--compose all``
    (every node in one process) fly the same run: trajectory.csv is the same bit for bit
    as with separate processes, the summary the same but for the wall time, and the bag
    has the same messages (but the diagnostics, published on a wall-clock timer)."""
    out = tmp_path_factory.mktemp(f'demo_{compose}') / 'run'
    # Without the figures (7 s of a 18 s run): they are drawn from the bag, checked above.
    result = run_demo(out, request, '--compose', compose, '--no-plots')
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert (out / 'trajectory.csv').read_bytes() == \
        (demo_run['out'] / 'trajectory.csv').read_bytes()
    timing = ('wall_time', 'real_time_factor')
    ours, theirs = (json.loads((d / 'summary.json').read_text())
                    for d in (out, demo_run['out']))
    assert {k: v for k, v in ours.items() if k not in timing} == \
        {k: v for k, v in theirs.items() if k not in timing}
    (bag,) = sorted(out.glob('*.mcap'))
    assert f'bag: {bag}' in result.stdout.splitlines()
    # Each stamp once: less the ticks a waiting step sent again and the steps asked again
    # after a stall (on a loaded machine; their number varies).
    counts = [{name: len(set(stamps)) for name, stamps in bag_stamps(b).items()
               if not name.endswith('/diagnostics')} for b in (bag, demo_run['bag'])]
    assert counts[0] == counts[1]
    logs = sorted(p.name for p in (out / 'logs').iterdir())
    assert logs == (['all.log'] if compose == 'all' else
                    ['monitor.log', 'onboard.log', 'recorder.log', 'simulator.log'])
