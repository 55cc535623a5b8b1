"""Benchmark 4: throughput of the MCAP recorder (glider_bag's ``recorder``).

A load generator (bench/nodes/flood.py) and the recorder run as two processes on a DDS
domain of their own; the recorder with its shipped config (recorder.yaml: zstd chunks of
1 MiB, subscriptions of depth 10000, QoS adapted to the publishers') except that it
records ``flood_*`` and uses the system clock. The generator publishes the demo's largest
message (estimate/state: GliderState with its covariance, 1084 bytes of CDR, the data
topics' QoS) at a doubling ladder of rates, PHASE seconds each, one topic per rate, with a
pause between phases. After the last phase the recorder is stopped with SIGINT; it takes
what is still queued, closes the bag and reports per topic the messages received and
written.

A rate is *sustained with zero loss* when every message published is in the bag and the
recorder keeps pace: the delay from publication (header stamp) to the recorder's receive
time (the bag's log time) stays below MAX_DELAY_MS at the 99th percentile and does not grow
over the phase by more than MAX_GROWTH_MS (median of the last fifth minus the first fifth),
i.e. no backlog builds up that the subscription queue would hide for a while.

``recorder_msgs_per_s``: the highest rate of the ladder sustained (with every lower one) in
the median repeat; ``recorder_lost``: the messages lost at twice that rate (the next rung);
``recorder_lost_at_5000``: lost at 5000 msg/s. Bytes per simulated hour of the demo topics
come from the graph benchmark's runs with the recorder.
"""

import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench.benchlib import REPO, config, fmt, has_package, json_line, launcher, ros_env

LADDERS = {'full': ([1250, 2500, 5000, 10000, 20000, 40000], 10.0, 3),
           'quick': ([2500, 5000, 10000, 20000], 2.0, 1),
           'smoke': ([500, 1000], 0.5, 1)}
MAX_MESSAGES = 100000
PAUSE = 1.0
MAX_DELAY_MS = 200.0
MAX_GROWTH_MS = 50.0
FLOOD = REPO / 'bench' / 'nodes' / 'flood.py'


def bag_delays(paths):
    """Per topic: the delays [ms] from header stamp to log time, in log order."""
    from mcap.reader import make_reader
    delays = {}
    for path in paths:
        with open(path, 'rb') as stream:
            for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
                delays.setdefault(channel.topic, []).append(
                    (message.log_time - message.publish_time) / 1e6)
    return {topic: np.array(values) for topic, values in delays.items()}


def one_ladder(rates, seconds, out_dir, executor=None):
    out_dir.mkdir(parents=True, exist_ok=True)
    topics = [f'flood_{k}' for k in range(len(rates))]
    specs = [
        launcher.NodeSpec('glider_bag', 'recorder', [
            '--ros-args', '--params-file', config('glider_bag', 'recorder.yaml'),
            '-p', 'use_sim_time:=false', '-p', 'topics:=[flood_*]',
            '-p', f'ready.wait_for:=[{", ".join(topics)}]', '-p', f'output_dir:={out_dir}',
            '-p', 'file_name:=flood.mcap'],
            env={'GLIDER_EXECUTOR': executor} if executor else None),
        launcher.CommandSpec([sys.executable, str(FLOOD), '--rates',
                              ','.join(str(r) for r in rates), '--seconds', str(seconds),
                              '--max-messages', str(MAX_MESSAGES), '--pause', str(PAUSE),
                              '--ros-args', '-r', '__ns:=/bench'], name='flood'),
    ]
    group = launcher.LaunchGroup(specs, ns='/bench', env=ros_env(), log_dir=out_dir / 'logs',
                                 stop_timeout=20.0, echo=lambda line: None)
    budget = 60.0 + sum(min(seconds, MAX_MESSAGES / r) + PAUSE for r in rates) * 3
    try:
        group.start()
        code = group.wait_for_exit('flood', timeout=budget)
    finally:
        group.stop()
    flood = json_line(group.output('flood'), 'flood')
    recorded = json_line(group.output('recorder'), 'recorded')
    if code != 0 or not flood or 'phases' not in flood or not recorded:
        raise RuntimeError(f'recorder benchmark failed: flood {code}: '
                           f'{group.output("flood")[-1500:]} recorder: '
                           f'{group.output("recorder")[-1500:]}')
    delays = bag_delays(recorded['files'])
    phases = []
    for phase in flood['phases']:
        topic = phase['topic']
        counts = recorded['topics'].get(topic, {'received': 0, 'written': 0})
        d = delays.get(topic, np.array([]))
        fifth = max(1, len(d) // 5)
        growth = float(np.median(d[-fifth:]) - np.median(d[:fifth])) if len(d) else math.nan
        p99 = float(np.percentile(d, 99)) if len(d) else math.nan
        lost = phase['count'] - counts['written']
        phases.append(dict(phase, received=counts['received'], written=counts['written'],
                           lost=lost, delay_p50_ms=float(np.median(d)) if len(d) else math.nan,
                           delay_p99_ms=p99, delay_max_ms=float(d.max()) if len(d) else math.nan,
                           delay_growth_ms=growth,
                           sustained=bool(lost == 0 and p99 <= MAX_DELAY_MS
                                          and growth <= MAX_GROWTH_MS)))
    return {'phases': phases, 'bytes': recorded['bytes'], 'messages': recorded['messages']}


def highest_sustained(phases):
    best = None
    for k, phase in enumerate(phases):
        if not phase['sustained']:
            break
        best = k
    return best


def run(mode):
    if not has_package('glider_bag'):
        return {'keys': {'recorder_msgs_per_s': None, 'recorder_lost': None},
                'rows': [('recorder: highest sustained rate', 'n/a',
                          'glider_bag is not built here: the benchmark plugs in when it is')],
                'details': {'skipped': 'glider_bag not built'},
                'notes': ['recorder: skipped (no glider_bag package in this workspace).']}
    rates, seconds, repeats = LADDERS[mode]
    ladders = []
    with tempfile.TemporaryDirectory(prefix='bench-recorder-') as tmp:
        for r in range(repeats):
            ladders.append(one_ladder(rates, seconds, Path(tmp) / f'ladder-{r}'))
        baseline = one_ladder(rates, seconds, Path(tmp) / 'ladder-rclpy', executor='rclpy') \
            if mode == 'full' else None
    best = [highest_sustained(ladder['phases']) for ladder in ladders]
    # The median repeat by its highest sustained rung (-1: none).
    order = sorted(range(repeats), key=lambda i: -1 if best[i] is None else best[i])
    chosen = order[(repeats - 1) // 2]
    k = best[chosen]
    phases = ladders[chosen]['phases']
    keys = {'recorder_msgs_per_s': None if k is None else phases[k]['achieved_rate'],
            'recorder_lost': None, 'recorder_lost_fraction_at_2x': None}
    if k is not None and k + 1 < len(phases):
        nxt = phases[k + 1]
        keys['recorder_lost'] = nxt['lost']
        keys['recorder_lost_fraction_at_2x'] = nxt['lost'] / nxt['count']
    at_5000 = [p for p in phases if p['rate'] == 5000]
    keys['recorder_lost_at_5000'] = at_5000[0]['lost'] if at_5000 else None
    rows = []
    if k is None:
        rows.append(('recorder: highest sustained rate', 'none',
                     f'{phases[0]["rate"]:g} msg/s already loses or lags'))
    else:
        p = phases[k]
        rows.append(('recorder: highest sustained rate, zero loss',
                     f'{fmt(keys["recorder_msgs_per_s"])} msg/s',
                     f'{p["count"]} msgs of 1084 B, delay p99 {p["delay_p99_ms"]:.1f} ms; '
                     'target >= 5000'))
        if keys['recorder_lost'] is not None:
            n = phases[k + 1]
            rows.append(('recorder: loss at 2x that rate', f'{n["lost"]} msgs',
                         f'{100 * n["lost"] / n["count"]:.1f} % of {n["count"]} at '
                         f'{fmt(n["achieved_rate"])} msg/s achieved (target {n["rate"]:g}); '
                         f'delay p99 {n["delay_p99_ms"]:.0f} ms'))
        else:
            rows.append(('recorder: loss at 2x that rate', 'n/a',
                         'the ladder ends there: no 2x rung measured'))
    if keys['recorder_lost_at_5000'] is not None:
        rows.append(('recorder: loss at 5000 msg/s', f'{keys["recorder_lost_at_5000"]} msgs',
                     'target 0'))
    if baseline is not None:
        kb = highest_sustained(baseline['phases'])
        rate = None if kb is None else baseline['phases'][kb]['achieved_rate']
        rows.append(('recorder: same, on rclpy\'s executor', 'none' if rate is None
                     else f'{fmt(rate)} msg/s', 'GLIDER_EXECUTOR=rclpy, one ladder'))
    details = {'ladders': ladders, 'rclpy_executor_ladder': baseline,
               'chosen_repeat': chosen, 'phase_seconds': seconds,
               'max_delay_ms': MAX_DELAY_MS, 'max_growth_ms': MAX_GROWTH_MS}
    notes = [f'recorder: doubling ladder {rates[0]}..{rates[-1]} msg/s, {seconds:g} s per rate '
             f'(at most {MAX_MESSAGES} messages), {repeats} repeat(s) (the median repeat is '
             'reported); sustained = no loss, delay p99 <= '
             f'{MAX_DELAY_MS:g} ms, growth <= {MAX_GROWTH_MS:g} ms.']
    return {'keys': keys, 'rows': rows, 'details': details, 'notes': notes}
