"""Shared pytest fixtures: an isolated DDS domain per test session, processes started via
the launcher API (glider_bringup.launcher), and in-process rclpy contexts.

Fixtures
    repo_root        Path of the repository root.
    ros_domain_id    int, this session's ROS_DOMAIN_ID (see ros_testing.choose_domain_id).
    ros_env          dict: os.environ for child processes (session domain, localhost
                     discovery). Copy it and change ROS_DOMAIN_ID to reach another domain.
    ros_workspace    checks the built workspace is sourced (scripts/env.sh); fails the test
                     with the fix otherwise. Used by the ROS fixtures below.
    launch           factory: launch(*specs, **LaunchGroup kwargs) -> started LaunchGroup,
                     children's output in tmp_path, stopped at teardown.
    rclpy_context    factory: rclpy_context(domain_id=None) -> initialised rclpy Context
                     (no signal handlers), shut down at teardown.
    ros_node         factory: ros_node(name=None, domain_id=None) -> rclpy Node in its own
                     context, destroyed at teardown.
    wait_until       ros_testing.wait_until(predicate, timeout, interval, message).
    sawtooth_flight  the demo's sawtooth with SAWTOOTH_PLAN (2 yos to 20 m) flown once by
                     the real graph (no bag): SawtoothFlight(code, logs, out, plan). Shared
                     by test_mission.py (limits, GPS fix) and test_fast_time.py (fast time
                     equals it bit for bit).

The session domain is exported to os.environ at configure time, so everything the tests
start (and rclpy in this process) uses it. Set GLIDER_TEST_DOMAIN_ID to force a domain.
"""

import collections
import itertools
import os

import pytest

try:
    import ros_testing
except ModuleNotFoundError as exc:      # glider_bringup (the DDS domain helpers) not found
    raise pytest.UsageError(f'{exc}: the workspace is not sourced; run ./scripts/test.sh, or '
                            'source scripts/env.sh before pytest') from None

_SESSION = {}


def pytest_configure(config):
    domain_id = ros_testing.choose_domain_id(os.getpid())
    _SESSION['domain_id'] = domain_id
    for name in ros_testing.CLEARED_ROS_VARS:
        os.environ.pop(name, None)
    os.environ.update(ros_testing.isolated_ros_env(domain_id))     # (its own DDS profiles)


def pytest_report_header(config):
    return (f"ROS_DOMAIN_ID={_SESSION.get('domain_id')} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}")


@pytest.fixture(scope='session')
def repo_root():
    return ros_testing.REPO_ROOT


@pytest.fixture(scope='session')
def ros_domain_id():
    return _SESSION['domain_id']


@pytest.fixture
def ros_env(ros_domain_id):
    return ros_testing.isolated_ros_env(ros_domain_id)


@pytest.fixture(scope='session')
def ros_workspace(repo_root):
    """Fail with the fix when the workspace is not built and sourced."""
    install = repo_root / 'ros_ws' / 'install'
    if not (install / 'setup.bash').is_file():
        pytest.fail('workspace not built: run ./scripts/test.sh (or ./scripts/setup.sh)',
                    pytrace=False)
    prefixes = os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
    if str(install / 'glider_msgs') not in prefixes:
        pytest.fail('workspace not sourced: run ./scripts/test.sh, or source scripts/env.sh '
                    'before pytest', pytrace=False)
    return install


@pytest.fixture
def wait_until():
    return ros_testing.wait_until


@pytest.fixture
def launch(ros_env, ros_workspace, tmp_path):
    """Start processes with the launcher API; everything is stopped at teardown."""
    from glider_bringup import launcher

    groups = []
    counter = itertools.count()

    def _launch(*specs, **kwargs):
        kwargs.setdefault('env', ros_env)
        kwargs.setdefault('log_dir', tmp_path / f'launch{next(counter)}')
        kwargs.setdefault('stop_timeout', 10.0)
        group = launcher.LaunchGroup(list(specs), **kwargs)
        groups.append(group)
        return group.start()

    yield _launch
    for group in reversed(groups):
        group.stop()
        for name, proc in group.processes.items():
            # Shown by pytest only when the test fails.
            print(f'----- output of {name} ({" ".join(proc.argv)}) -----')
            print(group.output(name)[-4000:])


@pytest.fixture
def rclpy_context(ros_domain_id, ros_workspace):
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    contexts = []

    def _context(domain_id=None):
        context = Context()
        rclpy.init(context=context,
                   domain_id=ros_domain_id if domain_id is None else domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        contexts.append(context)
        return context

    yield _context
    for context in reversed(contexts):
        context.try_shutdown()


@pytest.fixture
def ros_node(rclpy_context):
    import rclpy

    nodes = []
    counter = itertools.count()

    def _node(name=None, domain_id=None):
        context = rclpy_context(domain_id)
        node = rclpy.create_node(name or f'pytest_{os.getpid()}_{next(counter)}',
                                 context=context)
        nodes.append(node)
        return node

    yield _node
    from glider_ros.node_tools import destroy_nodes
    destroy_nodes(nodes)


SawtoothFlight = collections.namedtuple('SawtoothFlight', 'code logs out plan')


@pytest.fixture(scope='session')
def sawtooth_flight(tmp_path_factory, ros_workspace, ros_domain_id):
    """The demo's sawtooth with :data:`ros_testing.SAWTOOTH_PLAN` through the real graph, once per
    session (the suite's longest graph run, read by more than one test)."""
    from glider_bringup import demo, launcher
    out = tmp_path_factory.mktemp('sawtooth')
    plan = out / 'plan.yaml'
    plan.write_text(''.join(f'{k}: {v}\n' for k, v in ros_testing.SAWTOOTH_PLAN.items()))
    specs = demo.specs(out, 3000.0, 'estimate', mission='sawtooth', bag=False)
    next(s for s in specs if s.executable == 'mission').args.extend(
        ['-p', f'plan_file:={plan}'])
    group = launcher.LaunchGroup(specs, env=ros_testing.isolated_ros_env(ros_domain_id),
                                 stop_timeout=10.0, log_dir=out / 'logs', ns='/glider',
                                 sim_time=True).start()
    try:
        code = group.wait_for_exit('mission', timeout=900)
    finally:
        group.stop()                      # the monitor writes the rest on SIGINT
    return SawtoothFlight(code, {n: group.output(n) for n in group.processes}, out, plan)
