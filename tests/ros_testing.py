"""Helpers shared by the tests (importable: pytest puts tests/ on sys.path, pytest.ini).

Nothing here imports rclpy at import time (:class:`BackgroundSpin` imports it when one is
made). The DDS domain of a session comes from :mod:`glider_bringup.domains`.
"""

import os
import signal
import threading
import time
from pathlib import Path

from glider_bringup.domains import (  # noqa: F401  (the tests use them from here)
    CLEARED_ROS_VARS, DOMAIN_ENV, MAX_DOMAIN_ID, MIN_DOMAIN_ID, choose_domain_id,
    domain_from_seed, domain_port_free, isolated_ros_env, next_domain, other_domain)

REPO_ROOT = Path(__file__).resolve().parent.parent
SCRIPTS_DIR = REPO_ROOT / 'scripts'
TEST_NODES_DIR = Path(__file__).resolve().parent / 'nodes'
#: The launcher's console entry point (``ros2 run glider_bringup launch``).
LAUNCHER = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bringup' / 'lib' / 'glider_bringup' \
    / 'launch'


def wait_until(predicate, timeout: float, interval: float = 0.05, message: str = None):
    """Poll ``predicate`` until it returns a truthy value; return it.

    Raises AssertionError with ``message`` (or a default) after ``timeout`` seconds.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise AssertionError(message or f'condition not met within {timeout} s')
        time.sleep(interval)


def terminal_sigint():
    """A child's ``preexec_fn``: SIGINT as in a terminal. A suite started in the background
    by a non-interactive shell (``.ci/run &``) has SIGINT ignored; its children inherit
    that, and Python and :func:`glider_ros.signals.signals_as_interrupt` keep an ignored
    SIGINT, so a test's Ctrl-C would not reach them (fresh runs 114-117: a campaign ran to
    its end)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def pid_alive(pid: int) -> bool:
    """True if a process with this pid exists (and is not a zombie)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f'/proc/{pid}/stat') as stat:
            return stat.read().split(') ', 1)[1][0] != 'Z'
    except (OSError, IndexError):
        return True


class BackgroundSpin:
    """Spins ``node`` with a SingleThreadedExecutor of its own (on the node's context) in a
    daemon thread until :meth:`stop`: for a test's listener nodes."""

    def __init__(self, node):
        from rclpy.executors import SingleThreadedExecutor
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop.is_set():
            self._executor.spin_once(timeout_sec=0.05)

    def stop(self):
        self._stop.set()
        self._thread.join(5)
        self._executor.shutdown()


def wait_for_node(probe, fqn, details=lambda: '', timeout=30):
    """Wait until node ``fqn`` (e.g. /glider/simulator) is in the graph that probe sees."""
    namespace, _, name = fqn.rpartition('/')

    def seen():
        return (name, namespace or '/') in probe.get_node_names_and_namespaces()

    try:
        wait_until(seen, timeout)
    except AssertionError:
        raise AssertionError(f'{fqn} did not appear in the graph within {timeout} s; saw '
                             f'{probe.get_node_names_and_namespaces()}\n{details()}') from None


def get_parameter(probe, fqn, name, timeout=10.0):
    """rcl_interfaces/ParameterValue of parameter ``name`` of the running node ``fqn``."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor
    client = probe.create_client(GetParameters, f'{fqn}/get_parameters')
    executor = SingleThreadedExecutor(context=probe.context)
    executor.add_node(probe)
    try:
        assert client.wait_for_service(timeout_sec=timeout), f'no {fqn}/get_parameters'
        future = client.call_async(GetParameters.Request(names=[name]))
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        assert future.done(), f'{fqn}/get_parameters did not answer within {timeout} s'
        return future.result().values[0]
    finally:
        executor.remove_node(probe)
        executor.shutdown()
        probe.destroy_client(client)


#: The session's graph sawtooth: the shipped plan with fewer, shallower yos (about 600 s
#: simulated instead of 1300 s; every leg still has over 60 s of steady glide).
SAWTOOTH_PLAN = {'yos': 2, 'bottom_depth': 20.0}


def send_queue_filler(send, local_port: int, remote_port: int, rounds: int = 5):
    """A predicate for :func:`wait_until`: it calls ``send()`` (which sends a batch of
    messages to the client at ``remote_port``) and is true once the server socket's send
    queue holds data and has not moved over ``rounds`` batches in a row although each sent
    more: full, as only a client that does not read leaves it (on loopback the bytes of a
    reading client are taken at once, and a queue with room grows with each batch)."""
    seen = []

    def full():
        send()
        seen.append(send_queue(local_port, remote_port) or 0)
        last = seen[-rounds - 1:]
        return len(last) == rounds + 1 and last[0] > 0 and len(set(last)) == 1
    return full


class _Frames:
    """Server-to-client WebSocket frames (unmasked, unfragmented) read from a socket."""

    def __init__(self, sock, data=b''):
        self.sock, self.buf = sock, data

    def _need(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            assert chunk, 'the server closed the connection'
            self.buf += chunk

    def next(self):
        """``(opcode, payload)`` of the next frame."""
        import struct
        self._need(2)
        n, at = self.buf[1] & 0x7f, 2
        if n == 126:
            self._need(4)
            n, at = struct.unpack('>H', self.buf[2:4])[0], 4
        elif n == 127:
            self._need(10)
            n, at = struct.unpack('>Q', self.buf[2:10])[0], 10
        self._need(at + n)
        opcode, payload = self.buf[0] & 0x0f, self.buf[at:at + n]
        self.buf = self.buf[at + n:]
        return opcode, payload


def stalled_foxglove_client(port: int, topic: str, send, timeout: float = 30.0):
    """A raw socket to the Foxglove WebSocket server on 127.0.0.1:``port`` that makes the
    handshake, subscribes to ``topic`` once it is advertised, reads until a message of it
    arrives (``send()`` sends a batch; a subscription the server refused as an unknown
    channel, as foxglove-sdk does when the subscribe comes right after the advertise, is
    sent again) and then never reads (a frozen browser tab): a small receive buffer, so
    that the server's send queue fills."""
    import base64
    import json
    import socket
    sock = socket.create_connection(('127.0.0.1', port), timeout=timeout)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f'GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n'
                  f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                  f'Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.sdk.v1'
                  '\r\n\r\n').encode())
    head = b''
    while b'\r\n\r\n' not in head:
        chunk = sock.recv(65536)
        assert chunk, 'the server closed the connection in the handshake'
        head += chunk
    head, rest = head.split(b'\r\n\r\n', 1)
    assert b' 101 ' in head.split(b'\r\n', 1)[0], head
    frames = _Frames(sock, rest)
    channel = None
    while channel is None:                              # the advertise of the topic
        opcode, payload = frames.next()
        if opcode == 1:
            op = json.loads(payload)
            if op.get('op') == 'advertise':
                channel = next((c['id'] for c in op['channels'] if c['topic'] == topic), None)

    def subscribe():
        payload = json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': 1, 'channelId': channel}]}).encode()
        assert len(payload) < 126
        mask = os.urandom(4)
        sock.sendall(bytes([0x81, 0x80 | len(payload)]) + mask
                     + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))
    # The subscription takes effect some time after it is sent: batches go out until the
    # first message arrives (the reads time out between them; the deadline is the bound).
    subscribe()
    deadline = time.monotonic() + timeout
    sock.settimeout(0.2)
    while True:
        assert time.monotonic() < deadline, f'no message of {topic} after subscribing'
        send()
        try:
            while True:
                opcode, payload = frames.next()
                if opcode == 2 and payload[:5] == b'\x01\x01\x00\x00\x00':  # sub 1's data
                    sock.settimeout(timeout)
                    return sock
                if opcode == 1 and 'Unknown channel ID' in str(
                        json.loads(payload).get('message', '')):
                    subscribe()
        except socket.timeout:
            continue


def send_queue(local_port: int, remote_port: int):
    """Bytes in the send queue of the IPv4 TCP socket ``local_port`` -> ``remote_port``
    (``tx_queue`` of /proc/net/tcp), or None when there is none."""
    with open('/proc/net/tcp') as table:
        for line in table.read().splitlines()[1:]:
            fields = line.split()
            local, remote = (int(a.split(':')[1], 16) for a in fields[1:3])
            if (local, remote) == (local_port, remote_port):
                return int(fields[4].split(':')[0], 16)
    return None
