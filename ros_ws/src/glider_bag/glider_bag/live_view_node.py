"""``live_view``: serves the glider topics and a 3-D scene to Foxglove, live.

A Foxglove WebSocket server (foxglove-sdk; ``host``:``port``, default 127.0.0.1:8765,
``port`` 0 takes any free port) that

* serves every ROS topic matching ``topics`` and not ``exclude`` (default: everything under
  the node's namespace) as a channel of its own, with the type's full ``ros2msg`` schema
  (as rosbag2 writes it into MCAP, glider_bag.definitions) and ``cdr`` message encoding: the
  serialized bytes are forwarded as they arrive (raw subscriptions, as the recorder does;
  the topics are found as the recorder finds them, glider_bag.discovery);
* serves a 3-D scene (glider_bag.scene) on two channels of Foxglove's own schemas
  (protobuf): ``scene.transforms_topic`` (foxglove.FrameTransforms: map -> map_ned ->
  base_link_frd from ``scene.estimate``, and base_link_frd_truth from ``scene.truth``; a
  PoseStamped on ``scene.estimate_pose`` / ``scene.truth_pose`` moves its frame in 3-D
  instead once one arrives) and ``scene.topic`` (foxglove.SceneUpdate: the hulls and the
  glide-path line through the estimated position at the angle of the latest
  ``scene.glide_path``, ``glide_path.angle`` until one arrives), one of each per estimate
  (per truth while the graph has no estimate topic);
* tells clients the ROS time (simulated time with use_sim_time) with the Time capability.

Log times are receive times on the node's clock, as the recorder's. A client that
subscribes to a channel is sent the channel's last message again (so latched topics such as
the glide path, and the last scene, show at once; clients already subscribed get it twice).

A port in use is reported once (rejection kind ``server``) and tried again every
``retry_period`` seconds; the node stays up meanwhile, so it never takes a launch group
down. A message that cannot be decoded for the scene, or holds non-finite values, is
rejected (kind ``message``) and still forwarded as it is; the server copes with clients that
come and go. At shutdown one ``live_view: {json}`` line reports the messages served per
channel and the rejections.
"""

import dataclasses
import functools
import json
import sys

from geometry_msgs.msg import PoseStamped
from glider_msgs.msg import GlidePath, GliderState
from rclpy.clock import Clock, ClockType
from rclpy.serialization import deserialize_message

from glider_bag.definitions import DefinitionError, message_definition
from glider_bag.discovery import TopicDiscovery, resolve
from glider_bag.live_server import STOP_TIMEOUT, LiveServer
from glider_bag.live_view import (DEFAULTS, PARAMETERS, LiveViewConfig, LiveViewConfigError,
                                  check)
from glider_bag.scene import ESTIMATE, TRUTH, Scene, SceneInputError
from glider_ros.conversions import msg_to_glide_path, msg_to_state, time_to_ns
from glider_ros.node_tools import GliderNode, spin

NODE_NAME = 'live_view'
STATE_TYPE = 'glider_msgs/msg/GliderState'
POSE_TYPE = 'geometry_msgs/msg/PoseStamped'
GLIDE_PATH_TYPE = 'glider_msgs/msg/GlidePath'


def address_in_use(error: str) -> bool:
    """True when the server's start ``error`` is a port in use (worth trying again)."""
    return 'in use' in error.lower()


def url_host(host: str) -> str:
    """``host`` as the host of a URL: an IPv6 address in brackets (RFC 3986)."""
    return f'[{host}]' if ':' in host and not host.startswith('[') else host


class LiveViewNode(GliderNode):
    """The live view; see the module docstring."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        values = {name: self.parameters.declare(name, default, description,
                                                functools.partial(check, name))
                  for name, default, description, _ in PARAMETERS}
        try:
            self.config = LiveViewConfig.from_parameters(values)
        except LiveViewConfigError as exc:     # names that do not go together
            self.rejections.reject('parameter', f'{exc}; using the defaults of '
                                                f'{", ".join(exc.names)}')
            self.config = LiveViewConfig.from_parameters(
                {k: v for k, v in values.items() if k not in exc.names})
        cfg, ns = self.config, self.get_namespace()
        sc = cfg.scene
        self.scene = Scene(sc)
        self.live = LiveServer(resolve(sc.topic, ns), resolve(sc.transforms_topic, ns),
                               name=f'glider live view ({ns})')

        # Scene inputs: topic -> (expected type, handler, body moved or None).
        roles = {}
        for name, kind, handler, body in (
                (sc.estimate, STATE_TYPE, self.on_state, ESTIMATE),
                (sc.truth, STATE_TYPE, self.on_state, TRUTH),
                (sc.estimate_pose, POSE_TYPE, self.on_pose, ESTIMATE),
                (sc.truth_pose, POSE_TYPE, self.on_pose, TRUTH),
                (sc.glide_path, GLIDE_PATH_TYPE, self.on_glide_path, None)):
            if name:
                roles[resolve(name, ns)] = (
                    kind, functools.partial(handler, body) if body else handler, body)
        self._roles = roles
        self.handlers = {}
        self._estimated = False                 # an estimate topic is subscribed to
        self.subscriptions_by_topic = {}
        self.refused = set()                    # topics rmw would not subscribe to
        self._last_now = None                   # the clock at the last message [ns]
        self.restarts = 0                       # times the clock went back
        outputs = [self.live.scene_topic, self.live.transforms_topic]
        self.discovery = TopicDiscovery(
            self, [resolve(t, ns) for t in cfg.topics], [resolve(t, ns) for t in cfg.exclude],
            cfg.depth, self.rejections.reject, never=outputs)
        self.inputs = TopicDiscovery(self, list(roles), [], cfg.depth, self.rejections.reject,
                                     never=outputs)

        self.url = None
        self.attempts = 0
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._retry = None
        self.retrying = True                    # False after a bind error a retry cannot mend
        if not self.start_server() and self.retrying and cfg.retry_period > 0:
            self._retry = self._timer('retry_period', cfg.retry_period, self.start_server)
        self._discovery = self._timer('discovery_period', cfg.discovery_period, self.tick)
        self.tick()

    def _timer(self, name, period, callback):
        """A wall-clock timer of ``period`` [s]; one that rclpy refuses is rejected (kind
        ``parameter``) and made with the parameter's default period."""
        try:
            return self.create_timer(period, callback, clock=self._wall)
        except (ValueError, OverflowError, TypeError, RuntimeError) as exc:
            default = DEFAULTS[name]
            self.rejections.reject('parameter', f'{name}={period!r}: no timer ({exc}); '
                                                f'using the default {default!r}')
            return self.create_timer(default, callback, clock=self._wall)

    # -- server -------------------------------------------------------------------------------
    def start_server(self):
        """Start the WebSocket server; on a port in use report once and return False (tried
        again every retry_period); on another bind error (an unknown host, an address not
        on this machine) report it and return False, never to try again."""
        if self.url is not None:
            return True
        cfg = self.config
        self.attempts += 1
        error = self.live.start(cfg.host, cfg.port, cfg.message_backlog)
        if error is not None and not address_in_use(error):
            # Not a port someone else holds (an unknown host, an address not here):
            # trying again cannot help; the node stays up, serving nothing.
            self.rejections.reject('server', f'cannot listen on {cfg.host}:{cfg.port} '
                                             f'({error}); not trying again (-p host:=...)')
            if self._retry is not None:
                self._retry.cancel()
            self._retry = None
            self.retrying = False
            return False
        if error is not None:
            if self.attempts == 1:
                retry = (f'trying again every {cfg.retry_period:g} s' if cfg.retry_period > 0
                         else 'not trying again (retry_period 0)')
                self.rejections.reject(
                    'server', f'cannot listen on {cfg.host}:{cfg.port} ({error}); {retry}: '
                              'is another live view or foxglove_bridge there? (-p port:=N)')
            return False
        if self._retry is not None:
            self._retry.cancel()
            self._retry = None
        self.url = f'ws://{url_host(cfg.host)}:{self.live.port}'
        self.get_logger().info(f'serving {self.url}: open it in Foxglove (Open connection > '
                               f'Foxglove WebSocket); scene on {self.live.scene_topic}, '
                               f'{self.live.transforms_topic}')
        return True

    # -- discovery ----------------------------------------------------------------------------
    def tick(self):
        """Serve the topics that appeared, and resend last messages to new subscribers."""
        for found in self.discovery.poll():
            self._serve(found)
        for found in self.inputs.poll():
            self._use(found)
        self.live.resend()

    def _serve(self, found):
        try:
            text = message_definition(found.type_name)
        except DefinitionError as exc:
            self.rejections.reject('topic', f'{found.topic}: {exc}; not served')
            return
        self.live.add_topic(found.topic, found.type_name, text)
        self._subscribe(found)
        self.get_logger().info(f'serving {found.topic} ({found.type_name})')

    def _use(self, found):
        kind, handler, body = self._roles[found.topic]
        if found.type_name != kind:
            self.rejections.reject('topic', f'{found.topic} is a {found.type_name}, not a '
                                            f'{kind}: not used for the scene')
            return
        self.handlers[found.topic] = handler
        self._subscribe(found)
        self._estimated = self._estimated or body == ESTIMATE

    def _subscribe(self, found):
        if found.topic in self.subscriptions_by_topic or found.topic in self.refused:
            return
        try:
            self.subscriptions_by_topic[found.topic] = self.create_subscription(
                found.msg_class, found.topic, functools.partial(self.on_message, found.topic),
                found.qos, raw=True)
        except Exception as exc:             # rmw refused it (QoS, type): not served
            self.rejections.reject('topic', f'{found.topic}: cannot subscribe '
                                            f'({type(exc).__name__}: {exc})')
            self.refused.add(found.topic)                       # not tried again

    # -- messages -----------------------------------------------------------------------------
    def on_message(self, topic, data):
        """Forward the serialized message; feed the scene when the topic is one of its
        inputs (a message it cannot use is rejected, the forwarding stands)."""
        now = self.get_clock().now().nanoseconds
        if self._last_now is not None and now < self._last_now:
            # The clock went back (a new simulated run, a looped replay with --clock): the
            # poses stamped before the bodies' last are the new run's, not stale ones.
            self.restarts += 1
            self.get_logger().info(f'the clock went back from {self._last_now / 1e9:.3f} s '
                                   f'to {now / 1e9:.3f} s: the scene starts again')
            self.scene.restart()
        self._last_now = now
        self.live.forward(topic, data, now)
        handler = self.handlers.get(topic)
        if handler is not None:
            try:
                handler(data, now)
            except SceneInputError as exc:     # a pose the scene does not take
                bad = exc.rejection
                self.rejections.refuse(dataclasses.replace(
                    bad, message=f'{topic}: {bad.message}'))
            except Exception as exc:           # untrusted input: never let it stop the node
                self.rejections.reject('message', f'{topic}: {type(exc).__name__}: {exc}')
        self.live.broadcast_time(now)

    def _moved(self, body, transforms, t_ns, now):
        if transforms is None:
            return
        self.live.log_transforms(body, transforms, now)
        if body == ESTIMATE or not self._estimated:
            self.live.log_scene(self.scene.update(t_ns), now)

    def on_state(self, body, data, now):
        msg = deserialize_message(data, GliderState)
        t_ns, s, _ = msg_to_state(msg)
        self._moved(body, self.scene.move_state(body, t_ns, msg.header.frame_id, s[0], s[1],
                                                s[2]), t_ns, now)

    def on_pose(self, body, data, now):
        msg = deserialize_message(data, PoseStamped)
        p, q = msg.pose.position, msg.pose.orientation
        t_ns = time_to_ns(msg.header.stamp)
        self._moved(body, self.scene.move(body, t_ns, msg.header.frame_id, (p.x, p.y, p.z),
                                          (q.x, q.y, q.z, q.w), from_pose=True), t_ns, now)

    def on_glide_path(self, data, now):
        xi, _, _ = msg_to_glide_path(deserialize_message(data, GlidePath))
        self.scene.set_glide_path(xi)

    # -- shutdown -----------------------------------------------------------------------------
    def on_shutdown(self):
        """Report what was served, then stop the server (abandoned, with a warning, when it
        does not stop within STOP_TIMEOUT: a client that stopped reading holds it)."""
        report = {'url': self.url, 'served': dict(sorted(self.live.served.items())),
                  'subscriptions': self.live.subscriptions,
                  'rejected': dict(self.rejections.counts)}
        print('live_view: ' + json.dumps(report), flush=True)
        if not self.live.stop(STOP_TIMEOUT):
            self.get_logger().warn(
                f'the WebSocket server did not stop within {STOP_TIMEOUT:g} s (a client '
                'that does not read holds its connection): abandoned')


def main(args=None):
    """Entry point of ``ros2 run glider_bag live_view``."""
    return spin(LiveViewNode, args)


if __name__ == '__main__':
    sys.exit(main())
