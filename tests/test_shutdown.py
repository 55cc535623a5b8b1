"""Shutdown that cannot crash: glider_ros.node_tools.spin handles SIGINT and SIGTERM itself
(rclpy's handlers are not installed), ends the spin between two callbacks, lets the nodes
finish their outputs, destroys them and shuts the context down.

The acceptance test sends SIGINT (then, in its own test, SIGTERM) to the running graph
(simulator, observer, controller, monitor, recorder as processes) at seeded random points
(20 with GLIDER_STOP_POINTS=20, the acceptance run; the suite runs the first 2 of the same
series, one of each kind): each point is the k-th estimate seen by an outside subscriber,
or the k-th message of a flood of 1 kB messages that the recorder records. Every node must exit 0,
with no traceback in any log, and the monitor and the recorder must have written their
outputs.
"""

import json
import os
import random
import signal
import sys
import time

import pytest

from glider_bringup import demo
import ros_testing
from ros_testing import BackgroundSpin

PROBE = ros_testing.TEST_NODES_DIR / 'spin_probe.py'
FLOOD = ros_testing.REPO_ROOT / 'bench' / 'nodes' / 'flood.py'
GRAPH = ('simulator', 'observer', 'controller', 'monitor', 'recorder')
#: What must never appear in a node's log.
CRASH_MARKERS = ('Traceback', 'Fatal Python error', 'Segmentation fault', 'Error occurred at',
                 'RCLError', 'context is invalid')
SEED = 11
#: Stop points per signal: 20 for the acceptance run (GLIDER_STOP_POINTS=20, about 3.5 min
#: per signal on 2 shared cores); the suite runs the first few of the same seeded series.
POINTS = int(os.environ.get('GLIDER_STOP_POINTS', '2'))
#: Rate [msg/s] and length [s] of the flood of the flood points.
FLOOD_RATE, FLOOD_SECONDS = 2000.0, 4.0


def points(signum, n=POINTS, seed=SEED):
    """The seeded stop points: ``(kind, k)`` with kind ``estimate`` (the k-th estimate) or
    ``flood`` (the k-th flood message, while the lockstep runs too)."""
    rng = random.Random(f'{seed}-{signal.Signals(signum).name}')
    out = []
    for i in range(n):
        if i % 4 == 1:
            out.append(('flood', rng.randint(1, int(FLOOD_RATE * FLOOD_SECONDS * 0.8))))
        else:
            out.append(('estimate', rng.randint(1, 60)))
    return out


def test_points_are_seeded_and_cover_floods():
    first = points(signal.SIGINT)
    assert first == points(signal.SIGINT) and first != points(signal.SIGTERM)
    assert sum(kind == 'flood' for kind, _ in points(signal.SIGINT, 20)) == 5
    assert points(signal.SIGINT, 3) == points(signal.SIGINT, 20)[:3]


# -- the shared entry point on its own ---------------------------------------------------------
def _probe(launch, *args):
    from glider_bringup.launcher import CommandSpec
    return launch(CommandSpec([sys.executable, str(PROBE), *args], name='probe'))


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_ends_two_composed_nodes_cleanly(launch, wait_until, signum):
    group = _probe(launch)
    wait_until(lambda: 'up' in group.output('probe').split(), 30,
               message=f'the probe did not come up: {group.output("probe")[-1000:]}')
    group.processes['probe'].popen.send_signal(signum)
    assert group.wait_for_exit('probe', timeout=30) == 0
    out = group.output('probe')
    lines = [line for line in out.splitlines() if line.startswith('shutdown ')]
    # Both outputs finished (on_shutdown published on a live context), the last built first.
    assert [line.split()[1] for line in lines] == ['probe_b', 'probe_a'], out
    assert not any(marker in out for marker in CRASH_MARKERS), out


def test_a_node_that_does_not_stop_writes_its_stacks_before_it_is_killed(launch, wait_until):
    """A node stuck in a callback ignores SIGINT and SIGTERM (the stop is only noted); the
    launcher's last step before SIGKILL is SIGUSR1, on which spin's faulthandler writes
    where every thread is: the stuck call is named in the node's log."""
    from glider_bringup.launcher import CommandSpec
    group = launch(CommandSpec([sys.executable, str(PROBE), 'hang'], name='probe'),
                   stop_timeout=1.0)
    wait_until(lambda: 'stuck' in group.output('probe').split(), 30,
               message=f'the probe did not get stuck: {group.output("probe")[-1000:]}')
    assert not group.stop()
    out = group.output('probe')
    assert group.processes['probe'].returncode == -signal.SIGKILL, out
    assert 'Current thread' in out and 'in stuck_in_a_callback' in out, out


def test_a_bad_executor_choice_is_one_line_and_exit_2(launch):
    from glider_bringup.launcher import CommandSpec
    group = launch(CommandSpec([sys.executable, str(PROBE)], name='probe',
                               env={'GLIDER_EXECUTOR': 'fancy'}))
    assert group.wait_for_exit('probe', timeout=30) == 2
    out = group.output('probe').strip()
    assert len(out.splitlines()) == 1 and 'GLIDER_EXECUTOR must be one of' in out, out


def test_end_run_sets_the_exit_code_and_still_finishes(launch):
    group = _probe(launch, 'end')
    assert group.wait_for_exit('probe', timeout=30) == 5
    out = group.output('probe')
    assert 'shutdown probe_a 5' in out and 'shutdown probe_b' in out
    assert not any(marker in out for marker in CRASH_MARKERS), out


def test_a_draining_node_takes_what_was_delivered_before_the_stop(
        launch, ros_node, wait_until):
    """A burst that has reached the node (acknowledged) but is still queued when SIGINT
    comes is handled, not dropped (the monitor's and the recorder's case at the end of a
    run: rclpy's own handler ended the spin with such messages still queued)."""
    import rclpy
    from std_msgs.msg import Int32
    group = _probe(launch, 'drain')
    node = ros_node()
    pub = node.create_publisher(Int32, '/probe/in', 10000)
    wait_until(lambda: 'up' in group.output('probe').split() and
               pub.get_subscription_count() > 0, 30, message=group.output('probe')[-1000:])
    n = 250                              # 5 s of work for the probe: most of it queued
    for i in range(n):
        pub.publish(Int32(data=i))
    assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
    group.processes['probe'].popen.send_signal(signal.SIGINT)
    assert group.wait_for_exit('probe', timeout=60) == 0
    out = group.output('probe')
    assert f'handled {n}' in next(x for x in out.splitlines() if 'shutdown probe_b' in x)


# -- the graph ---------------------------------------------------------------------------------
class Probe:
    """Counts the estimates seen from outside the graph."""

    def __init__(self, node):
        from glider_msgs.msg import GliderState

        from glider_ros.qos import DATA_QOS
        self.estimates = 0
        node.create_subscription(GliderState, '/glider/estimate/state', self._on_estimate,
                                 DATA_QOS)
        self._spin = BackgroundSpin(node)

    def _on_estimate(self, msg):
        self.estimates += 1

    def reset(self):
        self.estimates = 0

    def stop(self):
        self._spin.stop()


def signal_graph_at(launch, probe, out, kind, k, signum, wait_until):
    """Start the graph (and a flood for a flood point) and send ``signum`` to every node at
    the point; returns the running LaunchGroup."""
    from glider_bringup.launcher import CommandSpec
    specs = demo.specs(out, 600.0, 'estimate', bag=True)
    assert tuple(s.executable for s in specs) == GRAPH
    if kind == 'flood':
        # It starts once the recorder records its topic, and says when the k-th is out.
        specs.append(CommandSpec([sys.executable, str(FLOOD), '--rates', f'{FLOOD_RATE:g}',
                                  '--seconds', f'{FLOOD_SECONDS:g}', '--pause', '0',
                                  '--mark', str(k), '--ros-args', '-r', '__ns:=/glider'],
                                 name='flood'))
    probe.reset()
    group = launch(*specs, ns='/glider', sim_time=True)
    if kind == 'flood':
        def counted():
            return f'flood: sent {k}' in group.output('flood')
    else:
        def counted():
            return probe.estimates >= k

    def reached():
        dead = [n for n in GRAPH if group.processes[n].returncode is not None]
        assert not dead, {n: group.output(n)[-2000:] for n in dead}
        return counted()
    wait_until(reached, 120, interval=0.002, message=f'{kind} {k} not reached')
    for name in GRAPH:
        proc = group.processes[name]
        proc.stop_requested = proc.exit_reported = True
        proc.signal_group(signum)
    return group


def stop_graph_at(launch, probe, out, kind, k, signum, wait_until):
    """:func:`signal_graph_at`, then wait for every node to exit; returns
    ``{node: (exit code, log)}``."""
    group = signal_graph_at(launch, probe, out, kind, k, signum, wait_until)
    result = {}
    for name in GRAPH:
        result[name] = (group.wait_for_exit(name, timeout=60), group.output(name))
    return result


def check_run(result):
    """The problems of one stopped run (empty when it ended well)."""
    problems = []
    for name, (code, log) in result.items():
        if code != 0:
            problems.append(f'{name} exited {code}')
        found = [m for m in CRASH_MARKERS if m in log]
        if found:
            problems.append(f'{name} log has {found}: {log[-1500:]}')
    monitor = result['monitor'][1]
    if 'summary: {' not in monitor:
        problems.append('the monitor wrote no summary')
    recorder = result['recorder'][1]
    records = [line for line in recorder.splitlines() if line.startswith('recorded: {')]
    if not records:
        problems.append('the recorder made no report')
    elif 'ERROR' in recorder:
        problems.append(f'the recorder reported an error: {recorder[-1500:]}')
    else:
        report = json.loads(records[-1][len('recorded: '):])
        lost = {t: c for t, c in report['topics'].items() if c['received'] != c['written']}
        if lost:
            problems.append(f'the recorder lost {lost}')
    return problems


@pytest.mark.timeout(900)
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_the_graph_stops_cleanly_at_random_points(launch, ros_node, wait_until, tmp_path,
                                                  signum):
    probe = Probe(ros_node())
    failures = {}
    start = time.monotonic()
    try:
        for i, (kind, k) in enumerate(points(signum)):
            out = tmp_path / f'run{i}'
            problems = check_run(stop_graph_at(launch, probe, out, kind, k, signum,
                                               wait_until))
            if problems:
                failures[f'run {i} ({kind} {k})'] = problems
    finally:
        probe.stop()
    print(f'{POINTS} stops by {signal.Signals(signum).name} in {time.monotonic() - start:.0f} s')
    assert not failures, failures
