"""Not in the suite (run it by path): stop the graph again and again at early random points
until a node does not stop, then take its stacks.

    STRESS_N=1400 STRESS_SEED=9 ./scripts/test.sh tests/stress_stop.py

Each run starts the lockstep graph of tests/test_shutdown.py (simulator, observer,
controller, monitor, recorder), waits for the k-th estimate (k in 1..15: the stops right
after start-up, while discovery is busiest), sends SIGINT or SIGTERM to every node at once
and waits up to 20 s for all to exit. A node still running then gets
``gdb -batch -ex 'thread apply all bt'`` (when gdb is installed) and SIGUSR1 (its Python
stacks, from glider_ros.node_tools.spin), both saved in STRESS_OUT (default: the test's
tmp_path), and the loop ends there. One line per run goes to STRESS_OUT/stress.log; the
test fails if a node hung or a run had a problem (check_run of tests/test_shutdown.py).
docs/shutdown.md has what this found.
"""
import os
import random
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

from test_shutdown import GRAPH, Probe, check_run, signal_graph_at

N = int(os.environ.get('STRESS_N', '200'))
SEED = int(os.environ.get('STRESS_SEED', '1'))
#: How long [s] every node gets to exit after the signal.
EXIT_WAIT = 20.0


def _stacks(group, name, out, label):
    pid = group.processes[name].pid
    if shutil.which('gdb'):
        with open(out / f'{label}_{name}.gdb', 'w') as f:
            subprocess.run(['gdb', '-p', str(pid), '-batch', '-ex', 'info threads',
                            '-ex', 'thread apply all bt'], stdout=f,
                           stderr=subprocess.STDOUT, timeout=120)
    os.kill(pid, signal.SIGUSR1)


@pytest.mark.timeout(0)
def test_the_graph_stops_every_time(launch, ros_node, wait_until, tmp_path):
    out = Path(os.environ.get('STRESS_OUT', str(tmp_path)))
    out.mkdir(parents=True, exist_ok=True)
    probe = Probe(ros_node())
    rng = random.Random(SEED)
    problems = {}
    with open(out / 'stress.log', 'a') as log:
        try:
            for i in range(N):
                k = rng.randint(1, 15)
                signum = rng.choice([signal.SIGINT, signal.SIGTERM])
                group = signal_graph_at(launch, probe, tmp_path / f'run{i}', 'estimate', k,
                                        signum, wait_until)
                for name in GRAPH:
                    try:
                        group.wait_for_exit(name, timeout=EXIT_WAIT)
                    except TimeoutError:
                        pass
                hung = [n for n in GRAPH if group.processes[n].returncode is None]
                label = f'run{i}_k{k}_{signum.name}'
                if hung:
                    for name in hung:
                        _stacks(group, name, out, label)
                    # The stacks are written by the node itself: wait for the dump's end.
                    wait_until(lambda: all('File "' in group.output(n) for n in hung), 30)
                    for name in hung:
                        (out / f'{label}_{name}.log').write_text(group.output(name))
                    problems[label] = f'still running after {EXIT_WAIT:g} s: {hung}'
                else:
                    found = check_run({n: (group.processes[n].returncode, group.output(n))
                                       for n in GRAPH})
                    if found:
                        problems[label] = found
                print(f'{label}: {problems.get(label, "ok")}', file=log, flush=True)
                group.stop()
                if hung:
                    break
        finally:
            probe.stop()
    assert not problems, problems
