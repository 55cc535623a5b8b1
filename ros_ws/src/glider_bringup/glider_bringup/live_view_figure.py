"""The live-view figure: what a Foxglove WebSocket client receives from the live view,
drawn with matplotlib (docs/live_view.png; no Foxglove app is needed).

Usage (``ros2 run glider_bringup live_view_figure``, or ``scripts/live_view_figure.py``)::

    live_view_figure [--out PNG] [--duration S]      # fly the demo graph
    live_view_figure --url ws://127.0.0.1:8765 --seconds 60 [--out PNG]

Without ``--url`` it starts the demo's graph (glider_bringup.demo ``specs()``, lockstep) with
the live view (``glider_bag live_view``, any free port) on a DDS domain of its own, holds
the start until its client (glider_bag.ws_client) has subscribed, and collects until the
simulator is done. With ``--url`` it watches a running live view for ``--seconds`` of wall
time. Decoding uses the advertised schemas only. The figure shows the 3-D scene seen from
the side (the hull primitives of the SceneUpdate placed by the FrameTransforms, the
glide-path line, the tracks of both frames), v1/v3 and pitch of truth and estimate.
"""

import argparse
import math
import os
import re
import sys
import tempfile
import time
from pathlib import Path

PROG = 'live_view_figure'
NS = 1_000_000_000
ESTIMATE, TRUTH = '/glider/estimate/state', '/glider/truth/state'
SCENE, TF = '/glider/live_view/scene', '/glider/live_view/tf'
GATE = 'live_view_figure/ready'


def _default_out():
    from glider_bringup.launcher import REPO_ROOT
    return (REPO_ROOT or Path.cwd()) / 'docs' / 'live_view.png'


DEFAULT_OUT = _default_out()


def fly(duration, log_dir):
    """Run the demo graph with the live view; return the client after the flight."""
    from glider_bag.ws_client import FoxgloveClient
    from glider_bringup import demo
    from glider_bringup import launcher
    specs = demo.specs(Path(log_dir), duration, 'estimate', bag=False)
    specs[0].args += ['-p', f'lockstep.ready_topics:=[estimate/state, truth/state, {GATE}]']
    specs.append(launcher.NodeSpec('glider_bag', 'live_view', [
        '--ros-args', '--params-file', demo.config('glider_bag', 'live_view.yaml'),
        '-p', 'port:=0']))
    env = dict(os.environ)
    group = launcher.LaunchGroup(specs, ns='/glider', sim_time=True, env=env,
                                 log_dir=Path(log_dir) / 'logs', echo=lambda line: None)
    opener = None
    with group:
        deadline = time.monotonic() + 60
        url = None
        while url is None and time.monotonic() < deadline:
            match = re.search(r'serving (ws://(?:[\d.]+|\[[\da-fA-F:.]+\]):\d+):',
                              group.output('live_view'))
            url = match.group(1) if match else time.sleep(0.1)
        if url is None:
            raise RuntimeError('the live view did not start (see its log in '
                               f'{Path(log_dir) / "logs"})')
        with FoxgloveClient(url) as client:
            client.wait_for(lambda: all(t in client.channels
                                        for t in (ESTIMATE, TRUTH, SCENE, TF)),
                            60, 'channels not advertised')
            client.subscribe([ESTIMATE, TRUTH, SCENE, TF])
            client.wait_for(lambda: client.server_info and client.settled, 10)
            try:
                opener = gate(env)
                if group.wait_for_exit('simulator', 30 + 10 * duration) != 0:
                    raise RuntimeError('the simulator failed')
                steps = int(round(duration * 10)) + 1
                client.wait_for(lambda: len(client.messages[ESTIMATE]) >= steps, 60,
                                'estimates missing')
            finally:
                if opener is not None:
                    opener.terminate()
                    opener.wait(10)
    return client, url


def gate(env):
    """Open the simulator's start gate: a publisher and a subscriber on GATE, in a child
    process (so that this one needs no rclpy) that lives until it is terminated."""
    import subprocess
    code = ('import rclpy\nfrom rclpy.executors import ExternalShutdownException\n'
            'from std_msgs.msg import String\nrclpy.init()\n'
            'n = rclpy.create_node("live_view_figure", namespace="/glider")\n'
            f'p = n.create_publisher(String, "{GATE}", 1)\n'
            f's = n.create_subscription(String, "{GATE}", lambda m: None, 1)\n'
            'try:\n    rclpy.spin(n)\nexcept (KeyboardInterrupt, ExternalShutdownException):\n'
            '    pass\n')
    return subprocess.Popen([sys.executable, '-c', code], env=env)


def watch(url, seconds):
    from glider_bag.ws_client import FoxgloveClient
    with FoxgloveClient(url) as client:
        client.wait_for(lambda: SCENE in client.channels and TF in client.channels, 30,
                        'no live view scene at ' + url)
        topics = [t for t in (ESTIMATE, TRUTH, SCENE, TF) if t in client.channels]
        client.subscribe(topics)
        time.sleep(seconds)             # a person watching for that long
    return client, url


def _stamp(ts):
    return ts.seconds * NS + ts.nanos


def silhouettes(entity, transform):
    """x-z outlines (list of (N, 2) arrays) of the bounding boxes of the entity's
    primitives (cylinders, cubes, spheres), placed by the transform (translation, rotation)
    of its frame."""
    import numpy as np
    from scipy.spatial.transform import Rotation
    t, r = transform
    body = Rotation.from_quat([r.x, r.y, r.z, r.w])
    origin = np.array([t.x, t.y, t.z])
    corners = np.array([[sx, sy, sz] for sx in (-.5, .5) for sy in (-.5, .5)
                        for sz in (-.5, .5)])
    out = []
    for primitive in list(entity.cylinders) + list(entity.cubes) + list(entity.spheres):
        p, q, s = primitive.pose.position, primitive.pose.orientation, primitive.size
        local = Rotation.from_quat([q.x, q.y, q.z, q.w]).apply(
            corners * [s.x, s.y, s.z]) + [p.x, p.y, p.z]
        world = body.apply(local) + origin
        xz = world[:, [0, 2]]
        centre = xz.mean(axis=0)
        order = np.argsort(np.arctan2(*(xz - centre).T[::-1]))
        out.append(xz[order])
    return out


class NothingToDraw(RuntimeError):
    """The client received nothing the figure shows."""


def _decoded(client, topic):
    """What ``client`` received on ``topic`` (none when it was not advertised)."""
    return client.decoded(topic) if topic in client.channels else []


def draw(client, url, out):
    """Draw what ``client`` received from the live view at ``url`` into the PNG ``out``.

    Raises
    ------
    NothingToDraw
        When no state, transform or scene update was received.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    states = {topic: [(m.header.stamp.sec + m.header.stamp.nanosec / NS, m)
                      for _, m in _decoded(client, topic)] for topic in (TRUTH, ESTIMATE)}
    transforms = {}
    tf_messages = _decoded(client, TF)
    updates = [u for _, u in _decoded(client, SCENE)]
    if not (states[TRUTH] or states[ESTIMATE] or tf_messages or updates):
        raise NothingToDraw(f'nothing to draw: no state, transform or scene update '
                            f'received from {url}')
    for _, msg in tf_messages:
        for tf in msg.transforms:
            if tf.parent_frame_id != 'map':
                transforms.setdefault(tf.child_frame_id, {})[_stamp(tf.timestamp)] = (
                    tf.translation, tf.rotation)
    counts = {t: len(client.messages.get(t, ())) for t in (ESTIMATE, TRUTH, SCENE, TF)}

    fig = plt.figure(figsize=(13, 8))
    grid = fig.add_gridspec(2, 2, width_ratios=[1.25, 1], hspace=0.35, wspace=0.22)
    colors = {'base_link_frd': '#f5a00a', 'base_link_frd_truth': '#6d7f91'}

    def scene(ax, picked, zoom=None):
        for frame, poses in transforms.items():
            stamps = sorted(poses)
            xz = np.array([[poses[t][0].x, poses[t][0].z] for t in stamps])
            ax.plot(xz[:, 0], xz[:, 1], color=colors.get(frame, 'k'), lw=1.0,
                    ls='-' if frame == 'base_link_frd' else '--',
                    label=f'{frame} (FrameTransforms)')
        for update in picked:
            for entity in update.entities:
                if entity.id == 'glide_path':
                    a, b = entity.lines[0].points
                    ax.plot([a.x, b.x], [a.z, b.z], color='#18c5d8', lw=0.9, alpha=0.6)
                    continue
                poses = transforms.get(entity.frame_id, {})
                t = _stamp(entity.timestamp)
                if t not in poses:
                    continue
                truth = entity.id.endswith('truth')
                for outline in silhouettes(entity, poses[t]):
                    ax.fill(outline[:, 0], outline[:, 1], color=colors.get(entity.frame_id, 'k'),
                            alpha=0.45 if truth else 0.95, lw=0, zorder=3)
        ax.plot([], [], color='#18c5d8', lw=0.9, label='glide path (SceneUpdate line)')
        if zoom is not None:
            (x, z), half = zoom
            ax.set_xlim(x - half, x + half)
            ax.set_ylim(z - half * 0.6, z + half * 0.6)
        ax.invert_yaxis()
        ax.set_aspect('equal', adjustable='box' if zoom else 'datalim')
        ax.set_xlabel('x [m] (map_ned)')
        ax.set_ylabel('depth z [m] (down)')
        ax.grid(alpha=0.3)

    ax = fig.add_subplot(grid[0, 0])
    scene(ax, updates[::max(1, len(updates) // 8)] + updates[-1:])
    ax.set_title('3-D scene seen from the side: tracks, glide paths, hulls')
    ax.legend(loc='upper right', fontsize=8)
    if updates:
        last = updates[-1]
        hull = [e for e in last.entities if e.frame_id == 'base_link_frd']
        t = _stamp(hull[0].timestamp) if hull else None
        centre = transforms.get('base_link_frd', {}).get(t)
        ax_zoom = fig.add_subplot(grid[1, 0])
        scene(ax_zoom, [last], zoom=((centre[0].x, centre[0].z), 2.5) if centre else None)
        when = 'no estimate hull' if t is None else f't = {t / NS:.1f} s'
        ax_zoom.set_title(f'the last scene update ({when}): estimate hull, '
                          'truth ghost, glide path', fontsize=10)

    ax_v = fig.add_subplot(grid[0, 1])
    ax_p = fig.add_subplot(grid[1, 1], sharex=ax_v)
    for topic, style, label in ((TRUTH, '-', 'truth'), (ESTIMATE, '--', 'estimate')):
        if not states[topic]:
            continue
        t = np.array([s for s, _ in states[topic]])
        m = [msg for _, msg in states[topic]]
        ax_v.plot(t, [x.v1 for x in m], style, color='#1f77b4', label=f'v1 {label}')
        ax_v.plot(t, [x.v3 for x in m], style, color='#d62728', label=f'v3 {label}')
        theta = np.degrees([x.theta for x in m])
        xi = theta - np.degrees([math.atan2(x.v3, x.v1) for x in m])
        ax_p.plot(t, theta, style, color='#2ca02c', label=f'pitch {label}')
        ax_p.plot(t, xi, style, color='#9467bd', label=f'glide angle {label}')
    ax_v.set_ylabel('[m/s]')
    ax_v.set_title('estimate/state and truth/state (cdr, ros2msg schema)')
    if ax_v.get_legend_handles_labels()[0]:
        ax_v.legend(fontsize=8, ncol=2)
    ax_p.set_ylabel('[deg]')
    ax_p.set_xlabel('header stamp [s] (simulated)')
    if ax_p.get_legend_handles_labels()[0]:
        ax_p.legend(fontsize=8, ncol=2)
    for a in (ax_v, ax_p):
        a.grid(alpha=0.3)
    fig.suptitle(f'What a Foxglove WebSocket client received from the live view ({url}, '
                 f'subprotocol {client.subprotocol}): {counts[ESTIMATE]} estimates, '
                 f'{counts[TRUTH]} truths, {counts[SCENE]} scene updates, {counts[TF]} '
                 'transforms', fontsize=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', default=str(DEFAULT_OUT),
                        help='the PNG (default: docs/live_view.png of the checkout)')
    parser.add_argument('--duration', type=float, default=120.0,
                        help='simulated seconds to fly (default 120)')
    parser.add_argument('--url', help='watch this running live view instead of flying')
    parser.add_argument('--seconds', type=float, default=30.0,
                        help='with --url: wall seconds to watch (default 30)')
    args = parser.parse_args(argv)
    if args.duration <= 0 or args.seconds <= 0:
        print(f'{PROG}: error: --duration and --seconds must be > 0', file=sys.stderr)
        return 2
    try:
        if args.url:
            client, url = watch(args.url, args.seconds)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                client, url = fly(args.duration, tmp)
    except (OSError, RuntimeError, AssertionError, ImportError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    try:
        draw(client, url, Path(args.out))
    except Exception as exc:            # what a live view sent: one line, never a traceback
        print(f'{PROG}: error: {type(exc).__name__}: {exc}', file=sys.stderr)
        return 2
    print(args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
