"""The test client of the Foxglove WebSocket protocol (glider_bag.ws_client) against a small
scripted server: a subscription refused as an unknown channel while that channel is
advertised is sent again (foxglove-sdk 0.30.3 can refuse one that comes right after the
channel's advertise: its advertise goes out before the channel is in the client's table)."""

import asyncio
import json
import struct
import threading

import pytest

from glider_bag import ws_client
from glider_bag.ws_client import FoxgloveClient

CHANNEL = {'id': 7, 'topic': '/glider/estimate/state', 'encoding': 'cdr',
           'schemaName': 'std_msgs/msg/String', 'schema': 'string data',
           'schemaEncoding': 'ros2msg'}


class ScriptedServer:
    """Advertises :data:`CHANNEL`, refuses the first ``refusals`` subscribe ops with the
    status foxglove-sdk sends for an unknown channel id (``refuse_id``: the id it names),
    then answers a subscription with one message."""

    def __init__(self, refusals, refuse_id=CHANNEL['id']):
        self.refusals, self.refuse_id = refusals, refuse_id
        self.subscribes = []
        self.loop = asyncio.new_event_loop()
        self.ready = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        assert self.ready.wait(10)

    def _run(self):
        from websockets.asyncio.server import serve

        async def handler(ws):
            await ws.send(json.dumps({'op': 'serverInfo', 'name': 'scripted',
                                      'capabilities': []}))
            await ws.send(json.dumps({'op': 'advertise', 'channels': [CHANNEL]}))
            async for frame in ws:
                op = json.loads(frame)
                if op['op'] != 'subscribe':
                    continue
                self.subscribes.append(op['subscriptions'])
                if len(self.subscribes) <= self.refusals:
                    await ws.send(json.dumps({'op': 'status', 'level': 2,
                                              'message': f'Unknown channel ID: '
                                                         f'{self.refuse_id}'}))
                    continue
                for sub in op['subscriptions']:
                    await ws.send(struct.pack('<BIQ', 1, sub['id'], 5) + b'data')

        async def main():
            self.server = await serve(handler, '127.0.0.1', 0,
                                      subprotocols=['foxglove.sdk.v1'])
            self.port = self.server.sockets[0].getsockname()[1]
            self.ready.set()
            await self.server.serve_forever()
        try:
            self.loop.run_until_complete(main())
        except asyncio.CancelledError:
            pass
        finally:                # as asyncio.run ends: the remaining tasks, then the loop
            tasks = asyncio.all_tasks(self.loop)
            for task in tasks:
                task.cancel()
            if tasks:
                self.loop.run_until_complete(asyncio.gather(*tasks, return_exceptions=True))
            self.loop.close()

    def close(self):
        if self.thread.is_alive():
            self.loop.call_soon_threadsafe(self.server.close)
            self.thread.join(10)


@pytest.fixture
def scripted():
    servers = []

    def _start(refusals, **kwargs):
        server = ScriptedServer(refusals, **kwargs)
        servers.append(server)
        client = FoxgloveClient(f'ws://127.0.0.1:{server.port}')
        servers.append(client)
        client.wait_for(lambda: CHANNEL['topic'] in client.channels, 10, 'no advertise')
        return server, client
    yield _start
    for item in reversed(servers):
        item.close()
    # Every loop closed, none left to the garbage collector.
    loops = [item.loop if isinstance(item, ScriptedServer) else item._loop for item in servers]
    assert all(loop.is_closed() for loop in loops)
    for item in servers:
        item.close()                    # again: nothing (the client's and the server's)


def test_a_client_that_cannot_connect_closes_its_loop_and_a_closed_one_closes_again(
        monkeypatch):
    import socket
    loops = []
    new_event_loop = asyncio.new_event_loop
    monkeypatch.setattr(asyncio, 'new_event_loop',
                        lambda: loops.append(new_event_loop()) or loops[-1])
    with socket.socket() as free:
        free.bind(('127.0.0.1', 0))
        port = free.getsockname()[1]            # nothing listens there
    with pytest.raises(OSError):
        FoxgloveClient(f'ws://127.0.0.1:{port}', open_timeout=5)
    assert len(loops) == 1 and loops[0].is_closed()


def test_an_aborted_client_closes_its_loop_and_aborts_or_closes_again_without_error(
        scripted):
    """abort() drops the connection and closes the client's loop; a second abort() or a
    close() after it does nothing (a failing test's clean-up may call either)."""
    _, client = scripted(0)
    client.abort()
    assert client.closed is not None and client._loop.is_closed()
    client.abort()
    client.close()
    assert client._loop.is_closed()


@pytest.mark.parametrize('refusals', [1, 3])
def test_a_subscription_refused_as_an_unknown_advertised_channel_is_sent_again(
        scripted, refusals):
    server, client = scripted(refusals)
    client.subscribe([CHANNEL['topic']])
    client.wait_for(lambda: client.messages[CHANNEL['topic']] and client.settled, 10,
                    'no message')
    assert client.messages[CHANNEL['topic']] == [(5, b'data')]
    assert client.resubscribed == refusals and client.settled
    assert len(server.subscribes) == refusals + 1
    assert all(s == [{'id': 0, 'channelId': 7}] for s in server.subscribes)   # same id
    assert [s['message'] for s in client.statuses] == ['Unknown channel ID: 7'] * refusals


def test_resubscription_stops_after_its_limit_and_ignores_channels_not_advertised(scripted):
    server, client = scripted(refusals=100)
    client.subscribe([CHANNEL['topic']])
    limit = ws_client.RESUBSCRIBE_LIMIT
    client.wait_for(lambda: len(client.statuses) == limit + 1 and client.settled, 10,
                    'the refusals did not end')
    assert client.resubscribed == limit and len(server.subscribes) == limit + 1
    assert not client.messages[CHANNEL['topic']]

    server2, other = scripted(refusals=1, refuse_id=99)        # names no advertised channel
    other.subscribe([CHANNEL['topic']])
    other.wait_for(lambda: other.statuses, 10, 'no status')
    assert other.settled and other.resubscribed == 0 and len(server2.subscribes) == 1
