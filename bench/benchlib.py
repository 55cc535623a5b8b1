"""Shared pieces of the benchmarks: statistics, machine facts, the ROS environment of a run,
and launching the node graph (bench/README.md describes the benchmarks; run them with
``python -m bench.run`` from the repository root, as scripts/bench.sh does).

Every benchmark module has ``run(mode) -> dict`` with ``mode`` one of ``full``, ``quick``
and ``smoke`` (tiny sizes: only checks that the machinery works) and returns::

    {'keys': {name: number, ...},        # the keys of bench/results/latest.json
     'rows': [(what, value, note), ...],  # lines of the printed table
     'details': {...},                    # everything else worth keeping (JSON)
     'notes': [str, ...]}                 # how it was measured
"""

import json
import math
import os
import platform
import re
import subprocess
import threading
import time
from pathlib import Path

from glider_bringup import launcher
from glider_bringup.demo import config
from glider_bringup.domains import choose_domain_id, isolated_ros_env
from glider_bringup.layout import GraphNode, node_specs as layout_specs, process_of
from glider_ros.param_files import node_parameters  # noqa: F401  (for the benchmarks)

REPO = Path(__file__).resolve().parent.parent

MODES = ('full', 'quick', 'smoke')


# -- statistics ------------------------------------------------------------------------------
def median(values):
    """Median of a non-empty sequence (NaN when empty)."""
    values = sorted(float(v) for v in values)
    n = len(values)
    if n == 0:
        return math.nan
    mid = n // 2
    return values[mid] if n % 2 else 0.5 * (values[mid - 1] + values[mid])


def spread(values):
    """``(min, max)`` of a sequence, for the table's notes."""
    values = [float(v) for v in values]
    return (min(values), max(values)) if values else (math.nan, math.nan)


def fmt(value, digits=3):
    """A number for the table: ``digits`` significant digits, thousands kept whole."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return str(value)
    value = float(value)
    if abs(value) >= 10 ** (digits - 1):
        return f'{value:,.0f}'
    return f'{value:.{digits}g}'


# -- machine ---------------------------------------------------------------------------------
def load_average():
    try:
        return list(os.getloadavg())
    except OSError:
        return None


def machine_info():
    """Facts about this machine and checkout, recorded with the results."""
    cpu = platform.processor()
    try:
        with open('/proc/cpuinfo') as stream:
            names = re.findall(r'^model name\s*:\s*(.*)$', stream.read(), re.MULTILINE)
            cpu = names[0] if names else cpu
    except OSError:
        pass

    def git(*args):
        try:
            return subprocess.run(['git', *args], cwd=REPO, capture_output=True, text=True,
                                  timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ''

    return {
        'cpus': os.cpu_count(), 'cpu': cpu, 'python': platform.python_version(),
        'platform': platform.platform(), 'commit': git('rev-parse', 'HEAD'),
        'dirty': bool(git('status', '--porcelain', '--untracked-files=no')),
        'date': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
    }


# -- the ROS environment of a benchmark -----------------------------------------------------
def ros_env(extra=None):
    """Environment for the benchmark's processes: a DDS domain of its own (the tests' way of
    picking a free one), localhost discovery only, unbuffered output."""
    env = isolated_ros_env(choose_domain_id(os.getpid()))
    if extra:
        env.update(extra)
    return env


def has_package(package):
    """True when ``package`` is built in the workspace (e.g. glider_bag for the recorder)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        get_package_share_directory(package)
        return True
    except Exception:       # PackageNotFoundError, or no ament index at all
        return False


class CpuMonitor:
    """Samples the CPU time (user + system) of the launched processes every ``period`` s, and
    marks the moment the simulator's log says the lockstep started."""

    def __init__(self, group, start_marker='graph ready', period=0.05, sim_process='simulator'):
        self.group = group
        self.sim_process = sim_process
        self.marker = start_marker
        self.period = period
        self.cpu = {}
        self.at_start = None
        self._tick = os.sysconf('SC_CLK_TCK')
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=2)

    def _sample(self):
        for name, proc in self.group.processes.items():
            try:
                with open(f'/proc/{proc.pid}/stat') as stream:
                    fields = stream.read().rsplit(')', 1)[1].split()
                self.cpu[name] = (int(fields[11]) + int(fields[12])) / self._tick
            except (OSError, IndexError, ValueError):
                pass

    def _run(self):
        while not self._stop.is_set():
            self._sample()
            if self.at_start is None and self.sim_process in self.group.processes:
                try:
                    if self.marker in self.group.output(self.sim_process):
                        self.at_start = dict(self.cpu)
                except (OSError, ValueError):
                    pass
            self._stop.wait(self.period)

    def used_since_start(self):
        """CPU seconds per process from the lockstep start to the last sample."""
        start = self.at_start or {}
        return {name: cpu - start.get(name, 0.0) for name, cpu in self.cpu.items()}


def json_line(text, prefix):
    """The JSON object of the last line ``<prefix>: {...}`` in ``text`` (None if none)."""
    found = None
    for line in text.splitlines():
        if line.startswith(prefix + ': {'):
            found = line[len(prefix) + 2:]
    return json.loads(found) if found else None


def graph(duration, out_dir, *, recorder=False, pacing='lockstep', realtime_factor=1.0,
          executor=None, sim_overrides=None, feedback='estimate', controller_overrides=None,
          monitor=False):
    """The benchmark graph: simulator, observer and controller with their shipped configs
    (the demo's), the recorder of glider_bag when ``recorder`` and the monitor (writing
    trajectory.csv into ``out_dir``) when ``monitor``. A list of
    :class:`glider_bringup.layout.GraphNode`, the simulator first."""
    ready = ['estimate/state'] if feedback == 'estimate' else ['truth/state']
    if recorder:
        ready.append('recorder/ready')
    if monitor and 'truth/state' not in ready:
        ready.append('truth/state')
    env = {'GLIDER_EXECUTOR': executor} if executor else None
    sim = {'duration': repr(float(duration)), 'lockstep.feedback': feedback,
           'lockstep.ready_topics': f'[{", ".join(ready)}]', 'pacing': pacing,
           'realtime_factor': repr(float(realtime_factor))}
    sim.update(sim_overrides or {})
    nodes = [
        GraphNode('simulator', [config('glider_sim', 'simulator.yaml')], sim, env),
        GraphNode('observer', [config('glider_estimator', 'observer.yaml')], {
            'lockstep.wait_for_commands': 'true' if feedback == 'estimate' else 'false'}, env),
        GraphNode('controller', [config('glider_control', 'controller.yaml')],
                  dict({'feedback': feedback}, **(controller_overrides or {})), env),
    ]
    if recorder:
        nodes.append(GraphNode('recorder', [config('glider_bag', 'recorder.yaml')], {
            'output_dir': str(out_dir), 'file_name': 'bench.mcap'}, env))
    if monitor:
        nodes.append(GraphNode('monitor', [], {'out_dir': str(out_dir)}, env))
    return nodes


def node_specs(duration, out_dir, *, compose='none', **kwargs):
    """The launcher specs of :func:`graph`, laid out in processes as ``compose`` says
    (none, onboard or all: :func:`glider_bringup.layout.node_specs`)."""
    return layout_specs(graph(duration, out_dir, **kwargs), compose)


#: The line each node logs once it is built (its subscriptions exist).
UP_MARKERS = {'observer': 'observing ', 'controller': 'LQR for ', 'recorder': 'recording into'}


def _wait_for_lines(group, markers, timeout):
    deadline = time.monotonic() + timeout
    while True:
        missing = [n for n, ms in markers.items()
                   if not all(m in group.output(n) for m in ms)]
        if not missing:
            return
        dead = [n for n in missing if group.processes[n].returncode is not None]
        if dead or time.monotonic() > deadline:
            raise RuntimeError(f'{", ".join(missing)} did not come up: '
                               + ' | '.join(group.output(n)[-500:] for n in missing))
        time.sleep(0.05)


def fly(duration, out_dir, timeout=None, compose='none', wrap=None, **kwargs):
    """Fly the graph of :func:`node_specs` once; returns a dict with the simulator's
    ``finished`` record, the recorder's ``recorded`` record (or None), the CPU seconds per
    process during the lockstep, and the exit codes. Raises RuntimeError when the simulator
    does not finish.

    The processes without the simulator are started first, and the simulator's once they
    are built, so that a simulator in realtime pacing (which does not wait for its peers)
    starts with them up. ``compose``: none, onboard or all (one process, started at once).
    ``wrap(spec, options, env)``: a spec to run instead of each (e.g. under a profiler).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plain = node_specs(duration, out_dir, compose=compose, **kwargs)
    names = [n.name for n in graph(duration, out_dir, **kwargs)]
    sim_name = process_of(plain, 'simulator')
    common = dict(ns='/glider', sim_time=True, env=ros_env(), log_dir=out_dir / 'logs',
                  stop_timeout=10.0, echo=lambda line: None)
    specs = plain
    if wrap is not None:
        options = launcher.LaunchOptions(ns='/glider', sim_time=True)
        specs = [wrap(spec, options, common['env']) for spec in plain]
    sim_spec = [s for s in specs if (s.name or s.default_name) == sim_name]
    peer_specs = [s for s in specs if (s.name or s.default_name) != sim_name]
    peers = launcher.LaunchGroup(peer_specs, **common) if peer_specs else None
    sim = launcher.LaunchGroup(sim_spec, **common)
    groups = [g for g in (sim, peers) if g is not None]
    markers = {}
    for node in names:
        process = process_of(plain, node)
        if node in UP_MARKERS and process != sim_name:
            markers.setdefault(process, []).append(UP_MARKERS[node])
    timeout = timeout or 60.0 + 2.0 * duration
    try:
        if peers is not None:
            peers.start()
            _wait_for_lines(peers, markers, timeout=120.0)
        sim.start()
        with CpuMonitor(_Both(*groups), sim_process=sim_name) as cpu:
            code = sim.wait_for_exit(sim_name, timeout=timeout)
            time.sleep(0.1)
        cpu_used = cpu.used_since_start()
    finally:
        for group in groups:
            group.stop()
    finished = json_line(sim.output(sim_name), 'finished')
    if code != 0 or finished is None:
        tail = sim.output(sim_name)[-2000:]
        raise RuntimeError(f'the simulator did not finish (exit {code}): {tail}')
    rec_name = process_of(plain, 'recorder')
    recorded = None
    if rec_name is not None:
        both = _Both(*groups)
        recorded = json_line(both.output(rec_name), 'recorded')
    return {'finished': finished, 'recorded': recorded, 'cpu_s': cpu_used,
            'clean': all(g.stopped_cleanly for g in groups), 'compose': compose,
            'processes': [s.name or s.default_name for s in specs],
            'logs': str(out_dir / 'logs')}


class _Both:
    """The processes and outputs of two launch groups, for :class:`CpuMonitor`."""

    def __init__(self, *groups):
        self.groups = groups

    @property
    def processes(self):
        out = {}
        for group in self.groups:
            out.update(group.processes)
        return out

    def output(self, name):
        for group in self.groups:
            if name in group.processes:
                return group.output(name)
        raise KeyError(name)
