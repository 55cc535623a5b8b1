"""Helpers shared by the tests (importable: pytest puts tests/ on sys.path).

Nothing here imports rclpy at import time, so they work without a ROS environment
(:class:`BackgroundSpin` imports it when one is made).
"""

import os
import socket
import sys
import threading
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
SCRIPTS_DIR = REPO_ROOT / 'scripts'
TEST_NODES_DIR = Path(__file__).resolve().parent / 'nodes'
LAUNCHER = SCRIPTS_DIR / 'launch_nodes.py'

# DDS domains the tests may use. 0 (everybody's default) is left alone; the upper bound
# keeps Fast DDS's UDP ports (7400 + 250 * domain + ...) below the Linux ephemeral range.
MIN_DOMAIN_ID = 1
MAX_DOMAIN_ID = 101
DOMAIN_ENV = 'GLIDER_TEST_DOMAIN_ID'
# Settings that would let test processes discover (or be discovered by) other hosts or
# domains, or change the DDS set-up from outside; removed from the test environment.
CLEARED_ROS_VARS = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER',
                    'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')

if str(SCRIPTS_DIR) not in sys.path:
    sys.path.insert(0, str(SCRIPTS_DIR))


def domain_from_seed(seed: int) -> int:
    """Map any integer (e.g. a pid) onto MIN_DOMAIN_ID..MAX_DOMAIN_ID."""
    return MIN_DOMAIN_ID + seed % (MAX_DOMAIN_ID - MIN_DOMAIN_ID + 1)


def next_domain(domain_id: int, step: int = 1) -> int:
    """The domain ``step`` places after ``domain_id``, wrapping inside the test range."""
    return domain_from_seed(domain_id - MIN_DOMAIN_ID + step)


def other_domain(domain_id: int) -> int:
    """A domain different from ``domain_id`` and far from it (for isolation tests)."""
    return next_domain(domain_id, (MAX_DOMAIN_ID - MIN_DOMAIN_ID + 1) // 2)


def domain_port_free(domain_id: int) -> bool:
    """True if no local DDS participant seems to use ``domain_id``.

    Probes the unicast metatraffic port of participant 0 of that domain (RTPS port
    mapping: 7400 + 250 * domain + 10), which the first participant on a host binds.
    """
    port = 7400 + 250 * domain_id + 10
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(('0.0.0.0', port))
        except OSError:
            return False
    return True


def choose_domain_id(seed: int, environ=os.environ, is_free=domain_port_free) -> int:
    """Domain id for one test session.

    ``$GLIDER_TEST_DOMAIN_ID`` wins if set (must be an integer in 0..232). Otherwise start
    from the seed (the pytest process id) and take the first domain that ``is_free``, so two
    test runs on one machine use different domains.
    """
    forced = environ.get(DOMAIN_ENV)
    if forced not in (None, ''):
        try:
            value = int(forced)
        except ValueError:
            raise ValueError(f'{DOMAIN_ENV}={forced!r} is not an integer') from None
        if not 0 <= value <= 232:
            raise ValueError(f'{DOMAIN_ENV}={value} is outside 0..232')
        return value
    first = domain_from_seed(seed)
    candidate = first
    for step in range(MAX_DOMAIN_ID - MIN_DOMAIN_ID + 1):
        candidate = next_domain(first, step)
        if is_free(candidate):
            return candidate
    return first


def isolated_ros_env(domain_id: int, base=None) -> dict:
    """Environment for ROS processes of a test session: own domain, localhost discovery."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    for name in CLEARED_ROS_VARS:
        env.pop(name, None)
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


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
