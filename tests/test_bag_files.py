"""glider_bag without a running graph: message definitions, offered QoS YAML, the MCAP
writer and the tolerant reader (no rclpy.init anywhere), independent readers (rosbags,
mcap_ros2) on the files, damaged files, and the replay CLI's errors and damage reports."""

import configparser
import math
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ros_testing import REPO_ROOT

SRC = REPO_ROOT / 'ros_ws' / 'src'
NS = 1_000_000_000
PITCH = 'glider_msgs/msg/Pitch'
CLOCK = 'rosgraph_msgs/msg/Clock'
LATCHED = dict(reliability='reliable', durability='transient_local')


def pitch_data(i, stamp_ns=None):
    """CDR of a Pitch with theta = i, stamped ``stamp_ns`` (default i ms)."""
    from glider_msgs.msg import Pitch
    from rclpy.serialization import serialize_message
    stamp_ns = i * 1_000_000 if stamp_ns is None else stamp_ns
    msg = Pitch(theta=float(i), variance=0.25)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS)
    msg.header.frame_id = 'base_link_frd'
    return serialize_message(msg)


def clock_data(t_ns):
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(t_ns, NS)
    return serialize_message(msg)


def make_bag(path, n=300, chunk_size=2048, **kwargs):
    """A bag of ``n`` pitch messages (log time 10 ms apart) and n /clock messages."""
    from glider_bag.writer import BagWriter
    with BagWriter(str(path), chunk_size=chunk_size, **kwargs) as writer:
        writer.add_topic('/glider/sensors/pitch', PITCH, [LATCHED])
        writer.add_topic('/clock', CLOCK, [dict(reliability='reliable',
                                                durability='volatile')])
        for i in range(n):
            t = i * 10_000_000
            writer.write('/glider/sensors/pitch', pitch_data(i), t)
            writer.write('/clock', clock_data(t), t)
    return writer


def thetas(path):
    from glider_bag.reader import BagReader
    from glider_msgs.msg import Pitch
    from rclpy.serialization import deserialize_message
    return [deserialize_message(m.data, Pitch).theta
            for m in BagReader(path).messages(['/glider/sensors/pitch'])]


# -- package -----------------------------------------------------------------------------------
def test_package_manifest_setup_cfg_and_executables(ros_workspace):
    from catkin_pkg.package import parse_package
    package = parse_package(str(SRC / 'glider_bag' / 'package.xml'))
    assert package.package_format == 3 and package.licenses == ['Apache-2.0']
    assert [m.email for m in package.maintainers] == ['maintainers@glider-ros.org']
    assert package.get_build_type() == 'ament_python'
    config = configparser.ConfigParser()
    config.read(SRC / 'glider_bag' / 'setup.cfg')
    assert config['develop']['script_dir'] == '$base/lib/glider_bag'
    assert config['install']['install_scripts'] == '$base/lib/glider_bag'
    assert config['flake8']['max-line-length'] == '99'
    assert (SRC / 'glider_bag' / 'resource' / 'glider_bag').is_file()
    prefix = ros_workspace / 'glider_bag'
    for exe in ('recorder', 'replay'):
        assert os.access(prefix / 'lib' / 'glider_bag' / exe, os.X_OK)
    params = yaml.safe_load((prefix / 'share' / 'glider_bag' / 'config' / 'recorder.yaml')
                            .read_text())
    assert params['/**/recorder']['ros__parameters']['compression'] == 'zstd'


def test_writer_and_reader_modules_do_not_need_rclpy():
    code = ('import sys; import glider_bag.writer, glider_bag.reader, glider_bag.replay; '
            'assert "rclpy" not in sys.modules, sorted(m for m in sys.modules if "rcl" in m)')
    subprocess.run([sys.executable, '-c', code], check=True, timeout=60)


# -- message definitions -----------------------------------------------------------------------
def test_definition_is_the_msg_file_then_its_dependencies_as_rosbag2_writes_it():
    from glider_bag.definitions import SEPARATOR, installed_msg_text, message_definition
    text = message_definition(PITCH)
    parts = text.split('\n' + SEPARATOR)
    assert parts[0] == installed_msg_text(PITCH)           # comments kept
    assert parts[1] == 'MSG: std_msgs/Header\n' + installed_msg_text('std_msgs/msg/Header')
    assert parts[2] == ('MSG: builtin_interfaces/Time\n'
                        + installed_msg_text('builtin_interfaces/msg/Time'))
    assert len(parts) == 3


def test_nested_definition_lists_each_dependency_once_depth_first_sorted():
    from glider_bag.definitions import SEPARATOR, message_definition
    text = message_definition('geometry_msgs/msg/TwistWithCovarianceStamped')
    names = [part.split('\n', 1)[0] for part in text.split('\n' + SEPARATOR)[1:]]
    assert names == ['MSG: geometry_msgs/TwistWithCovariance', 'MSG: geometry_msgs/Twist',
                     'MSG: geometry_msgs/Vector3', 'MSG: std_msgs/Header',
                     'MSG: builtin_interfaces/Time']


def test_definition_errors_name_the_type():
    from glider_bag.definitions import DefinitionError, message_definition
    with pytest.raises(DefinitionError, match='no_such_pkg'):
        message_definition('no_such_pkg/msg/Thing')
    with pytest.raises(DefinitionError, match='not understood'):
        message_definition('Pitch')


def test_header_detection_and_stamp_from_cdr():
    from glider_bag.definitions import cdr_header_stamp, has_header, message_definition
    assert has_header(message_definition(PITCH))
    assert not has_header(message_definition(CLOCK))
    assert has_header('uint8 OK=0\nstd_msgs/Header header\n')     # constants skipped
    assert cdr_header_stamp(pitch_data(7, stamp_ns=12 * NS + 345)) == 12 * NS + 345
    assert cdr_header_stamp(b'\x00\x01') is None


# -- offered QoS -------------------------------------------------------------------------------
def test_offered_qos_yaml_is_rosbag2s_string_form():
    from glider_bag.qos_yaml import dump_profiles
    from glider_ros.qos import DATA_QOS
    # As discovery reports a remote publisher: history unknown, infinite durations.
    discovered = dict(history='unknown', depth=0, reliability='reliable',
                      durability='transient_local', liveliness='automatic')
    assert dump_profiles([discovered]) == '\n'.join([
        '- history: unknown', '  depth: 0', '  reliability: reliable',
        '  durability: transient_local', '  deadline:', '    sec: 9223372036',
        '    nsec: 854775807', '  lifespan:', '    sec: 9223372036', '    nsec: 854775807',
        '  liveliness: automatic', '  liveliness_lease_duration:',
        '    sec: 9223372036', '    nsec: 854775807',
        '  avoid_ros_namespace_conventions: false'])
    # A local rclpy profile: its own history, and rmw's default (0) durations.
    local = yaml.safe_load(dump_profiles([DATA_QOS]))[0]
    assert local == dict(history='keep_last', depth=1000, reliability='reliable',
                         durability='transient_local', deadline=dict(sec=0, nsec=0),
                         lifespan=dict(sec=0, nsec=0), liveliness='system_default',
                         liveliness_lease_duration=dict(sec=0, nsec=0),
                         avoid_ros_namespace_conventions=False)
    assert dump_profiles([]) == '[]'


def test_offered_qos_round_trip_old_numeric_form_and_adaptation():
    from glider_bag.qos_yaml import (
        QosFormatError, adapted_request, dump_profiles, load_profiles)
    profiles = [dict(reliability='reliable', durability='transient_local', depth=5),
                dict(reliability='best_effort', durability='volatile')]
    loaded = load_profiles(dump_profiles(profiles))
    assert [(p['reliability'], p['durability'], p['depth']) for p in loaded] == [
        ('reliable', 'transient_local', 5), ('best_effort', 'volatile', 0)]
    assert adapted_request(loaded) == ('best_effort', 'volatile')
    assert adapted_request(loaded[:1]) == ('reliable', 'transient_local')
    numeric = ('- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n'
               '    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 10\n'
               '    nsec: 0\n  liveliness: 1\n  liveliness_lease_duration:\n'
               '    sec: 9223372036\n    nsec: 854775807\n'
               '  avoid_ros_namespace_conventions: false')
    (old,) = load_profiles(numeric)
    assert (old['history'], old['reliability'], old['durability'], old['lifespan']) == (
        'unknown', 'reliable', 'volatile', 10 * NS)
    with pytest.raises(QosFormatError):
        load_profiles('reliability: reliable')


# -- writer ------------------------------------------------------------------------------------
def test_bag_is_a_ros2_mcap_with_schemas_channels_and_summary(tmp_path):
    from mcap.reader import make_reader
    from glider_bag.definitions import message_definition
    path = tmp_path / 'a.mcap'
    make_bag(path, n=50)
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == 'ros2'
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {PITCH, CLOCK}
    assert schemas[PITCH].encoding == 'ros2msg'
    assert schemas[PITCH].data.decode() == message_definition(PITCH)
    channels = {c.topic: c for c in summary.channels.values()}
    assert {c.message_encoding for c in channels.values()} == {'cdr'}
    qos = yaml.safe_load(channels['/glider/sensors/pitch'].metadata['offered_qos_profiles'])
    assert qos[0]['reliability'] == 'reliable' and qos[0]['durability'] == 'transient_local'
    stats = summary.statistics
    assert stats.message_count == 100 and stats.chunk_count > 1
    assert {i.compression for i in summary.chunk_indexes} == {'zstd'}
    assert (stats.message_start_time, stats.message_end_time) == (0, 49 * 10_000_000)


def test_publish_time_is_the_header_stamp_and_log_time_as_given(tmp_path):
    from glider_bag.reader import BagReader
    from glider_bag.writer import BagWriter
    path = tmp_path / 'times.mcap'
    with BagWriter(str(path)) as writer:
        writer.add_topic('/p', PITCH)
        writer.add_topic('/clock', CLOCK)
        writer.write('/p', pitch_data(1, stamp_ns=5 * NS + 7), log_time=6 * NS)
        writer.write('/clock', clock_data(3 * NS), log_time=6 * NS + 1)
    a, b = BagReader(path).messages()
    assert (a.log_time, a.publish_time) == (6 * NS, 5 * NS + 7)
    assert (b.log_time, b.publish_time) == (6 * NS + 1, 6 * NS + 1)


def test_writer_context_manager_finish_is_idempotent_and_refuses_to_overwrite(tmp_path):
    from glider_bag.writer import BagError, BagWriter, free_path
    path = tmp_path / 'x.mcap'
    writer = make_bag(path, n=5)
    assert writer.finish() == [str(path)] == writer.finish()
    size = path.stat().st_size
    with pytest.raises(BagError):
        writer.write('/clock', clock_data(0), 0)
    with pytest.raises(FileExistsError):
        BagWriter(str(path))
    assert path.stat().st_size == size                        # untouched
    assert free_path(str(path)) == str(tmp_path / 'x-2.mcap')
    make_bag(path, n=3, overwrite=True)
    assert len(thetas(path)) == 3
    with BagWriter(str(tmp_path / 'y.mcap')) as w:
        w.add_topic('/a', PITCH)
        w.add_topic('/a', PITCH)                              # again: no-op
        with pytest.raises(BagError, match='already recorded'):
            w.add_topic('/a', CLOCK)
        with pytest.raises(BagError, match='not registered'):
            w.write('/b', b'', 0)
        with pytest.raises(BagError, match='no_pkg'):
            w.add_topic('/c', 'no_pkg/msg/X')


@pytest.mark.parametrize('limit', [dict(split_size=4000), dict(split_duration=NS)])
def test_split_bags_are_numbered_complete_files_that_lose_nothing(tmp_path, limit):
    from glider_bag.reader import BagReader
    writer = make_bag(tmp_path / 'split.mcap', n=300, chunk_size=1024, **limit)
    paths = writer.paths
    assert len(paths) > 1
    assert paths[:2] == [str(tmp_path / 'split_0.mcap'), str(tmp_path / 'split_1.mcap')]
    infos = [BagReader(p).scan() for p in paths]
    assert all(i.finished and not i.problems for i in infos)
    assert all(set(i.topics) == {'/glider/sensors/pitch', '/clock'} for i in infos)
    assert [t for p in paths for t in thetas(p)] == [float(i) for i in range(300)]
    if 'split_duration' in limit:
        assert all(i.duration < NS for i in infos)


def test_a_split_part_left_by_an_earlier_recording_is_a_taken_name_and_a_counted_stop(
        tmp_path):
    """A later part (name_1.mcap) left by an earlier recording: a free name is one whose
    parts are all free (only name_0 was looked at); a writer that reaches an existing part
    anyway stops there, its parts so far whole, every later message counted as lost (each
    write raised FileExistsError, uncounted, before)."""
    from glider_bag.reader import BagReader
    from glider_bag.writer import BagWriter, free_path, taken
    (tmp_path / 'rec_1.mcap').write_bytes(b'an earlier recording')
    (tmp_path / 'rec_notes.mcap').write_bytes(b'')         # not a part
    assert taken(str(tmp_path / 'rec.mcap'), split=True)
    assert not taken(str(tmp_path / 'rec.mcap'))
    assert free_path(str(tmp_path / 'rec.mcap'), split=True) == str(tmp_path / 'rec-2.mcap')
    assert not taken(str(tmp_path / 'other.mcap'), split=True)
    writer = BagWriter(str(tmp_path / 'rec.mcap'), split_duration=NS // 10)
    writer.add_topic('/glider/sensors/pitch', PITCH)
    written = [writer.write('/glider/sensors/pitch', pitch_data(i), i * NS // 100)
               for i in range(30)]
    assert written == [True] * 10 + [False] * 20
    assert writer.finish() == [str(tmp_path / 'rec_0.mcap')]
    assert writer.counts == {'/glider/sensors/pitch': 10}
    assert writer.lost == {'/glider/sensors/pitch': 20} and writer.finalized
    assert writer.stopped.startswith(f'cannot start the next part of {tmp_path}/rec.mcap: ')
    info = BagReader(tmp_path / 'rec_0.mcap').scan()
    assert info.finished and info.message_count == 10 and not info.problems
    assert (tmp_path / 'rec_1.mcap').read_bytes() == b'an earlier recording'


def test_lz4_and_uncompressed_bags(tmp_path):
    from glider_bag.reader import BagReader
    for compression in ('lz4', 'none'):
        path = tmp_path / f'{compression}.mcap'
        make_bag(path, n=20, compression=compression)
        assert BagReader(path).scan().message_count == 40
        assert thetas(path) == [float(i) for i in range(20)]


# -- independent readers -----------------------------------------------------------------------
def test_rosbags_and_mcap_ros2_decode_every_message_from_the_stored_schemas(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    path = tmp_path / 'indep.mcap'
    make_bag(path, n=40)
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        decoded = [(c.topic, reader.deserialize(raw, c.msgtype))
                   for c, _, raw in reader.messages()]
    pitch = [m for t, m in decoded if t == '/glider/sensors/pitch']
    assert [m.theta for m in pitch] == [float(i) for i in range(40)]
    assert pitch[3].header.frame_id == 'base_link_frd' and pitch[3].header.stamp.nanosec == 3e6
    assert len(decoded) == 80
    with open(path, 'rb') as stream:
        items = list(make_reader(stream, decoder_factories=[DecoderFactory()])
                     .iter_decoded_messages())
    assert len(items) == 80
    assert [m.clock.nanosec for _, c, _, m in items if c.topic == '/clock'][:3] == [
        0, 10_000_000, 20_000_000]


# -- damaged files -----------------------------------------------------------------------------
def test_truncated_bag_reads_its_complete_chunks_and_says_where_it_ends(tmp_path):
    from glider_bag.reader import BagReader
    full = tmp_path / 'full.mcap'
    make_bag(full, n=300)
    cut = tmp_path / 'cut.mcap'
    data = full.read_bytes()
    cut.write_bytes(data[:int(len(data) * 0.6)])
    info = BagReader(cut).scan()
    assert not info.finished
    assert 0 < info.message_count < 600
    (problem,) = info.problems
    size = int(len(data) * 0.6)
    assert f'truncated or damaged at byte {info.readable_bytes} of {size}' in str(problem)
    assert 'bytes skipped' in str(problem)
    got = thetas(cut)
    assert got == [float(i) for i in range(len(got))]       # a clean prefix


def chunk_indexes(path):
    from mcap.reader import make_reader
    with open(path, 'rb') as stream:
        return make_reader(stream).get_summary().chunk_indexes


def test_corrupt_chunk_is_skipped_with_its_message_count_and_the_rest_is_read(tmp_path):
    from glider_bag.reader import BagReader
    path = tmp_path / 'corrupt.mcap'
    make_bag(path, n=300)
    index = chunk_indexes(path)[3]
    data = bytearray(path.read_bytes())
    rng = random.Random(5)
    middle = index.chunk_start_offset + index.chunk_length // 2   # inside the zstd data
    for k in range(middle, middle + 16):
        data[k] = rng.randrange(256)
    path.write_bytes(bytes(data))
    info = BagReader(path).scan()
    assert info.finished
    (problem,) = info.problems
    assert str(problem).startswith(f'chunk at byte {index.chunk_start_offset} (log time '
                                   f'{index.message_start_time} to {index.message_end_time} '
                                   'ns) is damaged')
    assert problem.lost_messages > 0 and f'({problem.lost_messages} messages)' in str(problem)
    assert info.message_count + problem.lost_messages == 600
    got = thetas(path)
    assert got == sorted(got) and len(got) < 300 and got[-1] == 299.0


def test_damaged_record_header_resumes_at_the_next_chunk_of_a_finished_bag(tmp_path):
    from glider_bag.reader import BagReader
    path = tmp_path / 'header.mcap'
    make_bag(path, n=300)
    indexes = chunk_indexes(path)
    bad, following = indexes[2], indexes[3]
    data = bytearray(path.read_bytes())
    data[bad.chunk_start_offset + 1:bad.chunk_start_offset + 9] = b'\xff' * 8   # its length
    path.write_bytes(bytes(data))
    info = BagReader(path).scan()
    (problem,) = info.problems
    assert f'damaged at byte {bad.chunk_start_offset}' in str(problem)
    assert f'resumed at the chunk at byte {following.chunk_start_offset}' in str(problem)
    assert info.message_count + problem.lost_messages == 600 and problem.lost_messages > 0
    got = thetas(path)
    assert got[0] == 0.0 and got[-1] == 299.0 and len(got) < 300


def test_a_second_channel_of_another_type_on_a_topic_is_skipped_and_counted(tmp_path):
    """A foreign MCAP with two channels on one topic, of two types: the reader kept one type
    per topic and gave the second channel's messages the first one's, so a repair relabelled
    Strings as Int32 (data=3) and the replay published them as Int32. They are skipped,
    counted and named now."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    from glider_bag.reader import BagReader
    from glider_bag.repair import repair
    bag = tmp_path / 'two.mcap'
    with open(bag, 'wb') as f:
        writer = Writer(f)
        writer.start(profile='ros2', library='another tool')
        ints = writer.register_channel('/x', 'cdr', writer.register_schema(
            'std_msgs/msg/Int32', 'ros2msg', b'int32 data'))
        strings = writer.register_channel('/x', 'cdr', writer.register_schema(
            'std_msgs/msg/String', 'ros2msg', b'string data'))
        for i in range(3):
            writer.add_message(ints, i, b'\x00\x01\x00\x00' + i.to_bytes(4, 'little'), i)
            writer.add_message(strings, i, b'\x00\x01\x00\x00\x03\x00\x00\x00hi\x00', i)
        writer.finish()
    info = BagReader(bag).scan()
    assert info.topics['/x'].type_name == 'std_msgs/msg/Int32'
    assert info.message_count == 3 and info.lost_messages == 3
    assert [str(p) for p in info.problems] == [
        '3 messages of channel 2 on /x (std_msgs/msg/String, cdr), another type than its '
        'channel 1 (std_msgs/msg/Int32, cdr): skipped (one type per topic)']
    assert [m.data[-4:] for m in BagReader(bag).messages()] == [
        i.to_bytes(4, 'little') for i in range(3)]
    result = repair(bag, tmp_path / 'fixed.mcap')
    assert result['messages'] == 3 and result['lost'] == 3
    with open(tmp_path / 'fixed.mcap', 'rb') as f:
        kept = [(s.name, m.data[-4:]) for s, _, m in make_reader(f).iter_messages()]
    assert kept == [('std_msgs/msg/Int32', i.to_bytes(4, 'little')) for i in range(3)]


def test_not_an_mcap_file(tmp_path):
    from glider_bag.reader import BagReader, BagReadError
    path = tmp_path / 'no.mcap'
    path.write_bytes(b'hello world, not a bag')
    with pytest.raises(BagReadError, match='not an MCAP file'):
        BagReader(path)


# -- replay CLI --------------------------------------------------------------------------------
def replay(*args, env=None, timeout=60):
    exe = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bag' / 'lib' / 'glider_bag' / 'replay'
    return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.mark.parametrize('make_args, text', [
    (lambda d: [d / 'missing.mcap'], 'No such file'),
    (lambda d: [d / 'junk.mcap'], 'not an MCAP file'),
    (lambda d: [d / 'ok.mcap', '--rate', '0'], '--rate must be a number > 0'),
    (lambda d: [d / 'ok.mcap', '--rate', 'fast'], "invalid float value: 'fast'"),
    (lambda d: [d / 'ok.mcap', '--remap', 'a=b'], '--remap needs FROM:=TO'),
    (lambda d: [d / 'ok.mcap', '--qos-depth', '0'], '--qos-depth must be 1 to 2147483647'),
    (lambda d: [d / 'ok.mcap', '--qos-depth', str(2 ** 31)], '(got 2147483648)'),
    (lambda d: [d / 'ok.mcap', '--topics', '/nothing/*'], 'no topic of'),
    (lambda d: [d / 'ok.mcap', '--lockstep', 'rel/topic'], 'absolute topic name'),
    # names rclpy refuses, two types on one name: these were rclpy tracebacks
    (lambda d: [d / 'ok.mcap', '--lockstep', '/bad/'], "--lockstep /bad/: topic name must "
     "not end with a '/'"),
    (lambda d: [d / 'ok.mcap', '--remap', '/clock:=/2clock'], '--remap makes /clock into '
     '/2clock, not a topic name: topic name must not have a token that starts with a number'),
    (lambda d: [d / 'ok.mcap', '--remap', '/clock:=/glider/sensors/pitch'],
     'would both be published on /glider/sensors/pitch'),
    (lambda d: [d / 'ok.mcap', '--clock', '--remap', '/glider/sensors/pitch:=/clock'],
     'and --clock (rosgraph_msgs/msg/Clock) would both be published on /clock'),
    (lambda d: [], 'the following arguments are required: BAG'),
])
def test_replay_usage_errors_exit_2_with_one_line(ros_workspace, ros_env, tmp_path, make_args,
                                                  text):
    make_bag(tmp_path / 'ok.mcap', n=3)
    (tmp_path / 'junk.mcap').write_text('junk')
    result = replay(*make_args(tmp_path), env=ros_env)
    assert result.returncode == 2, result
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith('replay: error: ') and text in lines[0], \
        result.stderr
    assert result.stdout == ''


def test_replay_info_lists_topics_and_names_the_damage(ros_workspace, ros_env, tmp_path):
    full = tmp_path / 'full.mcap'
    make_bag(full, n=100)
    result = replay('--info', full, env=ros_env)
    assert result.returncode == 0, result.stderr
    assert 'complete' in result.stdout and 'profile: ros2' in result.stdout
    assert '/glider/sensors/pitch' in result.stdout and '100 msgs' in result.stdout
    assert 'reliable, transient_local' in result.stdout
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(full.read_bytes()[:full.stat().st_size // 2])
    result = replay('--info', cut, env=ros_env)
    assert result.returncode == 0
    assert 'NOT FINALIZED' in result.stdout and 'problem:' in result.stdout
    assert 'truncated or damaged at byte' in result.stdout


def test_replay_of_a_truncated_bag_plays_the_readable_part_and_says_what_it_skipped(
        ros_workspace, ros_env, tmp_path):
    from glider_bag.reader import BagReader
    full = tmp_path / 'full.mcap'
    make_bag(full, n=300)
    cut = tmp_path / 'cut.mcap'
    size = int(full.stat().st_size * 0.55)
    cut.write_bytes(full.read_bytes()[:size])
    readable = BagReader(cut).scan()
    result = replay(cut, '--rate', '1000', '--topics', '/glider/sensors/pitch', env=ros_env)
    assert result.returncode == 0, result.stderr
    (line,) = [x for x in result.stderr.splitlines() if 'truncated' in x]
    assert line.startswith(f'replay: {cut} is truncated or damaged at byte '
                           f'{readable.readable_bytes} of {size}')
    assert f'{size - readable.readable_bytes} bytes skipped' in line
    n = readable.topics['/glider/sensors/pitch'].count
    assert 0 < n < 300
    assert f'played {n} messages on 1 topics' in result.stdout


def test_replay_of_an_empty_cut_bag_is_an_error(ros_workspace, ros_env, tmp_path):
    full = tmp_path / 'full.mcap'
    make_bag(full, n=10)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(full.read_bytes()[:40])
    result = replay(cut, env=ros_env)
    assert result.returncode == 2
    (line,) = result.stderr.splitlines()
    assert 'no readable message' in line


def test_replay_of_selected_topics_without_a_message_is_an_error_even_with_loop(
        ros_workspace, ros_env, tmp_path):
    """A bag whose chosen topics hold no message: one line, exit 2 (with --loop it used to
    spin for ever at 100 % CPU playing nothing)."""
    from glider_bag.writer import BagWriter
    bag = tmp_path / 'silent.mcap'
    with BagWriter(str(bag)) as writer:
        writer.add_topic('/glider/sensors/pitch', PITCH, [LATCHED])
    result = replay(bag, '--loop', env=ros_env, timeout=30)
    assert result.returncode == 2, result
    (line,) = result.stderr.splitlines()
    assert line == (f'replay: error: no message on /glider/sensors/pitch in {bag}: '
                    'nothing to play')
    assert result.stdout == ''
    with BagWriter(str(tmp_path / 'empty.mcap')):
        pass
    result = replay(tmp_path / 'empty.mcap', '--loop', env=ros_env, timeout=30)
    assert result.returncode == 2, result
    assert result.stderr == (f'replay: error: {tmp_path}/empty.mcap: no topic, no message '
                             '(an empty bag): nothing to play\n')


def test_replay_does_not_publish_messages_that_are_not_cdr_or_on_a_non_ros_name(
        ros_workspace, ros_env, tmp_path):
    """A foreign bag with a JSON channel of a ROS type name: its bytes are not CDR, so it is
    named on one line and not played (it was published as if it were CDR); a channel whose
    name is not a ROS topic name likewise (it was an rclpy traceback)."""
    import json
    from mcap.writer import Writer
    bag = tmp_path / 'foreign.mcap'
    with open(bag, 'wb') as f:
        writer = Writer(f)
        writer.start(profile='', library='another tool')
        schema = writer.register_schema('std_msgs/msg/String', 'jsonschema', b'{}')
        chatter = writer.register_channel('/chatter', 'json', schema)
        pitch = writer.register_channel(
            '/glider/sensors/pitch', 'cdr',
            writer.register_schema(PITCH, 'ros2msg', b''))
        dashed = writer.register_channel('/camera-front', 'cdr', schema)
        for i in range(3):
            writer.add_message(chatter, i, json.dumps({'data': 'hi'}).encode(), i)
            writer.add_message(dashed, i, b'', i)
            writer.add_message(pitch, i, pitch_data(i), i)
        writer.finish()
    result = replay(bag, '--rate', '1000', env=ros_env)
    assert result.returncode == 0, result.stderr
    lines = result.stderr.splitlines()
    assert 'replay: /chatter: messages encoded as json, not cdr; not played' in lines
    assert ("replay: /camera-front: not a ROS topic name (topic name must not contain "
            "characters other than alphanumerics, '_', or '/'); not played") in lines
    assert 'played 3 messages on 1 topics' in result.stdout
    assert result.stdout.rstrip().endswith(': /glider/sensors/pitch 3'), result.stdout


def test_replay_of_two_bags_with_two_types_on_a_topic_plays_only_the_first(
        ros_workspace, ros_env, tmp_path):
    """The publisher of a topic has the first bag's type: a later bag's messages of another
    type on it are named and counted, not published as that type (they were, raw)."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    from glider_bag.writer import BagWriter
    make_bag(tmp_path / 'a.mcap', n=3)
    with BagWriter(str(tmp_path / 'b.mcap')) as writer:
        writer.add_topic('/glider/sensors/pitch', 'std_msgs/msg/String')
        for i in range(2):
            writer.write('/glider/sensors/pitch', serialize_message(String(data='x')), i)
    result = replay(tmp_path / 'a.mcap', tmp_path / 'b.mcap', '--rate', '1000', env=ros_env)
    assert result.returncode == 0, result.stderr
    assert (f'replay: /glider/sensors/pitch: std_msgs/msg/String (cdr) in {tmp_path}/b.mcap, '
            'published as glider_msgs/msg/Pitch; its messages are not played (counted)'
            ) in result.stderr.splitlines()
    assert 'played 6 messages on 2 topics' in result.stdout
    assert 'not translatable: /glider/sensors/pitch 2' in result.stdout


def test_replay_interrupted_while_it_scans_a_bag_says_so_on_one_line(
        tmp_path, monkeypatch, capsys):
    """Ctrl-C while a large bag is still being scanned (before any ROS set-up): one line,
    no traceback."""
    from glider_bag import replay as replay_module
    from glider_bag.reader import BagReader
    make_bag(tmp_path / 'ok.mcap', n=3)

    def interrupted(self):
        raise KeyboardInterrupt
    monkeypatch.setattr(BagReader, 'scan', interrupted)
    try:
        code = replay_module.main([str(tmp_path / 'ok.mcap')])
    except KeyboardInterrupt:
        pytest.fail('the interrupt escaped replay.main as a traceback')
    assert code == 0
    captured = capsys.readouterr()
    assert captured.err == 'replay: interrupted before playing\n' and captured.out == ''


def test_a_definition_mcap_ros2_cannot_parse_gives_no_line_of_its_own(tmp_path, capfd):
    """The Translator's error names the problem; mcap_ros2's parser printed a line of its
    own on stderr before (two lines for one problem)."""
    from glider_bag.definitions import message_definition
    from glider_bag.migrate import Translator
    from glider_bag.reader import TopicInfo
    from glider_msgs.msg import Pitch
    topic = TopicInfo(1, '/glider/sensors/pitch', PITCH, 'cdr', 'ros2msg',
                      'garbage definition !!! [[[', [], '', {})
    with pytest.raises(Exception, match='invalid message name'):
        Translator(topic, Pitch, message_definition(PITCH))
    assert capfd.readouterr().err == ''


def test_remap_and_selection_helpers():
    from glider_bag.replay import parse_remaps, remapped, select_topics
    remaps = parse_remaps(['/glider/:=/replayed/', '/clock:=/bag_clock'])
    assert remapped('/glider/sensors/pitch', remaps) == '/replayed/sensors/pitch'
    assert remapped('/clock', remaps) == '/bag_clock'
    assert remapped('/other', remaps) == '/other'
    names = ['/clock', '/glider/sensors/depth', '/glider/sensors/pitch', '/glider/truth/state']
    assert select_topics(names, ['/glider/sensors/*']) == names[1:3]
    assert select_topics(names, None, ['*/truth/*'], clock=True) == names[1:3]
    assert select_topics(names, ['glider/truth/state']) == ['/glider/truth/state']


def test_schedule_orders_by_log_time_or_by_publish_time(tmp_path):
    from glider_bag.replay import open_bags, schedule
    from glider_bag.writer import BagWriter
    path = tmp_path / 'order.mcap'
    with BagWriter(str(path)) as writer:
        writer.add_topic('/p', PITCH)
        # received late: stamps 2, 1, 3 logged at 10, 11, 12
        for log, stamp in ((10, 2), (11, 1), (12, 3)):
            writer.write('/p', pitch_data(stamp, stamp_ns=stamp * NS), log * NS)
    bags = open_bags([path])
    assert [k // NS for k, _ in schedule(bags, ['/p'], 'log')] == [10, 11, 12]
    assert [k // NS for k, _ in schedule(bags, ['/p'], 'publish')] == [1, 2, 3]
    assert Path(path).exists()


def test_lockstep_inputs_wait_for_the_first_context_of_each_topic_to_be_acknowledged(
        tmp_path):
    """Discovery is not symmetric: a subscriber seen by the replay's writer may not have
    matched that writer yet, and a context message (here /p, /q) sent meanwhile would come
    only when the reliable protocol repairs it, after the inputs (/d) of later stamps. So a
    stamp's inputs wait until the first message of every other topic played so far is
    acknowledged, also one played at a stamp without inputs; later stamps do not wait (a
    heartbeat a stamp), nor does a topic after one --lockstep-timeout without it
    (counted)."""
    from types import SimpleNamespace
    from glider_bag.replay import Player, open_bags
    from glider_bag.writer import BagWriter
    path = tmp_path / 'lockstep.mcap'
    with BagWriter(str(path)) as writer:
        for topic in ('/p', '/q', '/d'):
            writer.add_topic(topic, PITCH)
        writer.write('/p', pitch_data(1, stamp_ns=NS), NS)          # a stamp without inputs
        for k in (2, 3):
            for topic in ('/d', '/p', '/q'):
                writer.write(topic, pitch_data(k, stamp_ns=k * NS), k * NS)
    events = []

    class Publisher:
        def __init__(self, name, refusals):
            self.name, self.refusals = name, refusals

        def wait_for_all_acked(self, timeout):
            events.append(('acked?', self.name))
            self.refusals -= 1
            return self.refusals < 0

    args = SimpleNamespace(rate=1.0, lockstep='/answers', lockstep_timeout=0.0)
    player = Player(args, open_bags([path]), ['/p', '/q', '/d'], [])
    player.lockstep_inputs = {'/d'}
    player._live = lambda: True

    def publish(pubs, key, msg, rate):
        events.append(('publish', msg.topic.topic, key // NS))
        player.published[msg.topic.topic] = player.published.get(msg.topic.topic, 0) + 1
        return True

    player._publish = publish
    player._await_answers = lambda expected: events.append(('answers', expected)) or True
    pubs = {'/p': Publisher('/p', 0), '/q': Publisher('/q', 10 ** 6), '/d': None}
    player._play_once(pubs)
    assert events == [
        ('publish', '/p', 1),
        ('publish', '/p', 2), ('publish', '/q', 2),
        ('acked?', '/p'), ('acked?', '/q'),          # /q: never (timeout 0), said once
        ('publish', '/d', 2), ('answers', 1),
        ('publish', '/p', 3), ('publish', '/q', 3), ('publish', '/d', 3), ('answers', 2)]
    assert player.acknowledged == {'/p', '/q'} and player.unacknowledged == 1


# -- bags recorded with an older definition of a type ------------------------------------------
COMMAND = 'glider_msgs/msg/ActuatorCommand'
#: glider_msgs/ActuatorCommand as it was before the float hold (24c3543 .. 58dc244).
OLD_COMMAND_MSG = ('# Actuator command (before the float hold).\nstd_msgs/Header header\n'
                   'float64 u1\nfloat64 u3\nfloat64 u4\nfloat64 roll_angle\nfloat64 rudder\n')


def old_definition(type_name=COMMAND, text=OLD_COMMAND_MSG):
    from glider_bag.definitions import installed_msg_text, message_definition
    return message_definition(type_name, lambda name: text if name == type_name
                              else installed_msg_text(name))


def old_command_bag(path, n=20, text=OLD_COMMAND_MSG, extra=None, start=0):
    """A bag written by mcap_ros2's own writer (another tool) with ``text`` as the
    definition of ActuatorCommand: command i (from ``start``) has u1 = i / 10, u4 = -i *
    1e-6, stamped i x 0.1 s, and the fields ``extra(i)`` (a dict) of a changed ``text``."""
    from mcap_ros2.writer import Writer
    with open(path, 'wb') as f:
        writer = Writer(f)
        schema = writer.register_msgdef(COMMAND, old_definition(text=text))
        for i in range(start, start + n):
            t = i * NS // 10
            fields = {'header': {'stamp': {'sec': t // NS, 'nanosec': t % NS},
                                 'frame_id': 'base_link_frd'},
                      'u1': i / 10, 'u3': 0.0, 'u4': -i * 1e-6, 'roll_angle': 0.0,
                      'rudder': 0.0}
            fields.update(extra(i) if extra else {})
            writer.write_message('/glider/control/command', schema, fields, log_time=t,
                                 publish_time=t)
        writer.finish()


def _first(bag):
    from glider_bag.reader import BagReader
    return next(iter(BagReader(bag).messages())).data


def _translator(bag):
    from glider_bag.definitions import message_definition
    from glider_bag.migrate import Translator
    from glider_bag.reader import BagReader
    from glider_msgs.msg import ActuatorCommand
    topic = BagReader(bag).scan().topics['/glider/control/command']
    return Translator(topic, ActuatorCommand, message_definition(COMMAND))


def test_a_command_recorded_before_the_float_hold_translates_by_field_name(tmp_path):
    from glider_bag.definitions import message_definition
    from glider_bag.migrate import needs_translation
    from glider_bag.reader import BagReader
    from glider_msgs.msg import ActuatorCommand
    from rclpy.serialization import deserialize_message
    bag = tmp_path / 'old.mcap'
    old_command_bag(bag)
    topic = BagReader(bag).scan().topics['/glider/control/command']
    assert needs_translation(topic.definition, message_definition(COMMAND))
    with pytest.raises(Exception):      # as recorded, the bytes are not the installed type
        deserialize_message(_first(bag), ActuatorCommand)
    translate = _translator(bag)
    assert (translate.added, translate.dropped, translate.retyped, translate.nested) == \
        (['mass_mode', 'rp1', 'rp3'], [], [], [])
    got = [translate(m.data) for m in BagReader(bag).messages()]
    assert [m.u1 for m in got] == [i / 10 for i in range(20)]
    assert [m.u4 for m in got] == [-i * 1e-6 for i in range(20)]
    assert [m.header.stamp.sec * NS + m.header.stamp.nanosec for m in got] == \
        [i * NS // 10 for i in range(20)]
    assert {(m.mass_mode, m.rp1, m.rp3, m.header.frame_id) for m in got} == \
        {(ActuatorCommand.FORCE, 0.0, 0.0, 'base_link_frd')}


def test_a_definition_differing_in_comments_only_or_not_ros2msg_needs_no_translation():
    from glider_bag.definitions import installed_msg_text, message_definition
    from glider_bag.migrate import needs_translation, structure
    installed = message_definition(COMMAND)
    commented = old_definition(text='# another comment\n' + installed_msg_text(COMMAND))
    assert commented != installed and not needs_translation(commented, installed)
    assert not needs_translation('', installed)             # a bag without schemas
    assert needs_translation(old_definition(), installed)
    assert not needs_translation(old_definition(), installed, 'ros2idl')  # played as before
    assert structure(installed)['std_msgs/Header'] == [('builtin_interfaces/Time', 'stamp'),
                                                       ('string', 'frame_id')]


@pytest.mark.parametrize('change, fields, text', [
    # u1 recorded as a string (and a field since gone)
    (lambda t: t.replace('float64 u1', 'string u1') + 'float64 fin\n',
     {'u1': 'full', 'fin': 0.1}, r"field u1 \(double\): recorded value 'full' does not fit"),
    # mass_mode recorded wider than the installed uint8: rclpy would wrap 300 to 44
    (lambda t: t + 'int32 mass_mode\n', {'mass_mode': 300},
     r'field mass_mode \(uint8\): recorded value 300 does not fit \(outside the uint8'),
    (lambda t: t + 'int32 mass_mode\n', {'mass_mode': -1}, 'outside the uint8 range'),
    # a number where the installed type has a message
    (lambda t: t.replace('std_msgs/Header header', 'float64 header'), {'header': 1.0},
     'field header: recorded value 1.0 is not a message'),
    # an array where a number is installed
    (lambda t: t.replace('float64 u3', 'float64[] u3'), {'u3': [1.0, 2.0]},
     r'field u3 \(double\): recorded value \[1.0, 2.0\] does not fit'),
])
def test_a_recorded_value_the_installed_field_cannot_hold_is_named(
        tmp_path, change, fields, text):
    from glider_bag.migrate import MigrationError
    bag = tmp_path / 'retyped.mcap'
    recorded = {'header': {'stamp': {'sec': 1, 'nanosec': 0}, 'frame_id': 'base_link_frd'},
                'u1': 0.0, 'u3': 0.0, 'u4': 0.0, 'roll_angle': 0.0, 'rudder': 0.0}
    recorded.update(fields)
    old_command_bag(bag, n=1, text=change(OLD_COMMAND_MSG), extra=lambda i: recorded)
    translate = _translator(bag)
    with pytest.raises(MigrationError, match=text):
        translate(_first(bag))


def test_the_float32_and_integer_ranges_of_an_installed_field():
    from glider_bag.migrate import _primitive
    assert _primitive('float', 3.0e38) == 3.0e38 and _primitive('float', math.inf) == math.inf
    for base, value in (('float', 1e39), ('uint8', 256), ('int8', -129), ('uint32', -1),
                        ('int64', 2 ** 63), ('char', 300)):
        with pytest.raises(ValueError, match='range'):
            _primitive(base, value)
    assert _primitive('uint64', 2 ** 64 - 1) == 2 ** 64 - 1 and _primitive('double', 3) == 3.0
    with pytest.raises(TypeError):
        _primitive('int32', 1.5)


def test_what_a_translation_fills_in_drops_and_converts_is_described(tmp_path):
    bag = tmp_path / 'changed.mcap'
    old_command_bag(bag, n=1, text=OLD_COMMAND_MSG.replace('float64 u1', 'float32 u1')
                    + 'float64 fin\n', extra=lambda i: {'fin': 0.1})
    translate = _translator(bag)
    assert (translate.dropped, translate.retyped) == (['fin'], ['u1'])
    assert translate.describe() == ('not in the bag, left at their defaults: mass_mode, rp1, '
                                    'rp3; dropped: fin; of another type, converted where the '
                                    'values fit: u1')
    assert translate(_first(bag)).u1 == 0.0
    # A nested type changed (a Header with the ROS 1 seq): named, and translated.
    from glider_bag.definitions import installed_msg_text, message_definition
    header = installed_msg_text('std_msgs/msg/Header') + '\nuint32 seq\n'
    from mcap_ros2.writer import Writer
    nested = tmp_path / 'nested.mcap'
    with open(nested, 'wb') as f:
        writer = Writer(f)
        schema = writer.register_msgdef(COMMAND, message_definition(COMMAND, lambda name: (
            header if name in ('std_msgs/Header', 'std_msgs/msg/Header')
            else installed_msg_text(name))))
        writer.write_message('/glider/control/command', schema, {
            'header': {'stamp': {'sec': 2, 'nanosec': 5}, 'frame_id': 'base_link_frd',
                       'seq': 7}, 'u1': 0.5}, log_time=1, publish_time=1)
        writer.finish()
    translate = _translator(nested)
    assert translate.describe() == 'changed nested types: std_msgs/Header'
    msg = translate(_first(nested))
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.u1) == (2, 5, 0.5)
