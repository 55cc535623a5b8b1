"""The recorder tells the truth: a full disk (a small tmpfs) and a free-space floor are
counted losses, exactly, in the writer and in the recorder's report; a bag left without its
summary (a full disk, ``kill -9``) is made readable by ``python -m glider_bag repair`` for
rosbags (AnyReader) and mcap (make_reader); the ``python -m glider_bag`` command table."""

import json
import subprocess
import sys
from collections import Counter

import pytest

from glider_bringup import demo

TOPIC = '/glider/test/pitch'


@pytest.fixture
def small_disk(tmp_path):
    """A folder on a tmpfs of 256 KiB (mounted here, unmounted at teardown); skipped when
    this user cannot mount one."""
    def mount(size):
        path = tmp_path / f'disk{size}'
        path.mkdir()
        result = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs',
                                 str(path)], capture_output=True, text=True)
        if result.returncode != 0:
            pytest.skip(f'cannot mount a tmpfs for a full disk here: '
                        f'{(result.stderr or result.stdout).strip()}')
        mounted.append(path)
        return path
    mounted = []
    yield mount
    for path in mounted:
        subprocess.run(['umount', str(path)], capture_output=True)


def pitch_bytes(i):
    from glider_msgs.msg import Pitch
    from rclpy.serialization import serialize_message
    msg = Pitch(theta=float(i))
    msg.header.frame_id = 'base_link_frd'
    msg.header.stamp.sec = i
    return serialize_message(msg)


def read_back(path):
    """``(rosbags counts, mcap counts, thetas of TOPIC in order)`` of a finalized bag."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    rosbags = Counter()
    thetas = []
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for connection, _, raw in reader.messages():
            rosbags[connection.topic] += 1
            if connection.topic == TOPIC:
                thetas.append(reader.deserialize(raw, connection.msgtype).theta)
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        mcap = Counter(channel.topic for _, channel, _ in reader.iter_messages())
        assert summary.statistics.message_count == sum(mcap.values())
    return rosbags, mcap, thetas


def repair(path, out):
    return subprocess.run([sys.executable, '-m', 'glider_bag', 'repair', str(path), '--out',
                           str(out)], capture_output=True, text=True, timeout=120)


# -- the writer --------------------------------------------------------------------------------
def test_a_full_disk_is_an_exact_loss_and_repair_makes_the_bag_readable(
        small_disk, tmp_path):
    from glider_bag.writer import BagWriter
    disk = small_disk('256k')
    n = 20000
    with BagWriter(disk / 'full.mcap', chunk_size=4096, compression='none') as writer:
        writer.add_topic(TOPIC, 'glider_msgs/msg/Pitch')
        accepted = [writer.write(TOPIC, pitch_bytes(i), i * 10**9) for i in range(n)]
    assert 'No space left' in writer.stopped and not writer.finalized
    written, lost = writer.counts[TOPIC], writer.lost[TOPIC]
    assert written > 0 and lost > 0 and written + lost == n
    # What was refused at once is lost; what was accepted is written or lost with its chunk.
    assert accepted.count(False) <= lost
    result = repair(disk / 'full.mcap', tmp_path / 'fixed.mcap')
    assert result.returncode == 0, result.stderr
    assert f'{written} messages on 1 topics' in result.stdout
    rosbags, mcap, thetas = read_back(tmp_path / 'fixed.mcap')
    assert rosbags[TOPIC] == mcap[TOPIC] == written
    assert thetas == [float(i) for i in range(written)]        # the first ones, in order


def test_below_the_free_space_floor_the_bag_is_finalized_and_the_rest_counted(tmp_path):
    from glider_bag.writer import FREE_SPACE_CHECK, BagWriter
    path = tmp_path / 'floor.mcap'
    capacity = 200_000

    def free_space(directory):          # a disk of `capacity` bytes holding only this bag
        return capacity - path.stat().st_size
    n = 5000
    with BagWriter(path, chunk_size=4096, min_free_space=100_000,
                   free_space=free_space) as writer:
        writer.add_topic(TOPIC, 'glider_msgs/msg/Pitch')
        for i in range(n):
            writer.write(TOPIC, pitch_bytes(i), i * 10**9)
    assert 'below min_free_space' in writer.stopped and writer.finalized
    written, lost = writer.counts[TOPIC], writer.lost[TOPIC]
    assert written > 0 and lost > 0 and written + lost == n
    # It stops within one free-space check interval of the floor: room to spare.
    assert path.stat().st_size < capacity - 100_000 + FREE_SPACE_CHECK
    rosbags, mcap, thetas = read_back(path)             # readable as it is, no repair
    assert rosbags[TOPIC] == mcap[TOPIC] == written
    assert thetas == [float(i) for i in range(written)]


# -- the command line --------------------------------------------------------------------------
def test_the_command_table_and_bad_command_lines():
    from glider_bag.__main__ import SUBCOMMANDS
    assert SUBCOMMANDS['repair'] == 'glider_bag.repair'

    def run(*args):
        return subprocess.run([sys.executable, '-m', 'glider_bag', *args],
                              capture_output=True, text=True, timeout=60)
    for args in ((), ('frobnicate',), ('repair',), ('repair', '/nonexistent.mcap')):
        result = run(*args)
        assert result.returncode == 2, (args, result)
        assert len(result.stderr.strip().splitlines()) == 1, (args, result.stderr)
    assert run('repair', '--help').returncode == 0


def test_repair_refuses_a_non_bag_and_an_existing_output(tmp_path):
    text = tmp_path / 'notes.mcap'
    text.write_text('not a bag\n')
    result = repair(text, tmp_path / 'out.mcap')
    assert result.returncode == 2 and 'not an MCAP file' in result.stderr
    from glider_bag.writer import BagWriter
    with BagWriter(tmp_path / 'good.mcap') as writer:
        writer.add_topic(TOPIC, 'glider_msgs/msg/Pitch')
        writer.write(TOPIC, pitch_bytes(0), 0)
    (tmp_path / 'taken.mcap').write_bytes(b'')
    result = repair(tmp_path / 'good.mcap', tmp_path / 'taken.mcap')
    assert result.returncode == 2 and 'exists' in result.stderr
    result = repair(tmp_path / 'good.mcap', tmp_path / 'again.mcap')
    assert result.returncode == 0 and 'was finalized already' in result.stdout
    assert read_back(tmp_path / 'again.mcap')[0][TOPIC] == 1


def _good_bag(tmp_path, n=3):
    from glider_bag.writer import BagWriter
    with BagWriter(tmp_path / 'good.mcap') as writer:
        writer.add_topic(TOPIC, 'glider_msgs/msg/Pitch')
        for i in range(n):
            writer.write(TOPIC, pitch_bytes(i), i)
    return tmp_path / 'good.mcap'


def test_repair_into_a_missing_folder_or_of_nothing_readable_is_one_line(tmp_path):
    """An --out that cannot be created (it was a FileNotFoundError traceback, exit 1), and
    a bag of which nothing is readable (it wrote an empty 'repaired' bag, exit 0)."""
    good = _good_bag(tmp_path)
    result = repair(good, tmp_path / 'missing' / 'fixed.mcap')
    assert result.returncode == 2, result
    assert result.stderr == (f'python -m glider_bag repair: error: cannot write '
                             f'{tmp_path}/missing/fixed.mcap: No such file or directory\n')
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(good.read_bytes()[:40])
    result = repair(cut, tmp_path / 'fixed.mcap')
    assert result.returncode == 2, result
    (line,) = result.stderr.splitlines()
    assert 'nothing to repair' in line and not (tmp_path / 'fixed.mcap').exists()


def test_a_repair_whose_write_fails_leaves_nothing_and_says_so_on_one_line(
        tmp_path, monkeypatch, capsys):
    import errno
    from mcap.writer import Writer
    from glider_bag import repair as repair_module
    good = _good_bag(tmp_path)

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, 'No space left on device')
    monkeypatch.setattr(Writer, 'add_message', full)
    assert repair_module.main([str(good), '--out', str(tmp_path / 'fixed.mcap')]) == 2
    err = capsys.readouterr().err
    assert err == (f'python -m glider_bag repair: error: cannot write {tmp_path}/fixed.mcap: '
                   'No space left on device\n')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['good.mcap']


@pytest.mark.parametrize('signum', ['SIGINT', 'SIGTERM'])
def test_a_repair_interrupted_removes_its_partial_output(tmp_path, monkeypatch, capsys,
                                                         signum):
    """SIGINT or SIGTERM while the messages are written (sent by the first add_message):
    one line, exit 128 + signal, no partial file (SIGINT was a traceback, SIGTERM left
    the '.part-PID' file)."""
    import os
    import signal
    from mcap.writer import Writer
    from glider_bag import repair as repair_module
    good = _good_bag(tmp_path)
    sig = getattr(signal, signum)
    add_message = Writer.add_message

    def interrupted(self, *args, **kwargs):
        os.kill(os.getpid(), sig)
        return add_message(self, *args, **kwargs)
    monkeypatch.setattr(Writer, 'add_message', interrupted)
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def guard(*_):      # were the signal not handled by main, it would end this session
        raise KeyboardInterrupt
    signal.signal(sig, guard)
    try:
        code = repair_module.main([str(good), '--out', str(tmp_path / 'fixed.mcap')])
    except KeyboardInterrupt:
        pytest.fail('the interrupt escaped repair.main as a traceback')
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    assert code == 128 + sig
    assert capsys.readouterr().err == (f'python -m glider_bag repair: interrupted '
                                       f'({signum}); nothing written\n')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['good.mcap']


# -- the graph on a full disk ------------------------------------------------------------------
@pytest.mark.timeout(300)
def test_a_full_disk_leaves_the_graph_flying_and_the_loss_reported_exactly(
        launch, small_disk, tmp_path):
    """The recorder writes on a 192 KiB tmpfs with no free-space floor, so a write fails
    with ENOSPC during the 60 s run. The simulator flies the whole run; the recorder logs
    one clear error, reports received = written + lost per topic (written: what the
    repaired bag holds; received: what the graph published), and names the repair."""
    disk = small_disk('192k')
    duration = 60.0
    specs = demo.specs(tmp_path / 'out', duration, 'estimate', bag=True)
    recorder = next(s for s in specs if s.executable == 'recorder')
    recorder.args.extend(['-p', f'output_dir:={disk}', '-p', 'file_name:=full.mcap',
                          '-p', 'min_free_space:=0', '-p', 'chunk_size:=16384'])
    group = launch(*specs, ns='/glider', sim_time=True)
    assert group.wait_for_exit('simulator', timeout=240) == 0
    finished = json.loads(next(line for line in group.output('simulator').splitlines()
                               if line.startswith('finished: '))[len('finished: '):])
    assert finished['t_end'] == pytest.approx(duration)            # still flying at the end
    group.stop()
    assert group.processes['recorder'].returncode == 0
    log = group.output('recorder')
    report = json.loads(next(line for line in log.splitlines()
                             if line.startswith('recorded: '))[len('recorded: '):])
    assert 'No space left' in report['stopped'] and not report['finalized']
    assert log.count('recording stopped: write error') == 1
    assert 'python -m glider_bag repair' in log
    topics = report['topics']
    assert report['lost'] == sum(c['lost'] for c in topics.values()) > 0
    for name, c in topics.items():
        assert c['received'] == c['written'] + c['lost'], name
    steps = finished['steps'] + 1                   # every step's truth, and the final one
    assert topics['/glider/truth/state']['received'] == steps
    fixed = tmp_path / 'fixed.mcap'
    result = repair(disk / 'full.mcap', fixed)
    assert result.returncode == 0, result.stderr
    rosbags, mcap, _ = read_back(fixed)
    assert dict(rosbags) == dict(mcap) == {n: c['written'] for n, c in topics.items()
                                           if c['written']}


def test_repair_keeps_a_schemaless_channel_schemaless_and_says_what_it_left_out(tmp_path):
    """A channel without a schema (schema id 0, as MCAP allows for JSON) is written again
    without one: repair registered an empty schema (no name, no encoding) for it. Messages
    of a second type on a topic are left out (one type per topic) and the summary says
    "left out", not "in unreadable parts": nothing of the file was unreadable."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    src = tmp_path / 'mixed.mcap'
    with open(src, 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='', library='test')
        plain = writer.register_channel(topic='/notes', message_encoding='json', schema_id=0)
        first = writer.register_schema(name='A', encoding='jsonschema', data=b'{}')
        second = writer.register_schema(name='B', encoding='jsonschema', data=b'{}')
        a = writer.register_channel(topic='/x', message_encoding='json', schema_id=first)
        b = writer.register_channel(topic='/x', message_encoding='json', schema_id=second)
        for i in range(3):
            writer.add_message(channel_id=plain, log_time=i, data=b'{"n": %d}' % i,
                               publish_time=i)
            writer.add_message(channel_id=a, log_time=i, data=b'{}', publish_time=i)
            writer.add_message(channel_id=b, log_time=i, data=b'{}', publish_time=i)
        writer.finish()
    out = tmp_path / 'fixed.mcap'
    result = repair(src, out)
    assert result.returncode == 0, result
    assert result.stdout.strip().endswith('6 messages on 2 topics; 3 messages left out'), \
        result.stdout
    assert 'unreadable' not in result.stdout + result.stderr, result
    with open(out, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    assert channels['/notes'].schema_id == 0
    assert [s.name for s in summary.schemas.values()] == ['A']
    with open(out, 'rb') as stream:
        notes = [m.data for _, c, m in make_reader(stream).iter_messages()
                 if c.topic == '/notes']
    assert notes == [b'{"n": 0}', b'{"n": 1}', b'{"n": 2}']
