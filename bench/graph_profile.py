"""What bounds the lockstep graph: a py-spy profile of every process of a layout.

Usage (from the repository root, with scripts/env.sh sourced)::

    python -m bench.graph_profile [--compose none,onboard,all] [--duration S] [--recorder]
                                  [--rate HZ] [--out FILE]

Flies the graph of the graph benchmark (bench/graph_speed.py: simulator, observer and
controller; ``--recorder`` adds the MCAP recorder) once per layout, each process started
under ``py-spy record`` (sampling its Python threads ``--rate`` times a second; py-spy
counts a thread only while it runs, not while it waits). The samples of the lockstep (the
executor's spin_once) are put into the categories of :data:`CATEGORIES`, the first that matches
a sample's stack from the top, and turned into milliseconds per simulated step; the wall
time per step minus the busiest process's is time in which the process on the critical
path waited (for DDS to carry a message to another process and wake it, or for a CPU).
Prints a table per layout and writes the figures as JSON (default
bench/results/graph_profile.json). py-spy pauses a process to sample it, which slows it a
little: the real-time factors here are below the benchmark's.

py-spy is a pinned requirement (requirements.txt); it needs ptrace (root or
``kernel.yama.ptrace_scope`` 0).
"""

import argparse
import collections
import json
import shutil
import sys
import tempfile
from pathlib import Path

from bench.benchlib import REPO, fly, launcher

EXECUTOR_FILES = ('glider_ros/executor.py', 'rclpy/executors.py', 'inspect.py', '<frozen abc>',
                  'glider_ros/node_tools.py')
#: (name, test on a sample's frames, leaf last), in order: a sample goes to the first match.
CATEGORIES = (
    ('rclpy publish (serialize, DDS write)',
     lambda fr: any('Publisher.publish' in f for f in fr)),
    # py-spy puts the time of a C call on the calling line: a Python executor's take on its
    # subscription dispatch; the EventsExecutor's (C++: wait, take, message conversion,
    # dispatch) on the line of spin() that calls its spin_once, counted as the executor's.
    ('rclpy take (DDS read, deserialize)',
     lambda fr: _function(fr[-1]) in ('_call_subscription', '_take_subscription',
                                      'take_message')),
    ('/clock time source', lambda fr: any('time_source' in f for f in fr)),
    ('observer core (numpy)', lambda fr: any('glider_estimator/core.py' in f for f in fr)),
    ('simulator core (numpy)',
     lambda fr: any('glider_sim/core.py' in f or 'glider_dynamics/model.py' in f for f in fr)),
    ('controller core (numpy)',
     lambda fr: any('glider_control/core.py' in f or 'glider_dynamics/control.py' in f
                    for f in fr)),
    ('recorder (bag writing)', lambda fr: any('glider_bag' in f for f in fr)),
    ('messages <-> arrays (conversions, message classes)',
     lambda fr: any('glider_ros/conversions.py' in f or '/msg/_' in f for f in fr)),
    ('logging', lambda fr: any('logging' in f for f in fr)),
    ('executor (wait, dispatch; with the EventsExecutor also take)',
     lambda fr: any(k in fr[-1] for k in EXECUTOR_FILES)),
)
OTHER = 'node code (the rest)'


def _function(frame):
    """The function name of a py-spy frame ``Class.function (file:line)``."""
    return frame.split(' (', 1)[0].rsplit('.', 1)[-1]


DEFAULT_OUT = REPO / 'bench' / 'results' / 'graph_profile.json'
#: Functions under glider_ros.node_tools.spin that are not its spin loop.
NOT_THE_LOOP = ('__init__', 'on_shutdown', 'drain', 'destroy_node', 'init', 'make_executor')


def _in_spin_loop(frames):
    """True for a sample of the executor's spin loop (between start-up and shutdown)."""
    at = [i for i, f in enumerate(frames)
          if _function(f) == 'spin' and 'glider_ros/node_tools.py' in f]
    return bool(at) and not any(_function(f) in NOT_THE_LOOP for f in frames[at[0] + 1:])


def categorize(raw_path):
    """``{category: samples}`` of the spin samples in a py-spy raw file, plus 'total'."""
    counts = collections.Counter()
    with open(raw_path) as stream:
        for line in stream:
            stack, _, n = line.rstrip().rpartition(' ')
            if not stack or not n.isdigit():
                continue
            frames = stack.split(';')
            if not _in_spin_loop(frames):
                continue                         # start-up, node construction, shutdown
            counts['total'] += int(n)
            for name, test in CATEGORIES:
                if test(frames):
                    counts[name] += int(n)
                    break
            else:
                counts[OTHER] += int(n)
    return counts


def profile_layout(compose, duration, rate, recorder, tmp, raw_dir=None):
    """Fly one layout under py-spy; returns its figures (ms per step). The py-spy files
    go to ``raw_dir`` (default: under ``tmp``)."""
    pyspy = shutil.which('py-spy')
    raw_dir = Path(raw_dir or tmp) / f'raw-{compose}{"-recorder" if recorder else ""}'
    raw_dir.mkdir(parents=True, exist_ok=True)

    def wrap(spec, options, env):
        name = spec.name or spec.default_name
        argv = launcher.build_command(spec, options, env=env)
        return launcher.CommandSpec(
            [pyspy, 'record', '--format', 'raw', '--rate', str(rate), '--output',
             str(raw_dir / f'{name}.txt'), '--', *argv], name=name, env=spec.env)

    out = fly(duration, Path(tmp) / compose, compose=compose, recorder=recorder, wrap=wrap,
              timeout=120.0 + 6.0 * duration)
    steps = out['finished']['steps']
    wall_ms = out['finished']['wall_s'] / steps * 1e3
    processes = {}
    for raw in sorted(raw_dir.glob('*.txt')):
        counts = categorize(raw)
        ms = {k: v / rate / steps * 1e3 for k, v in counts.items()}
        processes[raw.stem] = {'busy_ms_per_step': ms.pop('total', 0.0),
                               'categories': dict(sorted(ms.items(), key=lambda kv: -kv[1]))}
    busiest = max((p['busy_ms_per_step'] for p in processes.values()), default=0.0)
    return {'compose': compose, 'recorder': recorder, 'rtf': out['finished']['real_time_factor'],
            'steps': steps, 'wall_ms_per_step': wall_ms, 'processes': processes,
            'waiting_ms_per_step': wall_ms - busiest, 'rate_hz': rate}


def report(result):
    lines = [f"layout {result['compose']}{' + recorder' if result['recorder'] else ''}: "
             f"real-time factor {result['rtf']:.1f} under py-spy, "
             f"{result['wall_ms_per_step']:.2f} ms wall per step"]
    for name, p in result['processes'].items():
        lines.append(f"  {name}: busy {p['busy_ms_per_step']:.2f} ms/step")
        for cat, ms in p['categories'].items():
            share = 100.0 * ms / p['busy_ms_per_step'] if p['busy_ms_per_step'] else 0.0
            lines.append(f'    {ms:6.3f} ms  {share:4.0f} %  {cat}')
    lines.append(f"  wall - busiest process: {result['waiting_ms_per_step']:.2f} ms/step "
                 '(the critical path waiting: DDS between processes, other processes, CPUs)')
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m bench.graph_profile',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--compose', default='none,onboard,all',
                        help='comma-separated layouts (none, onboard, all)')
    parser.add_argument('--duration', type=float, default=120.0,
                        help='simulated seconds per run (default 120)')
    parser.add_argument('--rate', type=int, default=250, help='samples per second')
    parser.add_argument('--recorder', action='store_true', help='add the recorder')
    parser.add_argument('--out', default=str(DEFAULT_OUT), help='results JSON')
    parser.add_argument('--raw-dir', metavar='DIR',
                        help="keep py-spy's raw (collapsed) stacks in DIR/raw-<layout>/")
    args = parser.parse_args(argv)
    if shutil.which('py-spy') is None:
        parser.error('py-spy not found: it is in requirements.txt (./scripts/setup.sh)')
    results = []
    with tempfile.TemporaryDirectory(prefix='bench-profile-') as tmp:
        for compose in args.compose.split(','):
            result = profile_layout(compose.strip(), args.duration, args.rate,
                                    args.recorder, tmp, args.raw_dir)
            results.append(result)
            print('\n'.join(report(result)), flush=True)
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({'duration_s': args.duration, 'layouts': results}, indent=2)
                    + '\n')
    print(f'- results: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
