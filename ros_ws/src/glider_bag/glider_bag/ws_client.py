"""A minimal Foxglove WebSocket protocol client (ROS-free): for the live view's tests, the
live-view figure and quick checks of a server.

:class:`FoxgloveClient` speaks the protocol with the ``websockets`` library, in an asyncio
loop on a thread of its own: it offers the subprotocols ``foxglove.websocket.v1`` and
``foxglove.sdk.v1`` (the same protocol under its old and its new name; foxglove-sdk
servers accept only the new one), keeps the ``serverInfo`` and the channels of every
``advertise``, sends ``subscribe`` ops, and collects the binary frames: message data
(opcode 1: subscription id u32, log time u64 [ns], payload; little endian) per topic and
time (opcode 2). Waiting is on events: every frame notifies a condition.

A subscription the server answers with ``Unknown channel ID: N`` while N is advertised is
sent again (up to :data:`RESUBSCRIBE_LIMIT` times, waiting longer each time: 5 ms to
0.16 s). foxglove-sdk (0.30.3, and its main branch in 2026-08) queues a channel's
``advertise`` before it adds the channel to the client's table; a client that subscribes
at once can land in between (3-32 % of the immediate subscriptions in loops of new
channels on this machine; docs/live_view.md).

Decoders are built from the advertised schemas only, never from installed message classes:
:func:`ros2msg_decoder` (mcap_ros2's, from the ``ros2msg`` text, for ``cdr`` messages) and
:func:`protobuf_decoder` (google.protobuf, from the base64 FileDescriptorSet).
"""

import asyncio
import base64
import contextlib
import json
import re
import struct
import threading
from collections import Counter, defaultdict
from typing import Callable

SUBPROTOCOLS = ('foxglove.websocket.v1', 'foxglove.sdk.v1')
MESSAGE_DATA, TIME = 1, 2
#: Times a subscription refused as an unknown (but advertised) channel is sent again, the
#: first after RESUBSCRIBE_DELAY [s], each further one after twice the wait before.
RESUBSCRIBE_LIMIT = 6
RESUBSCRIBE_DELAY = 0.005
_UNKNOWN_CHANNEL = re.compile(r'Unknown channel ID: (\d+)')


def ros2msg_decoder(schema_name: str, schema_text: str) -> Callable[[bytes], object]:
    """``decode(data) -> message`` for CDR data of a ``ros2msg`` schema (mcap_ros2's
    decoder, built from the schema text alone)."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory
    schema = Schema(id=1, name=schema_name, encoding='ros2msg',
                    data=schema_text.encode('utf-8'))
    return DecoderFactory().decoder_for('cdr', schema)


def protobuf_decoder(schema_name: str, schema_b64) -> Callable[[bytes], object]:
    """``decode(data) -> message`` for a protobuf schema: a FileDescriptorSet, base64 as the
    protocol sends binary schemas."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64)).file
    pool = descriptor_pool.DescriptorPool()
    pending = list(files)
    while pending:                      # add each file after the files it imports
        added = [f for f in pending if all(_has_file(pool, d) for d in f.dependency)]
        if not added:
            raise ValueError(f'unresolved imports in the schema of {schema_name}')
        for f in added:
            pool.Add(f)
            pending.remove(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))
    return cls.FromString


def _has_file(pool, name):
    try:
        pool.FindFileByName(name)
        return True
    except KeyError:
        return False


def layout_topics(layout):
    """``{topic: {fields}}`` that the panels of an exported Foxglove layout read (plot
    paths, with their function segments such as ``.@degrees`` dropped, and 3-D topics)."""
    out = {}
    for config in layout['configById'].values():
        for series in config.get('paths', []):
            topic, field = series['value'].split('.@')[0].split('.', 1)
            out.setdefault(topic, set()).add(field)
        for topic in config.get('topics', {}):
            out.setdefault(topic, set())
    return out


def decoder(channel):
    """The decoder of an advertised channel (cdr/ros2msg or protobuf)."""
    if channel['encoding'] == 'cdr' and channel.get('schemaEncoding') == 'ros2msg':
        return ros2msg_decoder(channel['schemaName'], channel['schema'])
    if channel['encoding'] == 'protobuf':
        return protobuf_decoder(channel['schemaName'], channel['schema'])
    raise ValueError(f'no decoder for {channel["encoding"]}/{channel.get("schemaEncoding")}')


class FoxgloveClient:
    """See the module docstring. ``messages[topic]`` is a list of ``(log_time, payload)``.

    A context manager: ``with FoxgloveClient(url) as client:`` closes it on the way out."""

    def __init__(self, url, open_timeout=10.0):
        import websockets
        self.url = url
        self.server_info = None
        self.subprotocol = None
        self.channels = {}                      # topic -> advertised channel (dict)
        self.messages = defaultdict(list)
        self.times = []
        self.closed = None                      # the exception that ended the connection
        self.statuses = []                      # the server's status messages
        self.resubscribed = 0                   # subscriptions sent again (module docstring)
        self._subscriptions = {}                # subscription id -> topic
        self._channel_of = {}                   # subscription id -> channel id
        self._sending = 0                       # subscriptions sent again, not yet written
        self._retries = Counter()               # subscription id -> times sent again
        self._next_id = 0
        self._cond = threading.Condition()
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=run_and_close, args=(self._loop,), daemon=True)
        self._thread.start()
        self._reader = None

        async def connect():
            return await websockets.connect(url, subprotocols=list(SUBPROTOCOLS),
                                            open_timeout=open_timeout, max_size=None)

        try:
            self._ws = self._call(connect(), open_timeout + 5)
        except BaseException:
            self._stop()
            raise
        self.subprotocol = self._ws.subprotocol
        self._reader = asyncio.run_coroutine_threadsafe(self._read(), self._loop)

    def _call(self, coroutine, timeout):
        return asyncio.run_coroutine_threadsafe(coroutine, self._loop).result(timeout)

    async def _read(self):
        try:
            async for frame in self._ws:
                with self._cond:
                    self._handle(frame)
                    self._cond.notify_all()
        except Exception as exc:                # connection lost: note it
            with self._cond:
                self.closed = exc
                self._cond.notify_all()
            return
        with self._cond:
            self.closed = self.closed or ConnectionError('closed by the server')
            self._cond.notify_all()

    def _handle(self, frame):
        if isinstance(frame, bytes):
            if frame[0] == MESSAGE_DATA:
                sub_id, log_time = struct.unpack_from('<IQ', frame, 1)
                topic = self._subscriptions.get(sub_id)
                if topic is not None:
                    self.messages[topic].append((log_time, frame[13:]))
            elif frame[0] == TIME:
                self.times.append(struct.unpack_from('<Q', frame, 1)[0])
            return
        op = json.loads(frame)
        if op['op'] == 'status':
            self.statuses.append(op)
            match = _UNKNOWN_CHANNEL.search(str(op.get('message', '')))
            if match:
                self._resubscribe(int(match.group(1)))
        elif op['op'] == 'serverInfo':
            self.server_info = op
        elif op['op'] == 'advertise':
            for channel in op['channels']:
                self.channels[channel['topic']] = channel
        elif op['op'] == 'unadvertise':
            gone = set(op['channelIds'])
            self.channels = {t: c for t, c in self.channels.items() if c['id'] not in gone}

    def _resubscribe(self, channel_id):
        """Send again the subscriptions of an advertised ``channel_id`` the server called
        unknown (in the reader's loop; the server dropped them, so their ids are free)."""
        if not any(c['id'] == channel_id for c in self.channels.values()):
            return
        again = [{'id': sub, 'channelId': channel_id}
                 for sub, channel in self._channel_of.items()
                 if channel == channel_id and self._retries[sub] < RESUBSCRIBE_LIMIT]
        if not again:
            return
        tries = max(self._retries[item['id']] for item in again)
        for item in again:
            self._retries[item['id']] += 1
        self.resubscribed += len(again)
        self._sending += 1

        async def send():
            try:
                await asyncio.sleep(RESUBSCRIBE_DELAY * 2 ** tries)
                await self._ws.send(json.dumps({'op': 'subscribe', 'subscriptions': again}))
            finally:
                with self._cond:
                    self._sending -= 1
                    self._cond.notify_all()
        asyncio.ensure_future(send())

    @property
    def settled(self) -> bool:
        """No subscription sent again is still waiting to be written."""
        return self._sending == 0

    def wait_for(self, predicate, timeout, message=None):
        """Wait (on frames) until ``predicate()`` is truthy; return its value."""
        with self._cond:
            value = self._cond.wait_for(lambda: predicate() or self.closed, timeout)
            value = predicate()
        if not value:
            raise AssertionError((message or 'condition not met') +
                                 (f' (connection ended: {self.closed!r})' if self.closed
                                  else f' within {timeout} s'))
        return value

    def subscribe(self, topics):
        """Subscribe to the advertised channels of ``topics`` in one ``subscribe`` op."""
        subscriptions = []
        with self._cond:
            for topic in topics:
                channel = self.channels[topic]['id']
                self._subscriptions[self._next_id] = topic
                self._channel_of[self._next_id] = channel
                subscriptions.append({'id': self._next_id, 'channelId': channel})
                self._next_id += 1
        self._call(self._ws.send(json.dumps({'op': 'subscribe',
                                             'subscriptions': subscriptions})), 10)

    def decoded(self, topic):
        """``[(log_time, message)]`` of ``topic``, decoded with its advertised schema."""
        decode = decoder(self.channels[topic])
        with self._cond:
            received = list(self.messages[topic])
        return [(t, decode(data)) for t, data in received]

    def abort(self):
        """Drop the TCP connection at once, without a closing handshake, and close the
        client's loop; again (or after :meth:`close`): nothing."""
        if not self._thread.is_alive():
            return
        self._loop.call_soon_threadsafe(self._ws.transport.abort)
        self.wait_for(lambda: self.closed, 10, 'connection not dropped')
        self._stop()

    def close(self):
        """Close the connection (a closing handshake) and the client's loop; again: nothing."""
        if not self._thread.is_alive():
            return
        try:
            self._call(self._ws.close(), 10)
        except Exception:
            pass
        self._stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _stop(self):
        """Stop the loop; its thread closes it (:func:`run_and_close`)."""
        if self._reader is not None:
            self._reader.cancel()
        with contextlib.suppress(RuntimeError):         # closed already
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5)


def run_and_close(loop: asyncio.AbstractEventLoop):
    """Run ``loop`` until it is stopped, then close it, its remaining tasks cancelled and run
    to their end first (as :func:`asyncio.run` does). A loop left open is closed by the
    garbage collector, which at interpreter exit can find its self-pipe closed already
    (``ValueError: Invalid file descriptor: -1`` in ``BaseEventLoop.__del__``)."""
    try:
        loop.run_forever()
    finally:
        tasks = asyncio.all_tasks(loop)
        for task in tasks:
            task.cancel()
        if tasks:
            loop.run_until_complete(asyncio.gather(*tasks, return_exceptions=True))
        loop.run_until_complete(loop.shutdown_asyncgens())
        loop.close()
