"""Benchmark: the executors the nodes can spin with, side by side.

For every kind of :data:`glider_ros.executor.EXECUTORS` (``GLIDER_EXECUTOR``): the
ping-pong of bench/nodes/pingpong.py (round trips per second of estimate/state's message
between two processes, both spinning that executor: the per-message floor) and the
lockstep graph without the recorder (simulator, observer and controller as processes, the
section IV experiment; its real-time factor, from the start of the lockstep). The kinds
run interleaved, repeat after repeat, and every figure is the median over the repeats: the
machine is shared, so the ratios to the default executor carry the claims.
"""

import tempfile
from pathlib import Path

from bench.benchlib import fly, fmt, median, spread
from bench.graph_speed import ping_pong

#: Round trips of a ping-pong, simulated seconds of a graph run, repeats.
SIZES = {'full': (5000, 600.0, 5), 'quick': (2000, 60.0, 3), 'smoke': (100, 3.0, 1)}


def kinds():
    """The executor kinds to compare, the default first."""
    from glider_ros.executor import DEFAULT_EXECUTOR, EXECUTORS
    return [DEFAULT_EXECUTOR] + [k for k in EXECUTORS if k != DEFAULT_EXECUTOR]


def run(mode):
    count, duration, repeats = SIZES[mode]
    names = kinds()
    pings = {k: [] for k in names}
    rtf = {k: [] for k in names}
    with tempfile.TemporaryDirectory(prefix='bench-executors-') as tmp:
        for r in range(repeats):
            for kind in names:
                record = ping_pong(count, kind, Path(tmp) / f'ping-{kind}-{r}')
                pings[kind].append(record['round_trips_per_s'])
                flown = fly(duration, Path(tmp) / f'graph-{kind}-{r}', executor=kind)
                rtf[kind].append(flown['finished']['real_time_factor'])
    default = names[0]
    summary = {k: {'round_trips_per_s': median(pings[k]), 'round_trips_runs': pings[k],
                   'graph_rtf': median(rtf[k]), 'graph_rtf_runs': rtf[k]} for k in names}
    base_ping = summary[default]['round_trips_per_s']
    base_rtf = summary[default]['graph_rtf']
    rows = []
    for k in names:
        s = summary[k]
        s['pingpong_vs_default'] = s['round_trips_per_s'] / base_ping
        s['graph_rtf_vs_default'] = s['graph_rtf'] / base_rtf
        lo, hi = spread(pings[k])
        rows.append((f'executor {k}: ping-pong round trips/s', fmt(s['round_trips_per_s']),
                     f'{count} round trips, runs {fmt(lo)}..{fmt(hi)}'
                     + ('' if k == default else f'; {s["pingpong_vs_default"]:.2f} x {default}')))
        lo, hi = spread(rtf[k])
        rows.append((f'executor {k}: lockstep real-time factor', fmt(s['graph_rtf']),
                     f'{duration:g} s simulated, no recorder, runs {fmt(lo)}..{fmt(hi)}'
                     + ('' if k == default else f'; {s["graph_rtf_vs_default"]:.2f} x {default}')))
    keys = {'executor_pingpong_per_s': base_ping, 'executor_graph_rtf': base_rtf}
    if 'rclpy' in summary and default != 'rclpy':
        keys['executor_vs_rclpy_rtf'] = base_rtf / summary['rclpy']['graph_rtf']
    notes = [f'executors: {", ".join(names)} interleaved, median of {repeats} repeats; the '
             f'default ({default}) is what the nodes spin with.']
    return {'keys': keys, 'rows': rows, 'details': {'kinds': summary, 'default': default},
            'notes': notes}
