"""The recorder as a real process on this session's DDS domain: bursts at 1 kHz and as fast
as a publisher can go lose nothing, SIGTERM finalizes the file, SIGKILL leaves a readable
prefix, topics are picked up as they appear, and bad settings are rejected without
stopping the recorder."""

import json
import os
import re
import signal
import threading
import time

import pytest

from glider_bringup.launcher import NodeSpec
from ros_testing import REPO_ROOT, BackgroundSpin

NS = 1_000_000_000


def recorder_spec(out, *params):
    args = ['--ros-args', '-p', f'output_dir:={out}']
    for p in params:
        args += ['-p', p]
    return NodeSpec('glider_bag', 'recorder', args)


def recorded_report(group):
    """The recorder's ``recorded: {json}`` line."""
    lines = [x for x in group.output('recorder').splitlines() if x.startswith('recorded: ')]
    assert lines, group.output('recorder')[-3000:]
    return json.loads(lines[-1][len('recorded: '):])


def pitch(i):
    from glider_msgs.msg import Pitch
    msg = Pitch(theta=float(i))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i * 1_000_000, NS)
    return msg


def thetas(path, topic):
    from glider_bag.reader import BagReader
    from glider_msgs.msg import Pitch
    from rclpy.serialization import deserialize_message
    return [deserialize_message(m.data, Pitch).theta
            for m in BagReader(path).messages([topic])]


def publish_paced(pub, n, rate_hz, start=0):
    """Publish ``n`` pitch messages at ``rate_hz`` (pacing, not synchronisation)."""
    t0 = time.monotonic()
    for i in range(n):
        delay = t0 + i / rate_hz - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        pub.publish(pitch(start + i))
    return time.monotonic() - t0


def test_bursts_at_1khz_and_flat_out_lose_nothing(launch, ros_node, wait_until, tmp_path):
    """5000 messages at 1 kHz on the glider data QoS, then 10000 as fast as one Python
    publisher can send them (the recorder's 10000-deep reliable queue absorbs what it has
    not taken yet). Reliable delivery repairs losses from the publisher's history, so a
    flat-out burst needs a publisher history as deep as the burst (RECORDING_QOS here);
    with DATA_QOS (1000) DDS itself drops part of a 10000-message flood on a busy host."""
    import rclpy
    from glider_msgs.msg import Pitch
    from glider_ros.qos import DATA_QOS, RECORDING_QOS
    from mcap.reader import make_reader

    node = ros_node('burst_publisher')
    burst = node.create_publisher(Pitch, '/glider/test/burst', DATA_QOS)
    flood = node.create_publisher(Pitch, '/glider/test/flood', RECORDING_QOS)
    group = launch(recorder_spec(tmp_path, 'file_name:=burst.mcap',
                                 'topics:=[test/burst, test/flood]'), ns='/glider')
    wait_until(lambda: burst.get_subscription_count() and flood.get_subscription_count(), 30,
               message='the recorder did not subscribe')
    wall = publish_paced(burst, 5000, 1000.0)     # at most 1 kHz; slower on a busy host
    t0 = time.monotonic()
    for i in range(10000):
        flood.publish(pitch(i))
    flood_wall = time.monotonic() - t0
    for pub in (burst, flood):
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
    group.stop()
    assert group.stopped_cleanly, group.output('recorder')[-3000:]

    report = recorded_report(group)
    assert report['topics'] == {
        '/glider/test/burst': {'received': 5000, 'written': 5000, 'lost': 0},
        '/glider/test/flood': {'received': 10000, 'written': 10000, 'lost': 0}}
    path = tmp_path / 'burst.mcap'
    assert thetas(path, '/glider/test/burst') == [float(i) for i in range(5000)]
    assert thetas(path, '/glider/test/flood') == [float(i) for i in range(10000)]
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary.statistics.message_count == 15000
    from glider_bag.reader import BagReader
    logs = [m.log_time for m in BagReader(path).messages(['/glider/test/flood'])]
    span = (logs[-1] - logs[0]) / NS
    print(f'flood: published 10000 in {flood_wall:.2f} s ({10000 / flood_wall:.0f} msg/s); '
          f'recorder took them over {span:.2f} s ({9999 / span:.0f} msg/s); '
          f'1 kHz burst of 5000 published in {wall:.2f} s')


def test_sigterm_finalizes_topics_appear_late_and_bad_settings_are_rejected(
        launch, ros_node, wait_until, tmp_path):
    import rclpy
    from glider_msgs.msg import Pitch
    from glider_ros.qos import DATA_QOS
    from mcap.reader import make_reader

    existing = tmp_path / 'keep.mcap'
    existing.write_bytes(b'an earlier recording')
    node = ros_node('late_publisher')
    group = launch(recorder_spec(tmp_path, 'file_name:=keep.mcap', 'compression:=bogus',
                                 'chunk_size:=-5', 'ready.wait_for:=[late/topic]'),
                   ns='/glider')
    wait_until(lambda: '/glider/recorder' in [
        ns.rstrip('/') + '/' + n for n, ns in node.get_node_names_and_namespaces()], 30,
        message='recorder node not up')
    # Topics that appear after the recorder started (one outside its namespace).
    late = node.create_publisher(Pitch, '/glider/late/topic', DATA_QOS)
    outside = node.create_publisher(Pitch, '/elsewhere/topic', DATA_QOS)
    wait_until(lambda: late.get_subscription_count(), 30, message='late topic not recorded')
    # The handshake: announced once late/topic is recorded.
    wait_until(lambda: node.count_publishers('/glider/recorder/ready') == 1
               and node.count_subscribers('/glider/recorder/ready') == 1, 10)
    for i in range(100):
        late.publish(pitch(i))
        outside.publish(pitch(i))
    assert late.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    assert outside.get_subscription_count() == 0

    group.processes['recorder'].signal_group(signal.SIGTERM)
    assert group.wait_for_exit('recorder', timeout=30) == 0
    report = recorded_report(group)
    assert existing.read_bytes() == b'an earlier recording'      # never overwritten
    path = tmp_path / 'keep-2.mcap'
    assert report['files'] == [str(path)]
    assert report['topics'] == {
        '/glider/late/topic': {'received': 100, 'written': 100, 'lost': 0}}
    assert report['rejected'] == {'parameter': 3}                 # name taken, 2 bad values
    output = group.output('recorder')
    assert 'keep.mcap exists (set overwrite:=true to replace it); recording to' in output
    assert "compression='bogus': must be one of zstd, lz4, none" in output
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
    assert summary is not None and summary.statistics.message_count == 100
    assert {i.compression for i in summary.chunk_indexes} == {'zstd'}    # the default
    assert thetas(path, '/glider/late/topic') == [float(i) for i in range(100)]


def test_sigkill_leaves_a_readable_prefix(launch, ros_node, wait_until, tmp_path, ros_env):
    import subprocess
    from glider_bag.reader import BagReader
    from glider_msgs.msg import Pitch
    from glider_ros.qos import DATA_QOS

    node = ros_node('steady_publisher')
    pub = node.create_publisher(Pitch, '/glider/test/steady', DATA_QOS)
    group = launch(recorder_spec(tmp_path, 'file_name:=killed.mcap', 'chunk_size:=4096',
                                 'flush_period:=0.2', 'topics:=[test/steady]'), ns='/glider')
    wait_until(lambda: pub.get_subscription_count(), 30)
    path = tmp_path / 'killed.mcap'
    stop = threading.Event()
    sent = []

    def publish():
        t0 = time.monotonic()
        while not stop.is_set():
            delay = t0 + len(sent) / 1000.0 - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            pub.publish(pitch(len(sent)))
            sent.append(1)

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    try:
        wait_until(lambda: BagReader(path).scan().message_count >= 1500, 30,
                   message='the recorder wrote no chunks')
        group.processes['recorder'].signal_group(signal.SIGKILL)
        assert group.wait_for_exit('recorder', timeout=10) == -signal.SIGKILL
    finally:
        stop.set()
        thread.join(5)
    info = BagReader(path).scan()
    assert not info.finished
    (problem,) = info.problems
    assert 'not finalized' in str(problem) or 'truncated' in str(problem)
    got = thetas(path, '/glider/test/steady')
    assert len(got) >= 1500 and got == [float(i) for i in range(len(got))]
    assert len(got) < len(sent)
    exe = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
    result = subprocess.run([str(exe), '--info', str(path)],
                            capture_output=True, text=True, env=ros_env, timeout=60)
    assert result.returncode == 0 and 'NOT FINALIZED' in result.stdout, result
    # rosbags and mcap refuse the killed bag; repaired, both read all of its prefix.
    from test_bag_reliability import read_back, repair
    from rosbags.highlevel import AnyReader
    with pytest.raises(Exception):
        with AnyReader([path]) as reader:
            list(reader.messages())
    fixed = tmp_path / 'fixed.mcap'
    assert repair(path, fixed).returncode == 0
    rosbags, mcap, _ = read_back(fixed)
    assert rosbags['/glider/test/steady'] == mcap['/glider/test/steady'] == len(got)


@pytest.mark.parametrize('split', ['split.max_size:=20000', 'split.max_duration:=0.5'])
def test_split_recording_is_a_numbered_series_that_loses_nothing(launch, ros_node, wait_until,
                                                                 tmp_path, split):
    import rclpy
    from glider_bag.reader import BagReader
    from glider_msgs.msg import Pitch
    from glider_ros.qos import DATA_QOS

    node = ros_node('split_publisher')
    pub = node.create_publisher(Pitch, '/glider/test/split', DATA_QOS)
    group = launch(recorder_spec(tmp_path, 'file_name:=run.mcap', 'chunk_size:=2048', split,
                                 'topics:=[test/split]'), ns='/glider')
    wait_until(lambda: pub.get_subscription_count(), 30)
    publish_paced(pub, 1500, 1000.0)
    assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    group.stop()
    assert group.stopped_cleanly
    files = recorded_report(group)['files']
    assert files[0] == str(tmp_path / 'run_0.mcap')
    infos = [BagReader(f).scan() for f in files]
    assert all(i.finished for i in infos)
    got = [t for f in files for t in thetas(f, '/glider/test/split')]
    assert got == [float(i) for i in range(1500)]
    if 'max_size' in split:
        assert len(files) > 1 and all(os.path.getsize(f) < 20000 + 8192 for f in files[:-1])
    else:
        # Log time is receive time, so how many files there are depends on how the
        # recorder was scheduled; but each spans less than 0.5 s, and a new one began only
        # when the message would have made the previous one span 0.5 s or more.
        assert all(i.duration < NS // 2 for i in infos)
        assert all(b.start_time - a.start_time >= NS // 2 for a, b in zip(infos, infos[1:]))


class Collector:
    """Messages of some topics, collected by an executor in a thread, with arrival times."""

    def __init__(self, node, topics):
        self.got = {topic: [] for topic in topics}
        for topic, cls in topics.items():
            node.create_subscription(
                cls, topic, lambda m, t=topic: self.got[t].append((time.monotonic(), m)), 1000)
        self._spin = BackgroundSpin(node)

    def stop(self):
        self._spin.stop()


@pytest.mark.parametrize('first_clock', [1_700_000_000 * NS, 0, None])
def test_with_sim_time_what_arrives_before_the_first_clock_gets_its_time_not_0(
        rclpy_context, tmp_path, capsys, first_clock):
    """use_sim_time: the clock reads 0 until its first /clock, so a latched message taken
    before it was logged at 0, ahead of a simulated time like the wall clock's (a real
    flight replayed with --clock): a replay of the bag then waited 54 years after it. Such
    messages are held and written at the first /clock's stamp (0 for a simulation that
    starts at 0, as before); without any /clock, at 0 at the end. Nothing is lost. (The
    recorder's callback is called directly: no DDS timing.)"""
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from glider_bag.reader import BagReader
    from glider_bag.recorder_node import RecorderNode
    params = {'use_sim_time': True, 'output_dir': str(tmp_path), 'file_name': 'sim.mcap',
              'min_free_space': 0, 'ready.topic': ''}
    node = RecorderNode(context=rclpy_context(), namespace='/glider', parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])
    try:
        assert node.get_clock().now().nanoseconds == 0
        node.writer.add_topic('/glider/sensors/pitch', 'glider_msgs/msg/Pitch')
        node.writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        node.on_message('/glider/sensors/pitch', serialize_message(pitch(1)))
        if first_clock is not None:
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(first_clock, NS)
            node.on_message('/clock', serialize_message(clock))
            node.on_message('/glider/sensors/pitch', serialize_message(pitch(2)))
        node.on_shutdown()
    finally:
        node.destroy_node()
    report = json.loads([x for x in capsys.readouterr().out.splitlines()
                         if x.startswith('recorded: ')][-1][len('recorded: '):])
    assert report['lost'] == 0
    logged = [(m.topic.topic, m.log_time) for m in BagReader(tmp_path / 'sim.mcap').messages()]
    if first_clock is None:
        assert logged == [('/glider/sensors/pitch', 0)]
    else:
        assert logged == [('/glider/sensors/pitch', first_clock), ('/clock', first_clock),
                          ('/glider/sensors/pitch', first_clock)]


def test_with_sim_time_and_no_clock_at_all_only_a_bounded_number_is_held(
        rclpy_context, tmp_path, monkeypatch):
    """use_sim_time but no /clock ever (no clock publisher): the messages held for the first
    /clock would grow without bound, all lost to a SIGKILL; past ``MAX_HELD`` (3 here) they
    are written at 0 as they come, said once."""
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message
    from glider_bag import recorder_node
    monkeypatch.setattr(recorder_node, 'MAX_HELD', 3)
    params = {'use_sim_time': True, 'output_dir': str(tmp_path), 'file_name': 'sim.mcap',
              'min_free_space': 0, 'ready.topic': ''}
    node = recorder_node.RecorderNode(
        context=rclpy_context(), namespace='/glider',
        parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    try:
        node.writer.add_topic('/glider/sensors/pitch', 'glider_msgs/msg/Pitch')
        for k in range(5):
            node.on_message('/glider/sensors/pitch', serialize_message(pitch(k)))
            assert node.writer.message_count == (0 if k < 3 else k + 1)
        node.on_shutdown()
    finally:
        node.destroy_node()
    from glider_bag.reader import BagReader
    logged = [m.log_time for m in BagReader(tmp_path / 'sim.mcap').messages()]
    assert logged == [0] * 5


@pytest.mark.parametrize('temporary', ['writable', 'read-only'])
def test_an_unwritable_output_dir_and_working_directory_fall_back_to_the_temporary_one(
        rclpy_context, tmp_path, monkeypatch, temporary):
    """output_dir and the working directory (a recorder started from / by a service
    manager) not writable: the recorder records into the temporary directory, said on one
    line; where nothing is writable it exits 2 with one error line. Both were a traceback
    from the constructor (FileNotFoundError), exit 1."""
    import tempfile
    from rclpy.parameter import Parameter
    from glider_bag.recorder_node import RecorderNode
    monkeypatch.setattr(os, 'getcwd', lambda: '/proc')
    monkeypatch.setattr(tempfile, 'gettempdir', lambda: str(tmp_path) if temporary ==
                        'writable' else '/proc/sys')
    params = [Parameter('output_dir', value='/proc/no/such'), Parameter('file_name',
              value='x.mcap'), Parameter('min_free_space', value=0)]
    if temporary == 'read-only':
        with pytest.raises(SystemExit) as exc:
            RecorderNode(context=rclpy_context(), parameter_overrides=params)
        assert exc.value.code == 2
        return
    node = RecorderNode(context=rclpy_context(), parameter_overrides=params)
    try:
        assert node.writer.path == str(tmp_path / 'x.mcap')
        assert node.rejections.counts['parameter'] == 2      # output_dir, then /proc
        node.on_shutdown()
    finally:
        node.destroy_node()
    assert (tmp_path / 'x.mcap').stat().st_size > 0


def small_bag(path, n=50, period_ns=20_000_000):
    from glider_bag.writer import BagWriter
    from rclpy.serialization import serialize_message
    with BagWriter(str(path)) as writer:
        writer.add_topic('/glider/sensors/pitch', 'glider_msgs/msg/Pitch',
                         [dict(reliability='reliable', durability='volatile')])
        for i in range(n):
            writer.write('/glider/sensors/pitch', serialize_message(pitch(i)),
                         log_time=5 * NS + i * period_ns)


def test_replay_keeps_the_timing_at_a_rate_remaps_and_publishes_the_clock(
        ros_node, ros_env, tmp_path):
    from glider_msgs.msg import Pitch
    from rosgraph_msgs.msg import Clock
    bag = tmp_path / 'small.mcap'
    small_bag(bag)                      # 50 messages, 20 ms apart: 0.98 s
    collector = Collector(ros_node('replay_listener'),
                          {'/replayed/sensors/pitch': Pitch, '/clock': Clock})
    exe = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
    try:
        result = subprocess_run([str(exe), str(bag), '--rate', '2', '--clock',
                                 '--remap', '/glider/:=/replayed/', '--wait-for-subscribers'],
                                ros_env)
    finally:
        collector.stop()
    assert result.returncode == 0, result.stderr
    played = re.search(r'played 50 messages on 1 topics in ([0-9.]+) s', result.stdout)
    assert played, result.stdout
    # 0.98 s at rate 2: 0.49 s at the least (a busy host is only slower); the pacing itself
    # is test_replay_publishes_each_message_at_its_time_over_the_rate's, on a fake clock.
    assert float(played.group(1)) >= 0.49, result.stdout
    got = collector.got['/replayed/sensors/pitch']
    assert [m.theta for _, m in got] == [float(i) for i in range(50)]
    clocks = [m.clock.sec * NS + m.clock.nanosec for _, m in collector.got['/clock']]
    assert clocks == [5 * NS + i * 20_000_000 for i in range(50)]


def test_replay_loops_until_interrupted(ros_node, ros_env, tmp_path, wait_until):
    import subprocess
    from glider_msgs.msg import Pitch
    bag = tmp_path / 'loop.mcap'
    small_bag(bag, n=20, period_ns=10_000_000)
    collector = Collector(ros_node('loop_listener'), {'/glider/sensors/pitch': Pitch})
    exe = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
    proc = subprocess.Popen([str(exe), str(bag), '--loop', '--rate', '4',
                             '--wait-for-subscribers'], env=ros_env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: len(collector.got['/glider/sensors/pitch']) >= 50, 30,
                   message='no third loop')
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        collector.stop()
    assert proc.returncode == 0, err
    assert 'interrupted after' in out
    thetas_seen = [m.theta for _, m in collector.got['/glider/sensors/pitch']]
    assert thetas_seen[:50] == [float(i % 20) for i in range(50)]


class FakeClock:
    """A monotonic clock that moves only when an executor waits on it."""

    def __init__(self):
        self.now = 100.0

    def monotonic(self):
        return self.now

    def spin_once(self, timeout_sec=None):
        self.now += timeout_sec


class FakePublisher:
    def __init__(self, clock, msg_type=None):
        self.clock, self.sent, self.msg_type = clock, [], msg_type

    def publish(self, msg):
        self.sent.append((self.clock.now, msg))


def test_replay_waits_for_acknowledgments_once_in_all_and_not_after_a_stop(
        tmp_path, monkeypatch):
    """The wait at the end for the played messages to be acknowledged, on a fake clock: a
    subscriber that never acknowledges (a hung process) costs DELIVERY_TIMEOUT in all, not
    5 s per topic; and a Ctrl-C during the wait ends it (it was not heard: measured, 7.6 s
    from SIGINT to the exit, and 'played', with a SIGSTOPped subscriber of two topics)."""
    import types

    from glider_bag import replay

    class Unacked:
        def __init__(self, clock):
            self.clock, self.waits = clock, 0

        def wait_for_all_acked(self, timeout):
            self.waits += 1
            self.clock.now += timeout.nanoseconds / NS
            return False

    bag = tmp_path / 'small.mcap'
    small_bag(bag, n=2)
    clock = FakeClock()
    monkeypatch.setattr(replay, 'time', types.SimpleNamespace(monotonic=clock.monotonic))
    args = replay.parse_args([str(bag)])
    player = replay.Player(args, replay.open_bags(args.bags), ['/glider/sensors/pitch'], [])
    player._live = lambda: True
    pubs = {f'/t{i}': Unacked(clock) for i in range(13)}
    start = clock.now
    assert player._await_delivery(pubs) is True
    assert replay.DELIVERY_TIMEOUT <= clock.now - start < replay.DELIVERY_TIMEOUT + 1.0
    live = iter([True, False])
    player._live = lambda: next(live)
    start = clock.now
    assert player._await_delivery(pubs) is False
    assert clock.now - start == pytest.approx(13 * 0.05)      # one round, then the stop


def test_a_looped_bag_removed_while_it_plays_is_one_line_and_exit_2(
        ros_node, ros_env, tmp_path, wait_until):
    """--loop reads the bag again each time: once it is gone (removed when its first
    message arrived here), one line and exit 2; it was a FileNotFoundError traceback."""
    import subprocess
    from glider_msgs.msg import Pitch
    bag = tmp_path / 'gone.mcap'
    small_bag(bag, n=3)
    node = ros_node('gone_listener')
    node.create_subscription(Pitch, '/glider/sensors/pitch',
                             lambda msg: bag.unlink(missing_ok=True), 10)
    spin = BackgroundSpin(node)
    try:
        exe = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
        result = subprocess.run([str(exe), str(bag), '--loop', '--rate', '100',
                                 '--wait-for-subscribers'], capture_output=True, text=True,
                                timeout=120, env=ros_env)
    finally:
        spin.stop()
    assert result.returncode == 2, result
    (line,) = result.stderr.splitlines()
    assert line.startswith(f'replay: error: {bag}: No such file or directory (after '), line


def test_replay_publishes_each_message_at_its_time_over_the_rate(tmp_path, monkeypatch):
    """The player's pacing, on a fake clock (no wall-clock margin): each message goes out
    at the start plus its log time since the first over --rate, never before, and /clock
    before it; at rate 2 the 20 ms of the bag are 10 ms."""
    import types

    from glider_bag import replay
    from rclpy.serialization import deserialize_message
    from glider_msgs.msg import Pitch

    bag = tmp_path / 'small.mcap'
    small_bag(bag)                      # 50 messages, 20 ms apart, from 5 s of log time
    for rate, step in ((2.0, 0.010), (0.5, 0.040)):
        clock = FakeClock()
        monkeypatch.setattr(replay, 'time', types.SimpleNamespace(monotonic=clock.monotonic))
        args = replay.parse_args([str(bag), '--rate', str(rate), '--clock'])
        bags = replay.open_bags(args.bags)
        player = replay.Player(args, bags, ['/glider/sensors/pitch'], [])
        player.executor = clock
        player._live = lambda: True
        player.clock_pub = FakePublisher(clock)
        pubs = {'/glider/sensors/pitch': FakePublisher(clock, Pitch)}
        player._translators(pubs, replay.first_topics(bags))    # none: the installed one
        assert set(player.translators.values()) == {None}
        player._play_once(pubs)
        pub = pubs['/glider/sensors/pitch']
        times = [t - 100.0 for t, _ in pub.sent]
        assert [deserialize_message(m, Pitch).theta for _, m in pub.sent] == [
            float(i) for i in range(50)]
        # Due at i * step; the pause waits in slices of at most 50 ms and stops at the time.
        assert all(t >= i * step - 1e-9 for i, t in enumerate(times)), times
        assert times == pytest.approx([i * step for i in range(50)], abs=1e-9)
        clocks = [(t - 100.0, m.clock.sec * NS + m.clock.nanosec)
                  for t, m in player.clock_pub.sent]
        assert clocks == [(pytest.approx(i * step, abs=1e-9), 5 * NS + i * 20_000_000)
                          for i in range(50)]
        assert player.published == {'/glider/sensors/pitch': 50}


def subprocess_run(argv, env):
    import subprocess
    return subprocess.run(argv, capture_output=True, text=True, env=env, timeout=60)


def test_replay_of_a_bag_recorded_before_the_float_hold_translates_its_commands(
        ros_node, ros_env, tmp_path):
    """ActuatorCommand gained mass_mode, rp1 and rp3 (the float hold): a bag recorded before
    carries the old definition, whose bytes the installed type cannot read. The replay says
    so once and publishes each command translated by field name (the new fields at their
    defaults), so that a node subscribed to the installed type gets every one."""
    from glider_msgs.msg import ActuatorCommand
    from test_bag_files import old_command_bag
    bag = tmp_path / 'old.mcap'
    old_command_bag(bag, n=20)
    collector = Collector(ros_node('replay_listener'),
                          {'/glider/control/command': ActuatorCommand})
    exe = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
    try:
        result = subprocess_run([str(exe), str(bag), '--rate', '20', '--wait-for-subscribers'],
                                ros_env)
    finally:
        collector.stop()
    assert result.returncode == 0, result.stderr
    assert ('replay: /glider/control/command: recorded with another definition of '
            'glider_msgs/msg/ActuatorCommand: translated by field name (not in the bag, left '
            'at their defaults: mass_mode, rp1, rp3)') in result.stderr.splitlines()
    assert 'played 20 messages on 1 topics' in result.stdout
    got = [m for _, m in collector.got['/glider/control/command']]
    assert [m.u1 for m in got] == [i / 10 for i in range(20)]
    assert {(m.mass_mode, m.rp1, m.header.frame_id) for m in got} == \
        {(ActuatorCommand.FORCE, 0.0, 'base_link_frd')}


def test_a_lockstep_replay_of_two_definitions_skips_an_untranslatable_command_unanswered(
        ros_node, ros_env, tmp_path):
    """Two parts of a recording with two old definitions of ActuatorCommand, one command of
    which (a mass_mode of 300, recorded as int32) the installed uint8 cannot hold: each
    definition is said once, that command is named, not played and counted, and the
    lockstep, which waits for one answer per played command, does not wait for its
    answer."""
    from glider_msgs.msg import ActuatorCommand
    from std_msgs.msg import Empty
    from test_bag_files import OLD_COMMAND_MSG, old_command_bag
    first, second = tmp_path / 'part_0.mcap', tmp_path / 'part_1.mcap'
    old_command_bag(first, n=10)
    old_command_bag(second, n=10, start=10, text=OLD_COMMAND_MSG + 'int32 mass_mode\n',
                    extra=lambda i: {'mass_mode': 300 if i == 15 else 0})
    from glider_ros.qos import DATA_QOS
    node = ros_node('replay_echo')
    # The echo is the commands' one subscriber (--wait-for-subscribers waits for one, so a
    # second could match later and miss the first), and it offers transient-local, as our
    # nodes do: an answer published before its writer matched the replay still arrives.
    echo = node.create_publisher(Empty, '/echo', DATA_QOS)
    got = []

    def answer(msg):
        got.append(msg)
        echo.publish(Empty())

    node.create_subscription(ActuatorCommand, '/glider/control/command', answer, 100)
    spin = BackgroundSpin(node)
    exe = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
    try:
        result = subprocess_run([str(exe), str(first), str(second), '--rate', '1000',
                                 '--lockstep', '/echo', '--lockstep-inputs',
                                 '/glider/control/command', '--wait-for-subscribers',
                                 '--wait-timeout', '20'], ros_env)
    finally:
        spin.stop()
    assert result.returncode == 0, result.stderr
    said = [line for line in result.stderr.splitlines() if 'translated by field name' in line]
    assert len(said) == 2 and 'of another type, converted where the values fit: mass_mode' \
        in said[1], result.stderr
    (refused,) = [line for line in result.stderr.splitlines() if 'not translatable' in line]
    assert 'field mass_mode (uint8): recorded value 300 does not fit' in refused
    assert 'played 19 messages on 1 topics' in result.stdout
    assert 'not translatable: /glider/control/command 1' in result.stdout
    assert 'lockstep timeouts' not in result.stdout, result.stderr
    assert [round(m.u1 * 10) for m in got] == [i for i in range(20) if i != 15]


@pytest.mark.parametrize('recorded, offered', [(None, 'transient_local'),
                                               ('transient_local', 'volatile')])
def test_a_lockstep_topic_is_read_with_the_qos_its_publisher_offers(
        recorded, offered, ros_node, ros_env, tmp_path):
    """The replay reads the lockstep topic with the QoS its live publisher offers: a
    transient-local one (our nodes) is read transient-local even when the bag does not hold
    the topic, so that an answer published before the publisher matched the replay
    (discovery is not symmetric) is not lost; a volatile one is read volatile even when the
    bag recorded the topic transient-local, a request that offer would never match. The
    echo answers once it sees the replay's reader, and says with which durability."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Empty
    from glider_bag.writer import BagWriter
    from glider_msgs.msg import Pitch
    from rclpy.serialization import serialize_message
    bag = tmp_path / 'lockstep.mcap'
    with BagWriter(str(bag)) as writer:
        writer.add_topic('/glider/sensors/pitch', 'glider_msgs/msg/Pitch',
                         [dict(reliability='reliable', durability='volatile')])
        if recorded:
            writer.add_topic('/echo', 'std_msgs/msg/Empty',
                             [dict(reliability='reliable', durability=recorded)])
        for i in range(5):
            writer.write('/glider/sensors/pitch', serialize_message(pitch(i)),
                         log_time=5 * NS + i * 10_000_000)
    node = ros_node('lockstep_echo')
    echo = node.create_publisher(Empty, '/echo', QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if offered == 'transient_local'
                    else DurabilityPolicy.VOLATILE)))
    pending, seen = [0], []

    def flush():
        readers = node.get_subscriptions_info_by_topic('/echo')
        if not pending[0] or not readers or not echo.get_subscription_count():
            return                  # answer only once the replay's reader is there
        seen.extend(r.qos_profile.durability for r in readers)
        for _ in range(pending[0]):
            echo.publish(Empty())
        pending[0] = 0

    node.create_subscription(Pitch, '/glider/sensors/pitch',
                             lambda m: pending.__setitem__(0, pending[0] + 1), 100)
    node.create_timer(0.01, flush)
    spin = BackgroundSpin(node)
    exe = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
    try:
        result = subprocess_run([str(exe), str(bag), '--topics', '/glider/sensors/pitch',
                                 '--rate', '100', '--lockstep', '/echo',
                                 '--wait-for-subscribers', '--lockstep-timeout', '20'],
                                ros_env)
    finally:
        spin.stop()
    assert result.returncode == 0, result.stderr
    assert 'played 5 messages on 1 topics' in result.stdout, result.stdout
    assert 'lockstep timeouts' not in result.stdout, result.stderr
    expected = (DurabilityPolicy.TRANSIENT_LOCAL if offered == 'transient_local'
                else DurabilityPolicy.VOLATILE)
    assert seen and set(seen) == {expected}, seen


def test_a_lockstep_topic_of_no_type_gets_one_line_and_exit_2(ros_node, ros_env, tmp_path):
    """A lockstep topic that neither the bag holds nor any node publishes or subscribes to
    within --wait-timeout: its type cannot be told, one line, exit 2, nothing played."""
    bag = tmp_path / 'small.mcap'
    small_bag(bag, n=3)
    exe = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
    result = subprocess_run([str(exe), str(bag), '--lockstep', '/nobody/answers',
                             '--wait-timeout', '0.5'], ros_env)
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [
        'replay: error: cannot tell the type of --lockstep /nobody/answers (not in the bag, '
        'no publisher within 0.5 s)'], result.stderr
    assert 'played' not in result.stdout


def test_a_lockstep_publisher_the_replay_cannot_hear_is_named_on_one_line(
        ros_node, ros_env, tmp_path, wait_until):
    """The replay reads the lockstep topic with the QoS of the publisher it found
    (transient-local); a second one that offers less (volatile) cannot be heard, and the
    replay says so on one line rather than only timing out. The first one's answers, sent
    once that line is out, all arrive."""
    import subprocess
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Empty
    from glider_msgs.msg import Pitch
    from glider_ros.qos import DATA_QOS
    bag = tmp_path / 'small.mcap'
    small_bag(bag, n=3)
    node = ros_node('lockstep_pair')
    first = node.create_publisher(Empty, '/echo', DATA_QOS)
    pending, lines = [0], []
    node.create_subscription(Pitch, '/glider/sensors/pitch',
                             lambda m: pending.__setitem__(0, pending[0] + 1), 100)

    def warned():
        return [line for line in lines if 'it is not heard' in line]

    def answer():
        if warned():
            for _ in range(pending[0]):
                first.publish(Empty())
            pending[0] = 0

    node.create_timer(0.01, answer)
    spin = BackgroundSpin(node)
    exe = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
    proc = subprocess.Popen([str(exe), str(bag), '--lockstep', '/echo', '--rate', '100',
                             '--wait-for-subscribers', '--lockstep-timeout', '60'],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)

    def read():
        for line in proc.stderr:
            lines.append(line)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        wait_until(lambda: node.get_subscriptions_info_by_topic('/echo'), 30,
                   message='the replay did not subscribe to /echo')
        node.create_publisher(Empty, '/echo', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE))
        wait_until(warned, 30, message='no line about the publisher not heard')
        assert proc.wait(timeout=120) == 0, ''.join(lines)
        out = proc.stdout.read()
        reader.join(10)
    finally:
        if proc.poll() is None:
            proc.kill()
        spin.stop()
    # What it offers, as the replay's graph shows it (the event may come first).
    assert warned() in ([
        f'replay: --lockstep /echo: a publisher offers {offer}, incompatible with the '
        'requested reliable/transient_local; it is not heard: to keep lossless lockstep '
        'delivery and the late-joiner history, publish reliable/transient_local '
        '(glider_ros.qos.DATA_QOS)\n'] for offer in ('reliable/volatile', 'an incompatible QoS')
    ), lines
    assert 'played 3 messages on 1 topics' in out and 'lockstep timeouts' not in out, out
