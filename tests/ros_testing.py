"""Helpers shared by the tests (importable: pytest puts tests/ on sys.path, pytest.ini).

Nothing here imports rclpy at import time (:class:`BackgroundSpin` imports it when one is
made). The DDS domain of a session comes from :mod:`glider_bringup.domains`.
"""

import os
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


def send_queue_filler(send, local_port: int, remote_port: int, rounds: int = 3):
    """A predicate for :func:`wait_until`: it calls ``send()`` (which sends a batch of
    messages to the client at ``remote_port``) and is true once the server socket's send
    queue holds at least half of the kernel's largest send buffer and has not moved over
    ``rounds`` batches in a row: full, as only a client that does not read leaves it (on
    loopback a reading client takes everything at once)."""
    with open('/proc/sys/net/ipv4/tcp_wmem') as wmem:
        least = int(wmem.read().split()[2]) // 2
    seen = []

    def full():
        send()
        seen.append(send_queue(local_port, remote_port) or 0)
        last = seen[-rounds - 1:]
        return len(last) == rounds + 1 and last[0] >= least and len(set(last)) == 1
    return full


def stalled_foxglove_client(port: int, topic: str, timeout: float = 30.0):
    """A raw socket to the Foxglove WebSocket server on 127.0.0.1:``port`` that makes the
    handshake, subscribes to ``topic`` once it is advertised, and then never reads (a
    frozen browser tab): a small receive buffer, so that the server's send queue fills."""
    import base64
    import json
    import re
    import socket
    sock = socket.create_connection(('127.0.0.1', port), timeout=timeout)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f'GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n'
                  f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                  f'Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.sdk.v1'
                  '\r\n\r\n').encode())
    pattern = re.compile(r'"id":(\d+)[^{}]*"topic":"%s"' % re.escape(topic))
    seen = ''
    while not (match := pattern.search(seen)):      # the advertise of the topic
        chunk = sock.recv(65536)
        assert chunk, f'the server closed the connection before advertising {topic}'
        seen += chunk.decode('latin1')
    payload = json.dumps({'op': 'subscribe', 'subscriptions': [
        {'id': 1, 'channelId': int(match.group(1))}]}).encode()
    assert len(payload) < 126
    mask = os.urandom(4)
    sock.sendall(bytes([0x81, 0x80 | len(payload)]) + mask
                 + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))
    return sock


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
