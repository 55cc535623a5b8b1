"""The live view's Foxglove WebSocket server (ROS-free): channels, last messages, time.

:class:`LiveServer` owns a foxglove-sdk context with its channels: one per served ROS topic
(``cdr`` messages with a ``ros2msg`` schema, the serialized bytes logged as they are) and
the scene channels (foxglove.FrameTransforms, foxglove.SceneUpdate). It keeps the last
message of every channel (of the transforms channel: the last per body) and sends
it again when a client subscribes, so that latched topics and the last scene show at once;
the server's subscribe callbacks (on its own threads) only note the channel, and
:meth:`resend` (called from the owner's thread) logs. A channel is resent at most once per
call, however many subscriptions came since, and only the last messages logged before the
latest of them (one logged after it reached the subscribers live). foxglove-sdk 0.30.3
cannot send to one client (``Channel.log``'s ``sink_id`` names a sink, and the server is
one sink for all its clients), so the clients subscribed before get a resent message
too. It counts what it logged per channel and tells clients the time (the Time
capability).

:meth:`stop` never blocks for longer than its ``timeout``: the SDK's ``stop()`` waits for
every client's connection to close, which never happens while a client that stopped
reading (a frozen browser tab, a laptop asleep) has its TCP window full; it is then left
to a daemon thread and abandoned.
"""

import collections
import itertools
import threading
from typing import Dict, Optional

import foxglove
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.websocket import Capability


#: Longest wait [s wall] of :meth:`LiveServer.stop` for foxglove-sdk's ``stop()``.
STOP_TIMEOUT = 2.0


class _Listener:
    """Server callbacks (on the server's threads): note, per channel subscribed to, the
    sequence number of the last message logged before its latest subscription."""

    def __init__(self, sequence):
        self._sequence = sequence               # () -> the last sequence number logged
        self._lock = threading.Lock()
        self.subscribed: Dict[str, int] = {}
        self.subscriptions = 0

    def on_subscribe(self, client, channel):
        with self._lock:
            self.subscriptions += 1
            self.subscribed[channel.topic] = self._sequence()

    def take(self) -> Dict[str, int]:
        """The subscribed channels noted since the last call, and forget them."""
        with self._lock:
            taken, self.subscribed = self.subscribed, {}
        return taken

    def on_unsubscribe(self, client, channel):
        return None


class LiveServer:
    """See the module docstring.

    Parameters
    ----------
    scene_topic, transforms_topic : str
        Channel names of the SceneUpdate and FrameTransforms messages.
    name : str
        Server name shown to clients.
    """

    def __init__(self, scene_topic: str, transforms_topic: str, name: str = 'live view'):
        self.name = name
        self.context = foxglove.Context()
        self.scene_topic, self.transforms_topic = scene_topic, transforms_topic
        self._scene = SceneUpdateChannel(scene_topic, context=self.context)
        self._transforms = FrameTransformsChannel(transforms_topic, context=self.context)
        self.channels: Dict[str, foxglove.Channel] = {}
        self.served = collections.Counter()          # channel topic -> messages logged
        self._last = {}                  # channel topic -> {key: (log, msg, time, sequence)}
        self._counter = itertools.count(1)
        self._sequence = 0                           # of the last message logged
        self._listener = _Listener(lambda: self._sequence)
        self._time_sent = None
        self.server = None

    @property
    def subscriptions(self) -> int:
        """Subscriptions clients made so far."""
        return self._listener.subscriptions

    @property
    def pending(self) -> int:
        """Channels subscribed to whose last messages are not sent again yet."""
        return len(self._listener.subscribed)

    @property
    def port(self) -> Optional[int]:
        return None if self.server is None else self.server.port

    def start(self, host: str, port: int, backlog: int) -> Optional[str]:
        """Start listening on ``host``:``port`` (0: any free port); return None, or the
        reason it failed (e.g. the port is in use)."""
        if self.server is not None:
            return None
        try:
            self.server = foxglove.start_server(
                name=self.name, host=host, port=port, capabilities=[Capability.Time],
                server_listener=self._listener, context=self.context,
                message_backlog_size=backlog)
        except (RuntimeError, OSError, ValueError) as exc:
            return str(exc)
        return None

    def stop(self, timeout: float = STOP_TIMEOUT) -> bool:
        """Stop the server, waiting at most ``timeout`` [s wall]; True when it stopped (or
        was not running), False when it was abandoned still stopping (a client that does
        not read keeps its connection, and the SDK's stop, from ending)."""
        server, self.server = self.server, None
        if server is None:
            return True
        stopping = threading.Thread(target=server.stop, name='live view server stop',
                                    daemon=True)
        stopping.start()
        stopping.join(timeout)
        return not stopping.is_alive()

    def add_topic(self, topic: str, type_name: str, definition: str) -> None:
        """Serve ROS topic ``topic`` of ``type_name`` (its ros2msg ``definition``)."""
        schema = foxglove.Schema(name=type_name, encoding='ros2msg',
                                 data=definition.encode('utf-8'))
        self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding='cdr',
                                                context=self.context)

    def _log(self, topic, log, message, log_time, key=None):
        sequence = next(self._counter)
        # Numbered before it is logged: a subscription noted from now on has it resent
        # (perhaps twice), one noted before gets it live and no resend.
        self._sequence = sequence
        log(message, log_time=log_time)
        self.served[topic] += 1
        entry = (log, message, log_time, sequence)
        if key is None:
            self._last[topic] = {None: entry}
        else:
            self._last.setdefault(topic, {})[key] = entry

    def forward(self, topic: str, data: bytes, log_time: int) -> bool:
        """Log the serialized message of a served topic; False if it is not served."""
        channel = self.channels.get(topic)
        if channel is None:
            return False
        self._log(topic, channel.log, data, log_time)
        return True

    def log_transforms(self, body: str, transforms, log_time: int) -> None:
        """Log a FrameTransforms message (the last one per ``body`` is kept)."""
        self._log(self.transforms_topic, self._transforms.log, transforms, log_time, body)

    def log_scene(self, update, log_time: int) -> None:
        """Log a SceneUpdate message."""
        self._log(self.scene_topic, self._scene.log, update, log_time)

    def broadcast_time(self, t_ns: int) -> None:
        """Tell the clients the time [ns] (when it changed)."""
        if self.server is not None and t_ns != self._time_sent:
            self._time_sent = t_ns
            self.server.broadcast_time(t_ns)

    def resend(self) -> int:
        """Log once the last message(s) of each channel subscribed to since the last call,
        but those logged after its latest subscription; return how many."""
        sent = 0
        for topic, seen in self._listener.take().items():
            for log, message, log_time, sequence in list(self._last.get(topic, {}).values()):
                if sequence <= seen:
                    log(message, log_time=log_time)
                    sent += 1
        return sent
