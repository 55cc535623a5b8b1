"""Benchmark: bounded memory and flat speed over a long lockstep run.

The lockstep graph of benchlib.node_specs (simulator, observer, controller, the MCAP
recorder and the monitor as processes; the section IV experiment, then the commanded 30 deg
dive held) flies ``SIZES[mode]`` simulated seconds. Every ``SAMPLE_PERIOD`` wall seconds
this process reads each node's resident set size (VmRSS of /proc/<pid>/status) and the
simulated time (the last /clock it received, best effort, so it never slows the lockstep).

Reported, after the first ``WARMUP`` of the run (imports, discovery, the transient):

* ``memory_rss_growth_mib_per_sim_hour``: the largest, over the nodes, least-squares slope
  of RSS against simulated time [MiB per simulated hour] (goal <= 5);
* ``memory_wall_per_sim_s_drift``: wall seconds per simulated second in the last fifth of
  the run over the same in the first fifth after the warm-up, minus 1 (goal: within
  +-0.10, i.e. flat);
* ``memory_cpu_per_sim_s_drift``: the same for each node's CPU time (user + system), the
  largest in size over the nodes: on a shared machine the wall time also follows the others' load,
  the CPU time per simulated second follows only the nodes' own work.

The monitor streams its trajectory.csv (flushed every 1000 rows), so it is in the graph:
it was the node that grew by 96 MiB per simulated hour while it kept every row.
"""

import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from bench.benchlib import launcher, node_specs, ros_env

#: Simulated seconds per mode.
SIZES = {'full': 7200.0, 'quick': 1200.0, 'smoke': 120.0}
SAMPLE_PERIOD = 0.2
#: Fraction of the run left out of the fits.
WARMUP = 0.1
MIB = 1024.0 * 1024.0


def cpu_seconds(pid):
    """User + system CPU time of ``pid`` [s] (None once it is gone)."""
    try:
        with open(f'/proc/{pid}/stat') as stream:
            fields = stream.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return None


def rss_bytes(pid):
    """Resident set size of ``pid`` [bytes] (None once it is gone)."""
    try:
        with open(f'/proc/{pid}/status') as stream:
            for line in stream:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


class ClockProbe:
    """The last /clock seen [s], from a best-effort subscription spun in a thread."""

    def __init__(self, env):
        import rclpy
        from rclpy.context import Context
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        self.t = 0.0
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('memory_bench_clock', context=self.context)
        self.node.create_subscription(
            Clock, '/clock', self._on_clock,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        from rclpy.executors import SingleThreadedExecutor
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_clock(self, msg):
        self.t = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _spin(self):
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self._stop.set()
        self._thread.join(5)
        from glider_ros.node_tools import destroy_nodes
        self.executor.shutdown()
        destroy_nodes([self.node])
        self.context.try_shutdown()


def fly_and_sample(duration, out_dir):
    """Fly the graph once; returns (samples, finished record): samples are rows of
    (wall [s], simulated time [s], {node: rss bytes}, {node: CPU seconds})."""
    from bench.benchlib import json_line
    out_dir = Path(out_dir)
    env = ros_env()
    specs = node_specs(duration, out_dir, recorder=True, monitor=True)
    group = launcher.LaunchGroup(specs, ns='/glider', sim_time=True, env=env,
                                 log_dir=out_dir / 'logs', stop_timeout=20.0,
                                 echo=lambda line: None)
    probe = ClockProbe(env)
    samples = []
    try:
        group.start()
        sim = group.processes['simulator']
        t0 = time.monotonic()
        while sim.returncode is None:
            if time.monotonic() - t0 > 120.0 + 2.0 * duration:
                raise RuntimeError('the simulator did not finish')
            rss = {name: rss_bytes(p.pid) for name, p in group.processes.items()}
            cpu = {name: cpu_seconds(p.pid) for name, p in group.processes.items()}
            samples.append((time.monotonic() - t0, probe.t, rss, cpu))
            time.sleep(SAMPLE_PERIOD)
        code = sim.returncode
    finally:
        group.stop()
        probe.close()
    finished = json_line(group.output('simulator'), 'finished')
    if code != 0 or finished is None:
        raise RuntimeError(f'the simulator did not finish (exit {code}): '
                           f'{group.output("simulator")[-1500:]}')
    return samples, finished


def analyse(samples, duration):
    """The growth slopes per node [MiB / simulated h] and the wall-per-sim drift."""
    wall = np.array([s[0] for s in samples])
    sim = np.array([s[1] for s in samples])
    use = (sim >= WARMUP * duration) & (sim < duration)
    slopes = {}
    for name in samples[0][2]:
        rss = np.array([np.nan if s[2].get(name) is None else s[2][name] for s in samples])
        ok = use & np.isfinite(rss)
        if ok.sum() < 4:
            continue
        slope = np.polyfit(sim[ok] / 3600.0, rss[ok] / MIB, 1)[0]
        slopes[name] = {'mib_per_sim_hour': float(slope),
                        'rss_start_mib': float(rss[ok][0] / MIB),
                        'rss_end_mib': float(rss[ok][-1] / MIB)}
    start = WARMUP * duration
    span = (duration - start) / 5.0

    def wall_per_sim(lo, hi):
        m = (sim >= lo) & (sim <= hi)
        if m.sum() < 2 or sim[m][-1] <= sim[m][0]:
            return float('nan')
        return float((wall[m][-1] - wall[m][0]) / (sim[m][-1] - sim[m][0]))
    first = wall_per_sim(start, start + span)
    last = wall_per_sim(duration - span, duration)
    # CPU per simulated second of each node, first and last fifth: a slowdown of the nodes
    # themselves shows here; a busier machine shows in the wall time only.
    cpu = {}
    for name in samples[0][3]:
        c = np.array([np.nan if s[3].get(name) is None else s[3][name] for s in samples])

        def per_sim(lo, hi):
            m = (sim >= lo) & (sim <= hi) & np.isfinite(c)
            if m.sum() < 2 or sim[m][-1] <= sim[m][0]:
                return float('nan')
            return float((c[m][-1] - c[m][0]) / (sim[m][-1] - sim[m][0]))
        a, b = per_sim(start, start + span), per_sim(duration - span, duration)
        cpu[name] = {'first_ms_per_sim_s': a * 1e3, 'last_ms_per_sim_s': b * 1e3,
                     'drift': b / a - 1.0 if a > 0 else float('nan')}
    return slopes, {'first_fifth_wall_per_sim_s': first, 'last_fifth_wall_per_sim_s': last,
                    'drift': last / first - 1.0, 'cpu': cpu}


def run(mode):
    duration = SIZES[mode]
    with tempfile.TemporaryDirectory(prefix='bench-memory-') as tmp:
        samples, finished = fly_and_sample(duration, tmp)
    slopes, speed = analyse(samples, duration)
    worst = max(slopes, key=lambda n: slopes[n]['mib_per_sim_hour'])
    growth = slopes[worst]['mib_per_sim_hour']
    cpu_drift = max((v['drift'] for v in speed['cpu'].values()), key=abs)
    keys = {'memory_rss_growth_mib_per_sim_hour': growth,
            'memory_wall_per_sim_s_drift': speed['drift'],
            'memory_cpu_per_sim_s_drift': cpu_drift}
    rows = [(f'memory: RSS growth of the {worst}', f'{growth:.2f} MiB/h',
             f'{duration / 3600:g} h simulated (simulated hours); goal <= 5; all: '
             + ', '.join(f'{n} {v["mib_per_sim_hour"]:+.2f}' for n, v in slopes.items())),
            ('memory: wall time per simulated second, drift', f'{100 * speed["drift"]:+.1f} %',
             f'last fifth {speed["last_fifth_wall_per_sim_s"] * 1e3:.1f} ms vs first fifth '
             f'{speed["first_fifth_wall_per_sim_s"] * 1e3:.1f} ms per simulated s; goal '
             'within 10 %'),
            ('memory: CPU per simulated second, drift', f'{100 * cpu_drift:+.1f} %',
             'largest in size over the nodes, last fifth vs first fifth: '
             + ', '.join(f'{n} {v["first_ms_per_sim_s"]:.1f} -> {v["last_ms_per_sim_s"]:.1f} ms'
                         for n, v in speed['cpu'].items()))]
    notes = [f'memory: one run of {duration:g} s simulated, RSS sampled every '
             f'{SAMPLE_PERIOD:g} s; the first {100 * WARMUP:g} % left out; the monitor (its '
             'CSV streamed) in the graph.']
    details = {'nodes': slopes, 'speed': speed, 'samples': len(samples),
               'real_time_factor': finished['real_time_factor'], 'duration_s': duration}
    return {'keys': keys, 'rows': rows, 'details': details, 'notes': notes}
