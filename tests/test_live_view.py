"""The live view node: a real Foxglove WebSocket client (glider_bag.ws_client) watches
the demo's graph fly and what it decodes, with the advertised schemas only, matches the bag
of the same run; a port in use, bad messages and a client that drops mid-stream do not
stop the node."""

import contextlib
import math
import re
import socket

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bench.benchlib import json_line
from glider_bag.ws_client import FoxgloveClient, layout_topics, ros2msg_decoder
from glider_bringup import demo
from glider_ros.node_tools import destroy_nodes
from ros_testing import BackgroundSpin

NS = 1_000_000_000
DURATION = 60.0                         # [s] simulated
STEPS = 601
STATE = ('x', 'z', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3', 'mb')
ESTIMATE, TRUTH = '/glider/estimate/state', '/glider/truth/state'
GLIDE_PATH = '/glider/control/glide_path'
SCENE, TF = '/glider/live_view/scene', '/glider/live_view/tf'
GATE = '/glider/live_test/ready'
XI = math.radians(-30.0)                # the glide path the test sets before the start
LINE_DEFAULT = -10.0                    # [deg] the live view's line angle until then


def stamp(msg):
    from glider_ros.conversions import time_to_ns
    return time_to_ns(msg.header.stamp)


def proto_stamp(ts):
    return ts.seconds * NS + ts.nanos


def served_url(output):
    match = re.search(r'serving (ws://(?:[\d.]+|\[[\da-fA-F:.]+\]):\d+):', output)
    return match.group(1) if match else None


def live_view_node(rclpy_context, **parameters):
    from rclpy.parameter import Parameter

    from glider_bag.live_view_node import LiveViewNode
    overrides = [Parameter(k, value=v) for k, v in parameters.items()]
    return LiveViewNode(context=rclpy_context(), namespace='/glider',
                        parameter_overrides=overrides)


def test_figure_script_names_a_bad_argument_or_an_absent_server_in_one_line():
    import subprocess
    import sys

    from ros_testing import SCRIPTS_DIR
    for args, text in ((['--duration', '0'], 'must be > 0'),
                       (['--url', 'ws://127.0.0.1:1', '--seconds', '1'], 'error')):
        result = subprocess.run([sys.executable, str(SCRIPTS_DIR / 'live_view_figure.py'),
                                 *args], capture_output=True, text=True, timeout=60)
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.splitlines()) == 1 and text in result.stderr


def test_figure_draws_what_a_live_view_without_estimates_sent_or_says_it_has_nothing(
        tmp_path):
    """A live view serving only the truth's scene (no state channels, no estimate hull)
    is drawn (it raised KeyError on the state channels not advertised, then divided None);
    one that sent nothing is one line and exit 2 (it was a traceback)."""
    import subprocess
    import sys

    from glider_bag.live_server import LiveServer
    from glider_bag.live_view import LiveViewConfig
    from glider_bag.scene import TRUTH as BODY, Scene
    from glider_bringup import live_view_figure
    from ros_testing import SCRIPTS_DIR, wait_until
    live = LiveServer(SCENE, TF)
    assert live.start('127.0.0.1', 0, 100) is None
    try:
        url = f'ws://127.0.0.1:{live.port}'
        result = subprocess.run([sys.executable, str(SCRIPTS_DIR / 'live_view_figure.py'),
                                 '--url', url, '--seconds', '0.5', '--out',
                                 str(tmp_path / 'none.png')],
                                capture_output=True, text=True, timeout=120)
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.splitlines()) == 1 and 'nothing to draw' in result.stderr
        scene = Scene(LiveViewConfig.from_parameters().scene)
        k = 0

        def step():
            nonlocal k
            k += 1
            live.log_transforms(BODY, scene.move_state(BODY, k * NS, '', 0.5 * k, 1.0, 0.1), k)
            live.log_scene(scene.update(k * NS), k)
        for _ in range(3):
            step()
        with FoxgloveClient(url) as client:
            client.wait_for(lambda: SCENE in client.channels and TF in client.channels, 10)
            client.subscribe([SCENE, TF])

            # Flown on until both channels have arrived (a subscription takes effect some
            # time after the server's on_subscribe; a message logged before is not sent).
            def arrived():
                live.resend()
                step()
                return client.messages[SCENE] and client.messages[TF]
            wait_until(arrived, 10, message='the scene and transforms did not arrive')
        live_view_figure.draw(client, url, tmp_path / 'truth.png')
        assert (tmp_path / 'truth.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    finally:
        live.stop()


def test_a_port_in_use_is_reported_once_and_taken_once_free(rclpy_context, wait_until):
    busy = socket.socket()
    busy.bind(('127.0.0.1', 0))
    busy.listen()
    port = busy.getsockname()[1]
    node = live_view_node(rclpy_context, port=port, retry_period=0.05)
    spin = BackgroundSpin(node)
    try:
        assert node.url is None and node.rejections.counts['server'] == 1
        wait_until(lambda: node.attempts >= 4, 20, message='no retries')
        assert node.rejections.counts == {'server': 1}          # one report, not one a try
        busy.close()
        wait_until(lambda: node.url is not None, 20, message='port not taken')
        assert node.url == f'ws://127.0.0.1:{port}'
        with FoxgloveClient(node.url) as client:
            assert client.subprotocol in ('foxglove.websocket.v1', 'foxglove.sdk.v1')
            client.wait_for(lambda: SCENE in client.channels and TF in client.channels, 10)
        assert client._loop.is_closed()
    finally:
        spin.stop()
        node.on_shutdown()
        destroy_nodes([node])


def test_a_host_it_cannot_listen_on_is_reported_once_and_ipv6_is_bracketed(
        rclpy_context, wait_until):
    """An unknown host is no port in use: one report, no retries (it retried for ever with
    a hint about another live view); the node stays up. An IPv6 host is served as
    ws://[::1]:port (it was ws://::1:port)."""
    node = live_view_node(rclpy_context, host='nonexistent.invalid', port=0,
                          retry_period=0.05)
    try:
        assert node.url is None and node.rejections.counts == {'server': 1}
        assert not node.retrying and node._retry is None and node.attempts == 1
    finally:
        node.on_shutdown()
        destroy_nodes([node])
    node = live_view_node(rclpy_context, host='::1', port=0)
    try:
        if node.url is None:
            pytest.skip('no IPv6 loopback here')
        assert re.fullmatch(r'ws://\[::1\]:\d+', node.url)
        assert served_url(f'serving {node.url}: open it') == node.url
        with FoxgloveClient(node.url) as client:
            client.wait_for(lambda: SCENE in client.channels, 10)
    finally:
        node.on_shutdown()
        destroy_nodes([node])


def test_bad_messages_and_a_client_dropped_mid_stream_do_not_stop_it(
        rclpy_context, ros_node, wait_until):
    from glider_msgs.msg import GliderState

    from glider_ros.conversions import state_to_msg
    from glider_ros.qos import DATA_QOS
    node = live_view_node(rclpy_context, port=0)
    spin = BackgroundSpin(node)
    pub_node = ros_node('live_test_pub')
    pub = pub_node.create_publisher(GliderState, ESTIMATE, DATA_QOS)
    opened = contextlib.ExitStack()     # the clients closed whatever happens (closed: nothing)
    try:
        wait_until(lambda: ESTIMATE in node.live.channels, 20,
                   message='estimate not served')
        clients = [opened.enter_context(FoxgloveClient(node.url)) for _ in range(2)]
        for c in clients:
            c.wait_for(lambda c=c: ESTIMATE in c.channels, 10)
            c.subscribe([ESTIMATE, SCENE])
        # Subscribed, and the (empty) resends of the last messages done: counts are exact.
        wait_until(lambda: node.live.subscriptions == 4 and not node.live.pending, 20,
                   message='subscriptions not registered')

        def good(t):
            return state_to_msg(np.arange(11.0) * 0.1, t, 'map_ned', np.eye(11))

        pub.publish(good(NS))
        for c in clients:
            c.wait_for(lambda c=c: len(c.messages[SCENE]) == 1, 20, 'first scene missing')
        clients[0].abort()                              # gone without a closing handshake
        bad = good(2 * NS)
        bad.theta = math.nan
        pub.publish(bad)
        pub.publish(b'\x00\x01\x00\x00garbage')         # not a GliderState at all
        body_frame = good(2 * NS)                       # a self-loop base_link_frd -> itself
        body_frame.header.frame_id = 'base_link_frd'
        pub.publish(body_frame)
        pub.publish(good(NS // 2))                      # stale: the body would jump back
        pub.publish(good(3 * NS))
        c = clients[1]
        c.wait_for(lambda: len(c.messages[SCENE]) == 2, 20, 'scene after the bad ones')
        c.wait_for(lambda: len(c.messages[ESTIMATE]) == 6, 20, 'forwarded messages')
        assert node.rejections.counts == {'message': 2, 'frame': 1, 'stamp': 1}
        assert node.live.served[ESTIMATE] == 6 and node.live.served[SCENE] == 2
        # Forwarded as they came, the garbage too; the scene moved on with the good one.
        assert c.messages[ESTIMATE][2][1] == b'\x00\x01\x00\x00garbage'
        decode = ros2msg_decoder('glider_msgs/msg/GliderState', c.channels[ESTIMATE]['schema'])
        assert stamp(decode(c.messages[ESTIMATE][5][1])) == 3 * NS
        assert math.isnan(decode(c.messages[ESTIMATE][1][1]).theta)
        assert [proto_stamp(u.entities[0].timestamp) for _, u in c.decoded(SCENE)] == \
            [NS, 3 * NS]
    finally:
        opened.close()
        spin.stop()
        node.on_shutdown()
        destroy_nodes([node])


def test_a_clock_that_goes_back_starts_the_scene_again(rclpy_context, ros_node, wait_until):
    """On sim time, /clock set back (a new run, a looped replay with --clock): the states
    of the new run, stamped before the last one, move the body (they were refused as stale,
    and a looped replay's body stood still for its whole second loop)."""
    from builtin_interfaces.msg import Time
    from glider_msgs.msg import GliderState
    from rosgraph_msgs.msg import Clock

    from glider_ros.conversions import state_to_msg
    from glider_ros.qos import DATA_QOS
    node = live_view_node(rclpy_context, port=0, use_sim_time=True)
    spin = BackgroundSpin(node)
    pub_node = ros_node('live_test_clock')
    clock = pub_node.create_publisher(Clock, '/clock', 10)
    pub = pub_node.create_publisher(GliderState, ESTIMATE, DATA_QOS)
    try:
        wait_until(lambda: ESTIMATE in node.live.channels and pub.get_subscription_count()
                   and clock.get_subscription_count(), 20, message='not served')

        def tick(t):
            # Sent until the node's clock shows it (a tick sent before the node's reader
            # matched the writer is lost: discovery is not symmetric; a repeat changes
            # nothing).
            clock.publish(Clock(clock=Time(sec=t // NS)))
            return node.get_clock().now().nanoseconds == t
        for t, x in ((20 * NS, 20.0), (2 * NS, 2.0), (3 * NS, 3.0)):
            wait_until(lambda t=t: tick(t), 20, message=f'the clock did not reach {t / NS} s')
            state = np.zeros(11)
            state[0] = x
            pub.publish(state_to_msg(state, t, 'map_ned', np.eye(11)))
            wait_until(lambda t=t: node.scene.poses.get('estimate', (None,))[0] == t
                       or node.rejections.counts, 20, message=f'the state at {t / NS} s')
            assert not node.rejections.counts, node.rejections.counts
            assert node.scene.poses['estimate'][2][0] == x
        assert node.restarts == 1
    finally:
        spin.stop()
        node.on_shutdown()
        destroy_nodes([node])


def test_parameters_rclpy_cannot_take_are_rejected_and_the_defaults_used(
        rclpy_context, ros_node, wait_until):
    """A depth beyond rmw's C int and periods no timer can have were taken (then killed the
    node, in its constructor or its timers); now each is rejected once and the node runs
    with the default."""
    from std_msgs.msg import String

    from glider_bag.live_view import DEFAULTS
    bad = {'qos.depth': 2 ** 31, 'discovery_period': 1e300, 'retry_period': 1e12}
    node = live_view_node(rclpy_context, port=0, **bad)
    spin = BackgroundSpin(node)
    try:
        assert node.rejections.counts == {'parameter': 3}
        cfg = node.config
        assert (cfg.depth, cfg.discovery_period, cfg.retry_period) == \
            (DEFAULTS['qos.depth'], DEFAULTS['discovery_period'], DEFAULTS['retry_period'])
        pub = ros_node('live_test_params').create_publisher(String, '/glider/params_x', 10)
        pub.publish(String(data='x'))
        wait_until(lambda: '/glider/params_x' in node.subscriptions_by_topic, 20,
                   message='the topic was not served')
        assert node.rejections.counts == {'parameter': 3}
    finally:
        spin.stop()
        node.on_shutdown()
        destroy_nodes([node])


def test_a_client_that_stopped_reading_does_not_hold_the_shutdown(launch, ros_node,
                                                                  wait_until):
    """A client that subscribed and then stopped reading (a frozen tab) fills the server's
    send queue, and foxglove-sdk's stop() then waits for ever: the live view ignored SIGINT
    and its report was lost (SIGKILL). Now it prints the report, abandons the stop after
    its bound and exits 0 on SIGINT."""
    from glider_bringup.launcher import NodeSpec
    from std_msgs.msg import String

    from glider_ros.qos import DATA_QOS
    from ros_testing import send_queue_filler, stalled_foxglove_client
    flood = '/glider/live_test/flood'
    group = launch(NodeSpec('glider_bag', 'live_view', ['--ros-args', '-p', 'port:=0']),
                   ns='/glider')
    url = wait_until(lambda: served_url(group.output('live_view')), 60,
                     message='the live view did not say where it serves')
    port = int(url.rsplit(':', 1)[1])
    pub = ros_node('live_test_flood').create_publisher(String, flood, DATA_QOS)
    data = String(data='y' * 1000)

    def send():
        for _ in range(1000):
            pub.publish(data)
    sock = stalled_foxglove_client(port, flood, send, timeout=60)
    try:
        wait_until(send_queue_filler(send, port, sock.getsockname()[1]), 180,
                   message='the send queue did not fill')
        assert group.stop(), group.output('live_view')[-2000:]       # SIGINT was enough
    finally:
        sock.close()
    assert group.processes['live_view'].returncode == 0
    output = group.output('live_view')
    report = json_line(output, 'live_view')
    assert report['served'][flood] > 0 and report['subscriptions'] == 1
    assert 'abandoned' in output


@pytest.fixture
def flight(launch, ros_node, tmp_path, wait_until):
    """The demo's graph and the live view as real processes, held at the start by a gate
    topic until a WebSocket client has subscribed and the glide path (set by the test; the
    controller's -30 deg, 0.3 m/s, but not the live view's default angle) has come back
    through the live view; then 60 s of simulated flight."""
    from glider_msgs.msg import GlidePath
    from glider_bringup.launcher import NodeSpec
    from std_msgs.msg import String

    from glider_ros.conversions import glide_path_to_msg
    from glider_ros.qos import LATCHED_QOS
    out = tmp_path / 'run'
    out.mkdir()
    specs = demo.specs(out, DURATION, 'estimate')
    specs[0].args += ['-p', 'lockstep.ready_topics:=[estimate/state, truth/state, '
                            'recorder/ready, live_test/ready]']
    specs.append(NodeSpec('glider_bag', 'live_view', [
        '--ros-args', '--params-file', demo.config('glider_bag', 'live_view.yaml'),
        '-p', 'port:=0', '-p', f'glide_path.angle:={LINE_DEFAULT}']))
    group = launch(*specs, ns='/glider', sim_time=True)
    url = wait_until(lambda: served_url(group.output('live_view')), 60,
                     message='the live view did not say where it serves')
    with FoxgloveClient(url) as client:     # its messages stay for the tests once closed
        client.wait_for(lambda: all(t in client.channels
                                    for t in (ESTIMATE, TRUTH, GLIDE_PATH, SCENE, TF)), 60,
                        'channels not advertised')
        client.subscribe([ESTIMATE, TRUTH, SCENE, TF])
        client.subscribe([GLIDE_PATH])              # handled after the first op
        node = ros_node('live_test')
        path_pub = node.create_publisher(GlidePath, GLIDE_PATH, LATCHED_QOS)
        path_pub.publish(glide_path_to_msg(XI, 0.3, 0.04, 0, ''))
        client.wait_for(lambda: client.messages[GLIDE_PATH], 30, 'glide path not served back')
        # A subscription that foxglove-sdk refused as an unknown channel (it sends a
        # channel's advertise before the channel is in its table) is sent again by the
        # client: written out before the flight starts (its refusal came before the glide
        # path it served back).
        client.wait_for(lambda: client.settled, 30, 'subscriptions sent again not written')
        gate = node.create_publisher(String, GATE, LATCHED_QOS)
        gate.publish(String(data='go'))
        assert group.wait_for_exit('simulator', 180) == 0
        client.wait_for(lambda: len(client.messages[ESTIMATE]) >= STEPS
                        and len(client.messages[SCENE]) >= STEPS, 60, 'estimates missing')
        group.stop()
    bags = sorted(out.glob('*.mcap'))
    assert len(bags) == 1
    finished = json_line(group.output('simulator'), 'finished')
    assert finished, group.output('simulator')[-3000:]
    return dict(client=client, bag=bags[0], output=group.output('live_view'),
                reasks=finished['reasks'])


def bag_messages(bag, topic):
    """``{stamp: (raw, message)}`` of ``topic`` in the bag, decoded by rosbags from the
    bag's own schemas (the WebSocket side is decoded by mcap_ros2, glider_bag.ws_client)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    out = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            out[stamp(msg)] = (bytes(raw), msg)
    return out


def test_live_view_serves_what_the_bag_holds(flight, tmp_path):
    client, bag = flight['client'], flight['bag']
    info = client.server_info
    assert 'time' in info['capabilities']
    # The time is broadcast at each message, by the live view's clock then: in order, and
    # within the run (its last /clock ticks may come after the last messages: run 120).
    assert client.times and client.times == sorted(client.times)
    assert 0 < max(client.times) <= int(DURATION * NS)
    channel = client.channels[ESTIMATE]
    assert (channel['encoding'], channel['schemaEncoding'], channel['schemaName']) == \
        ('cdr', 'ros2msg', 'glider_msgs/msg/GliderState')
    assert (client.channels[SCENE]['schemaName'], client.channels[TF]['schemaName']) == \
        ('foxglove.SceneUpdate', 'foxglove.FrameTransforms')
    from mcap.reader import make_reader
    with open(bag, 'rb') as stream:
        schemas = {s.name: s.data.decode() for s in make_reader(stream).get_summary()
                   .schemas.values()}
    assert channel['schema'] == schemas['glider_msgs/msg/GliderState']

    estimates = bag_messages(bag, ESTIMATE)
    truths = bag_messages(bag, TRUTH)
    assert len(estimates) == len(truths) == STEPS
    # Every estimate, in order, the same bytes and (decoded with the advertised schema by
    # mcap_ros2; the bag's by rosbags) the same fields.
    received = client.decoded(ESTIMATE)
    # A step asked again after a stall (a loaded machine) has its estimate published, and
    # forwarded, again: the same bytes right after the first.
    again = [i for i in range(1, len(received))
             if stamp(received[i][1]) == stamp(received[i - 1][1])]
    assert len(again) <= flight['reasks']
    assert all(client.messages[ESTIMATE][i][1] == client.messages[ESTIMATE][i - 1][1]
               for i in again)
    assert [stamp(m) for i, (_, m) in enumerate(received) if i not in again] == \
        sorted(estimates)
    for (_, data), (_, msg) in zip(client.messages[ESTIMATE], received):
        raw, expected = estimates[stamp(msg)]
        assert data == raw
        assert [getattr(msg, f) for f in STATE] == [getattr(expected, f) for f in STATE]
        assert list(msg.covariance) == list(expected.covariance)
    assert [stamp(m) for _, m in client.decoded(TRUTH)] == sorted(truths)
    path = ros2msg_decoder('glider_msgs/msg/GlidePath',
                           client.channels[GLIDE_PATH]['schema'])(
        client.messages[GLIDE_PATH][0][1])
    assert path.xi_d == pytest.approx(XI)
    assert [m.xi_d for _, m in bag_messages(bag, GLIDE_PATH).values()] == [path.xi_d]

    # The frames: one transform per estimate and per truth, at the state's pose.
    bodies = {'base_link_frd': (estimates, []), 'base_link_frd_truth': (truths, [])}
    for _, msg in client.decoded(TF):
        enu, body = msg.transforms
        assert (enu.parent_frame_id, enu.child_frame_id, body.parent_frame_id) == \
            ('map', 'map_ned', 'map_ned')
        states, seen = bodies[body.child_frame_id]
        t = proto_stamp(body.timestamp)
        seen.append(t)
        state = states[t][1]
        tr, r = body.translation, body.rotation
        assert (tr.x, tr.y, tr.z) == (state.x, 0.0, state.z)
        assert np.allclose(Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix(),
                           Rotation.from_euler('y', state.theta).as_matrix(), atol=1e-12)
    for states, seen in bodies.values():
        assert seen == sorted(states)

    # The scene: one update per estimate, hulls locked to the body frames, the glide path
    # through the estimated position at the angle the bag's GlidePath commands. (The
    # truth's hull is there from the first truth on, whichever of the two topics the live
    # view heard first.)
    updates = [{e.id: e for e in u.entities} for _, u in client.decoded(SCENE)]
    assert len(updates) == STEPS
    with_truth = ['glider/truth' in u for u in updates]
    assert with_truth == sorted(with_truth) and with_truth[-1]
    for entities in updates:
        assert set(entities) - {'glider/truth'} == {'glider/estimate', 'glide_path'}
        assert entities['glider/estimate'].frame_id == 'base_link_frd'
        assert entities['glider/estimate'].frame_locked
        line = entities['glide_path']
        state = estimates[proto_stamp(line.timestamp)][1]
        a, b = (np.array([p.x, p.y, p.z]) for p in line.lines[0].points)
        assert np.allclose((a + b) / 2, [state.x, 0.0, state.z], atol=1e-9)
        assert math.atan2(-(b - a)[2], (b - a)[0]) == pytest.approx(path.xi_d, abs=1e-12)

    # What the shipped Foxglove layout plots is served, fields and all.
    from glider_bag.definitions import top_level_fields
    from glider_bag.layout import exported
    for topic, fields in layout_topics(exported()).items():
        if topic.startswith('/foxglove_script/'):
            continue
        assert topic in client.channels, topic
        if client.channels[topic]['encoding'] == 'cdr':
            names = {name for _, name in top_level_fields(client.channels[topic]['schema'])}
            assert fields <= names, topic

    # The live-view figure renders from what the client received.
    from glider_bringup import live_view_figure
    live_view_figure.draw(client, 'ws://test', tmp_path / 'live_view.png')
    data = (tmp_path / 'live_view.png').read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 50000

    report = json_line(flight['output'], 'live_view')
    assert report['rejected'] == {}          # a repeated estimate is ignored, not rejected
    assert report['served'][ESTIMATE] == STEPS + len(again)
    assert report['served'][SCENE] == len(updates)
