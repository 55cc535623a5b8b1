"""The live view's configuration and 3-D scene (ROS-free): geometry against scipy's
rotations, and the Foxglove messages decoded through their own protobuf schemas."""

import math

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from glider_bag.ws_client import layout_topics, protobuf_decoder
from ros_testing import REPO_ROOT

NS = 1_000_000_000
CONFIG = REPO_ROOT / 'ros_ws' / 'src' / 'glider_bag' / 'config' / 'live_view.yaml'


def decode(message):
    """Encode a foxglove-sdk message and decode it with its advertised schema."""
    import base64
    schema = message.get_schema()
    return protobuf_decoder(schema.name, base64.b64encode(schema.data))(message.encode())


def flatten(tree, prefix=''):
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flatten(value, f'{prefix}{key}.'))
        else:
            out[prefix + key] = value
    return out


def scene(**parameters):
    from glider_bag.live_view import LiveViewConfig
    from glider_bag.scene import Scene
    return Scene(LiveViewConfig.from_parameters(parameters).scene)


def test_shipped_parameter_file_is_the_defaults():
    from glider_bag.live_view import DEFAULTS
    params = flatten(yaml.safe_load(CONFIG.read_text())['/**/live_view']['ros__parameters'])
    params.pop('use_sim_time')
    assert params == DEFAULTS


def test_from_parameters_checks_and_names_the_bad_parameter():
    from glider_bag.live_view import LiveViewConfig, LiveViewConfigError
    cfg = LiveViewConfig.from_parameters({'port': 0, 'hull.length': 2, 'glide_path.angle': -25})
    assert (cfg.host, cfg.port, cfg.scene.hull_length) == ('127.0.0.1', 0, 2.0)
    assert cfg.scene.glide_angle == pytest.approx(math.radians(-25.0))
    for name, value in (('port', 70000), ('port', '8765'), ('hull.length', -1.0),
                        ('glide_path.angle', 95.0), ('topics', 'x'), ('nope', 1)):
        with pytest.raises(LiveViewConfigError, match=name.replace('.', r'\.')):
            LiveViewConfig.from_parameters({name: value})
    with pytest.raises(LiveViewConfigError, match='two different'):
        LiveViewConfig.from_parameters({'scene.topic': 'a', 'scene.transforms_topic': 'a'})


@pytest.mark.parametrize('theta', [-0.8, -0.3, 0.0, 0.45, 1.2])
def test_pitch_quaternion_rotation_and_heading_agree_with_scipy(theta):
    from glider_bag.scene import heading, pitch_quaternion, rotate
    q = pitch_quaternion(theta)
    # FRD body in NED, nose up positive: a rotation about +y (east/starboard).
    expected = Rotation.from_euler('y', theta)
    assert np.allclose(q, expected.as_quat()) or np.allclose(q, -expected.as_quat())
    nose = rotate(q, (1.0, 0.0, 0.0))
    assert np.allclose(nose, [math.cos(theta), 0.0, -math.sin(theta)])   # up is -z
    assert heading(q) == pytest.approx(0.0, abs=1e-12)
    q3 = Rotation.from_euler('ZYX', [0.7, theta, 0.2]).as_quat()          # yaw, pitch, roll
    assert heading(q3) == pytest.approx(0.7)
    v = np.array([0.3, -1.2, 2.0])
    assert np.allclose(rotate(q3, v), Rotation.from_quat(q3).apply(v))


def test_glide_path_line_has_the_glide_slope_and_passes_through_the_vehicle():
    from glider_bag.scene import glide_path_points
    p = np.array([10.0, 0.0, 4.0])
    a, b = glide_path_points(p, math.radians(-30.0), 0.0, 40.0)
    assert np.allclose((a + b) / 2, p) and np.linalg.norm(b - a) == pytest.approx(40.0)
    # Downward glide at 30 deg: depth grows by tan(30 deg) per metre forward.
    assert (b - a)[2] / (b - a)[0] == pytest.approx(math.tan(math.radians(30.0)))
    a, b = glide_path_points(p, math.radians(20.0), math.pi / 2, 10.0)     # climb, east
    assert np.allclose(b - a, [0.0, 10 * math.cos(math.radians(20)),
                               -10 * math.sin(math.radians(20))])


def test_transforms_put_the_body_at_the_state_and_map_ned_under_enu():
    from glider_bag.scene import ESTIMATE
    s = scene()
    msg = decode(s.move_state(ESTIMATE, 12_300_000_000, 'map_ned', 5.0, 2.5, -0.4))
    enu, body = msg.transforms
    assert (enu.parent_frame_id, enu.child_frame_id) == ('map', 'map_ned')
    r = Rotation.from_quat([enu.rotation.x, enu.rotation.y, enu.rotation.z, enu.rotation.w])
    assert np.allclose(r.apply([[1, 0, 0], [0, 1, 0], [0, 0, 1]]),     # north, east, down
                       [[0, 1, 0], [1, 0, 0], [0, 0, -1]])             # in ENU
    assert (body.parent_frame_id, body.child_frame_id) == ('map_ned', 'base_link_frd')
    assert (body.timestamp.seconds, body.timestamp.nanos) == (12, 300_000_000)
    t = body.translation
    assert (t.x, t.y, t.z) == (5.0, 0.0, 2.5)
    q = [body.rotation.x, body.rotation.y, body.rotation.z, body.rotation.w]
    assert np.allclose(Rotation.from_quat(q).as_matrix(), Rotation.from_euler('y', -0.4)
                       .as_matrix())
    # An empty frame_id takes frames.world; frames.enu empty drops the ENU parent.
    msg = decode(scene(**{'frames.enu': ''}).move_state(ESTIMATE, 0, '', 0.0, 0.0, 0.0))
    assert [(t.parent_frame_id, t.child_frame_id) for t in msg.transforms] == \
        [('map_ned', 'base_link_frd')]


def test_scene_update_has_hulls_locked_to_the_bodies_and_the_glide_path():
    from glider_bag.scene import ESTIMATE, TRUTH
    s = scene(**{'glide_path.length': 20.0, 'hull.length': 1.8})
    assert len(decode(s.update(0)).entities) == 0            # nothing seen yet
    s.move_state(ESTIMATE, 1_000_000_000, 'map_ned', 3.0, 1.5, -0.5)
    s.move_state(TRUTH, 1_000_000_000, 'map_ned', 3.1, 1.4, -0.52)
    s.set_glide_path(math.radians(-25.0))
    entities = {e.id: e for e in decode(s.update(1_000_000_000)).entities}
    assert set(entities) == {'glider/estimate', 'glider/truth', 'glide_path'}
    hull = entities['glider/estimate']
    assert hull.frame_id == 'base_link_frd' and hull.frame_locked
    assert entities['glider/truth'].frame_id == 'base_link_frd_truth'
    cylinder = hull.cylinders[0]
    assert cylinder.size.z == pytest.approx(1.8)
    o = cylinder.pose.orientation      # the cylinder's axis (its z) along body x
    assert np.allclose(Rotation.from_quat([o.x, o.y, o.z, o.w]).apply([0, 0, 1]), [1, 0, 0])
    line = entities['glide_path']
    assert line.frame_id == 'map_ned' and not line.frame_locked
    a, b = (np.array([p.x, p.y, p.z]) for p in line.lines[0].points)
    assert np.allclose((a + b) / 2, [3.0, 0.0, 1.5])
    assert math.degrees(math.atan2(-(b - a)[2], (b - a)[0])) == pytest.approx(-25.0)
    assert float(line.metadata[0].value) == pytest.approx(math.radians(-25.0))
    with pytest.raises(ValueError):
        s.set_glide_path(math.nan)
    # Pitched past the vertical (a tumble) the 2-D line keeps its heading.
    s.move_state(ESTIMATE, 2_000_000_000, 'map_ned', 3.0, 1.5, -2.0)
    line = [e for e in decode(s.update(2_000_000_000)).entities if e.id == 'glide_path'][0]
    a, b = (np.array([p.x, p.y, p.z]) for p in line.lines[0].points)
    assert (b - a)[0] > 0


def test_a_3d_pose_supersedes_the_state_of_its_body():
    from glider_bag.scene import ESTIMATE
    s = scene()
    q = Rotation.from_euler('ZYX', [0.5, -0.3, 0.1]).as_quat()
    tf = decode(s.move(ESTIMATE, 5, 'map_ned', (1.0, 2.0, 3.0), q, from_pose=True))
    t = tf.transforms[-1].translation
    assert (t.x, t.y, t.z) == (1.0, 2.0, 3.0)
    assert s.move_state(ESTIMATE, 6, 'map_ned', 9.0, 9.0, 0.0) is None       # ignored
    line = [e for e in decode(s.update(6)).entities if e.id == 'glide_path'][0]
    a, b = (np.array([p.x, p.y, p.z]) for p in line.lines[0].points)
    assert math.atan2((b - a)[1], (b - a)[0]) == pytest.approx(0.5)         # on the heading
    with pytest.raises(ValueError):
        s.move(ESTIMATE, 7, 'map_ned', (math.nan, 0.0, 0.0), q, from_pose=True)


def test_a_bad_pose_changes_nothing_and_its_body_still_moves_by_its_state():
    """A non-finite 3-D pose is rejected before it supersedes the state: the next state
    still moves the body (it froze it for good)."""
    from glider_bag.scene import ESTIMATE, SceneInputError
    s = scene()
    assert s.move_state(ESTIMATE, 1, 'map_ned', 1.0, 1.0, 0.0) is not None
    with pytest.raises(SceneInputError) as bad:
        s.move(ESTIMATE, 2, 'map_ned', (math.nan, 0.0, 0.0), (0, 0, 0, 1), from_pose=True)
    assert bad.value.rejection.kind == 'message'
    tf = decode(s.move_state(ESTIMATE, 3, 'map_ned', 2.0, 2.5, 0.0))
    assert tf.transforms[-1].translation.x == 2.0 and s.poses[ESTIMATE][0] == 3


def test_a_pose_in_another_frame_or_stamped_before_the_last_is_rejected():
    """Only the world frame (or none) is a parent; a stamp before the body's last pose is
    stale; the same stamp again is a repeat (same pose, ignored) or a duplicate (the first
    pose kept). A rejected pose changes nothing."""
    from glider_bag.scene import ESTIMATE, TRUTH, SceneInputError

    def refused(body, t, frame, x=1.0):
        with pytest.raises(SceneInputError) as bad:
            s.move_state(body, t, frame, x, 2.0, 0.1)
        return bad.value.rejection

    s = scene()
    for frame in ('base_link_frd', 'base_link_frd_truth', 'map'):   # self-loop, re-parent
        bad = refused(ESTIMATE, NS, frame)
        assert bad.kind == 'frame' and repr(frame) in bad.message
    assert s.poses == {}
    for t, frame in ((NS, ''), (2 * NS, 'map_ned')):
        tf = decode(s.move_state(ESTIMATE, t, frame, t / NS, 2.0, 0.1))
        assert [(f.parent_frame_id, f.child_frame_id) for f in tf.transforms] == \
            [('map', 'map_ned'), ('map_ned', 'base_link_frd')]
    bad = refused(ESTIMATE, NS, 'map_ned', x=50.0)                  # stale: no jump back
    assert bad.kind == 'stamp' and s.poses[ESTIMATE][0] == 2 * NS
    again = refused(ESTIMATE, 2 * NS, 'map_ned', x=2.0)             # the same pose again
    assert (again.kind, again.ignore) == ('repeat', True)
    other = refused(ESTIMATE, 2 * NS, 'map_ned', x=7.0)
    assert (other.kind, other.ignore) == ('duplicate', False)
    assert s.poses[ESTIMATE][2][0] == 2.0                           # the first one kept
    assert s.move_state(TRUTH, NS, 'map_ned', 1.0, 2.0, 0.1) is not None   # its own stamps
    # A 3-D pose of the last state's stamp takes over (it is not a duplicate of the state).
    assert s.move(ESTIMATE, 2 * NS, '', (3.0, 0.0, 2.0), (0, 0, 0, 1), from_pose=True)
    assert s.poses[ESTIMATE][2][0] == 3.0
    # The clock starts again (a new run, a looped replay): the earlier stamps are taken.
    s.restart()
    assert s.poses == {}
    assert s.move(ESTIMATE, NS, '', (50.0, 0.0, 2.0), (0, 0, 0, 1), from_pose=True)
    assert s.poses[ESTIMATE][:1] == (NS,) and s.poses[ESTIMATE][2][0] == 50.0
    assert s.move_state(TRUTH, NS // 2, 'map_ned', 7.0, 2.0, 0.1) is not None
    assert s.move_state(ESTIMATE, 3 * NS, '', 1.0, 2.0, 0.1) is None  # still moved by poses


def test_from_parameters_bounds_depth_and_periods_and_wants_distinct_frames():
    """Values rclpy or rmw cannot take (depth beyond a C int, periods of 1e12 s) are
    rejected by the config's checks, and two frames of one name too."""
    from glider_bag.live_view import LiveViewConfig, LiveViewConfigError, check
    for name, value in (('qos.depth', 2 ** 31), ('qos.depth', 0), ('discovery_period', 1e12),
                        ('discovery_period', 1e300), ('retry_period', 1e12),
                        ('message_backlog', 2 ** 40)):
        assert check(name, value)
        with pytest.raises(LiveViewConfigError, match=name.replace('.', r'\.')) as bad:
            LiveViewConfig.from_parameters({name: value})
        assert bad.value.names == (name,)
    cfg = LiveViewConfig.from_parameters({'qos.depth': 100000, 'discovery_period': 1e6,
                                          'retry_period': 0})
    assert (cfg.depth, cfg.discovery_period, cfg.retry_period) == (100000, 1e6, 0.0)
    for frames in ({'frames.body': 'map_ned'}, {'frames.truth': 'base_link_frd'},
                   {'frames.enu': 'base_link_frd_truth'}):
        with pytest.raises(LiveViewConfigError, match='different frames') as bad:
            LiveViewConfig.from_parameters(frames)
        assert set(frames) <= set(bad.value.names)
    assert LiveViewConfig.from_parameters({'frames.enu': ''}).scene.enu_frame == ''


# -- the Foxglove layout -----------------------------------------------------------------------
LAYOUT = REPO_ROOT / 'ros_ws' / 'src' / 'glider_bag' / 'config' / 'foxglove_layout.json'


def mosaic_leaves(node):
    if isinstance(node, str):
        return [node]
    assert node['direction'] in ('row', 'column') and 0 < node['splitPercentage'] < 100
    return mosaic_leaves(node['first']) + mosaic_leaves(node['second'])


def test_shipped_layout_is_the_generated_one_in_the_apps_import_form():
    import json

    from glider_bag import layout as gl
    shipped = LAYOUT.read_text()
    assert shipped == gl.text(), 'regenerate: python -m glider_bag.layout ' + str(LAYOUT)
    layout = json.loads(shipped)
    assert set(layout) == {'configById', 'globalVariables', 'userNodes', 'playbackConfig',
                           'layout'}
    leaves = mosaic_leaves(layout['layout'])
    assert sorted(leaves) == sorted(layout['configById']) and len(set(leaves)) == len(leaves)
    assert {k.split('!')[0] for k in leaves} == {'3D', 'Plot'}
    scene = layout['configById']['3D!scene']
    assert scene['topics'] == {'/glider/live_view/scene': {'visible': True}}
    assert (scene['followTf'], scene['fixedFrame']) == ('base_link_frd', 'map')
    for key, config in layout['configById'].items():
        assert config['foxglovePanelTitle']
        for series in config.get('paths', []):
            assert series['timestampMethod'] == 'headerStamp' and series['enabled']
    # The user script reads served topics and writes under /foxglove_script/.
    (script,) = layout['userNodes'].values()
    source = script['sourceCode']
    assert 'export const inputs = ["/glider/truth/state", "/glider/estimate/state"];' in source
    assert 'export const output = "/foxglove_script/glide_angle";' in source
    assert 'Math.atan2(m.v3, m.v1)' in source


def test_layout_reads_fields_of_the_message_definitions():
    """Every plotted field is a float64 of its topic's message (the types as the nodes
    publish them); the live view test checks the topics against what is served."""
    import json

    from glider_bag.definitions import message_definition, top_level_fields
    types = {'/glider/truth/state': 'glider_msgs/msg/GliderState',
             '/glider/estimate/state': 'glider_msgs/msg/GliderState',
             '/glider/control/glide_path': 'glider_msgs/msg/GlidePath',
             '/glider/control/command': 'glider_msgs/msg/ActuatorCommand',
             '/glider/sensors/depth': 'glider_msgs/msg/Depth',
             '/glider/sensors/moving_mass': 'glider_msgs/msg/MovingMass',
             '/glider/sensors/ballast': 'glider_msgs/msg/Ballast'}
    topics = layout_topics(json.loads(LAYOUT.read_text()))
    assert topics.pop('/foxglove_script/glide_angle') == {'truth_deg', 'estimate_deg'}
    assert topics.pop('/glider/live_view/scene') == set()
    assert set(topics) == set(types)
    for topic, fields in topics.items():
        declared = dict((name, kind) for kind, name in
                        top_level_fields(message_definition(types[topic])))
        assert {declared.get(f) for f in fields} == {'float64'}, topic


def test_live_server_sends_the_last_messages_again_to_a_new_subscriber():
    """ROS-free: a served topic, the scene and the transforms of two bodies, logged before
    a client subscribes, reach it through the resend; a second start reports the port."""
    from glider_bag.live_server import LiveServer
    from glider_bag.scene import ESTIMATE, TRUTH
    from glider_bag.ws_client import FoxgloveClient
    live = LiveServer('/t/scene', '/t/tf')
    assert live.start('127.0.0.1', 0, 100) is None
    other = LiveServer('/u/scene', '/u/tf')
    assert 'in use' in other.start('127.0.0.1', live.port, 100)
    try:
        live.add_topic('/t/x', 'std_msgs/msg/String', 'string data\n')
        s = scene()
        live.forward('/t/x', b'old', 1)
        live.forward('/t/x', b'new', 2)
        assert not live.forward('/t/unknown', b'?', 3)
        live.log_transforms(ESTIMATE, s.move_state(ESTIMATE, 5, '', 1.0, 2.0, 0.1), 5)
        live.log_transforms(TRUTH, s.move_state(TRUTH, 5, '', 1.1, 2.0, 0.1), 5)
        live.log_scene(s.update(5), 5)
        with FoxgloveClient(f'ws://127.0.0.1:{live.port}') as client:
            client.wait_for(lambda: {'/t/x', '/t/scene', '/t/tf'} <= set(client.channels), 10)
            client.subscribe(['/t/x', '/t/scene', '/t/tf'])
            client.wait_for(lambda: live.subscriptions == 3 and live.pending == 3, 10)
            assert live.resend() == 4
            client.wait_for(lambda: len(client.messages['/t/tf']) == 2, 10)
            assert client.messages['/t/x'] == [(2, b'new')]
            frames = {m.transforms[-1].child_frame_id for _, m in client.decoded('/t/tf')}
            assert frames == {'base_link_frd', 'base_link_frd_truth'}
            assert len(client.decoded('/t/scene')[0][1].entities) == 3
            live.broadcast_time(7)
            live.broadcast_time(7)                  # unchanged: not sent again
            live.broadcast_time(8)
            client.wait_for(lambda: 8 in client.times, 10)
            assert client.times == [7, 8]
            assert live.served == {'/t/x': 2, '/t/tf': 2, '/t/scene': 1}
    finally:
        live.stop()


def test_live_server_resends_a_channel_once_and_not_what_came_after_the_subscription():
    """Subscriptions are noted per channel, not queued one a subscription: 200 subscribe /
    unsubscribe pairs of one client cost one resend (the other client got the latched
    message 201 times), and a message logged after the latest subscription (which reached
    the subscribers live) is not resent."""
    import json

    from glider_bag.live_server import LiveServer
    from glider_bag.ws_client import FoxgloveClient
    live = LiveServer('/t/scene', '/t/tf')
    assert live.start('127.0.0.1', 0, 1000) is None
    try:
        live.add_topic('/t/x', 'std_msgs/msg/String', 'string data\n')
        live.forward('/t/x', b'latched', 1)
        url = f'ws://127.0.0.1:{live.port}'
        with FoxgloveClient(url) as victim, FoxgloveClient(url) as spammer:
            for c in (victim, spammer):
                c.wait_for(lambda c=c: '/t/x' in c.channels, 10)
            victim.subscribe(['/t/x'])
            victim.wait_for(lambda: live.pending == 1, 10)
            assert live.resend() == 1
            victim.wait_for(lambda: victim.messages['/t/x'], 10)
            cid = spammer.channels['/t/x']['id']
            for i in range(200):
                for op in ({'op': 'subscribe', 'subscriptions': [{'id': 100 + i,
                                                                  'channelId': cid}]},
                           {'op': 'unsubscribe', 'subscriptionIds': [100 + i]}):
                    spammer._call(spammer._ws.send(json.dumps(op)), 10)
            victim.wait_for(lambda: live.subscriptions == 201, 30)
            assert live.pending == 1 and live.resend() == 1 and live.pending == 0
            live.forward('/t/x', b'end', 2)         # the victim's end marker
            victim.wait_for(lambda: len(victim.messages['/t/x']) == 3, 10)
            assert victim.messages['/t/x'] == [(1, b'latched')] * 2 + [(2, b'end')]
            # Logged after the subscription: it went out live, no resend.
            spammer.subscribe(['/t/x'])
            spammer.wait_for(lambda: live.pending == 1, 10)
            live.forward('/t/x', b'live', 3)
            assert live.resend() == 0 and live.pending == 0
            spammer.wait_for(lambda: spammer.messages['/t/x'], 10)
            assert spammer.messages['/t/x'][-1] == (3, b'live')
    finally:
        live.stop()


def test_live_server_stop_is_bounded_when_a_client_stopped_reading():
    """foxglove-sdk's stop() waits for every connection to close, for ever while a client
    that does not read has the server's send queue full; LiveServer.stop leaves it to a
    daemon thread after its timeout and says so (False); with no such client it stops."""
    from glider_bag.live_server import LiveServer
    from ros_testing import send_queue_filler, stalled_foxglove_client, wait_until
    live = LiveServer('/t/scene', '/t/tf')
    assert live.start('127.0.0.1', 0, 10000) is None
    live.add_topic('/t/x', 'std_msgs/msg/String', 'string data\n')
    port = live.port
    data = b'\x00\x01\x00\x00' + b'y' * 1000

    def send():
        for i in range(1000):
            live.forward('/t/x', data, i)
    sock = stalled_foxglove_client(port, '/t/x', send)
    try:
        assert live.subscriptions == 1
        wait_until(send_queue_filler(send, port, sock.getsockname()[1]), 120, interval=0,
                   message='the send queue did not fill')
        assert live.stop(timeout=0.5) is False
        assert live.server is None and live.stop() is True          # once only
    finally:
        sock.close()
    other = LiveServer('/u/scene', '/u/tf')
    assert other.start('127.0.0.1', 0, 100) is None
    assert other.stop() is True
