"""Benchmark 3: control latency of the node graph in realtime pacing.

The graph of the graph benchmark (simulator, observer, controller; no recorder, no monitor)
with the simulator on ``pacing: realtime``: it steps on a wall timer, ``REALTIME_FACTOR``
times faster than real time (a 0.1 s step every 0.1 / factor s), publishing the sensors of
each step and taking the latest command, without waiting (``realtime.wait_for_graph``: its
clock starts once the observer and controller are connected). The simulator measures, for
every sensor message, the wall time from just before its publication to the arrival (callback
entry) of the command computed from it (the observer publishes one estimate per step, from
all four sensor messages, and the command stamped t answers every sensor message published
at t: see glider_sim.core.ControlLatency), and reports the percentiles at the end of the
run. One cycle = one sensor message and its command; four per step.

The controller stays on standby (``enable_time`` beyond the run): it answers every estimate
with a command as always, but the zero command, so the plant glides open loop on its
steady 45 deg glide. Closing the loop at 10x real time makes the flight hostage to the
machine: a scheduling stall of tens of milliseconds holds a stale command for a simulated
second, and on a loaded machine the output-feedback loop can lose the vehicle (the
simulator then stops the run), which says nothing about latency. The standby controller
skips the gain product (some 25 us of a command's cost).
"""

import tempfile
from pathlib import Path

from bench.benchlib import fly, fmt, median, spread

#: Cycles per run (>= 10 000 for the reported figures) and repeats.
SIZES = {'full': (10000, 3), 'quick': (10000, 1), 'smoke': (200, 1)}
REALTIME_FACTOR = 10.0
CYCLES_PER_STEP = 4
STEP = 0.1


def run(mode):
    cycles, repeats = SIZES[mode]
    # The simulator starts its clock once the graph is ready and measures from 10 steps on.
    # 5 % more: a measurement the observer drops (late under a stall) has no answer.
    duration = (int(1.05 * cycles) // CYCLES_PER_STEP + 20) * STEP
    runs = []
    with tempfile.TemporaryDirectory(prefix='bench-latency-') as tmp:
        for r in range(repeats):
            out = fly(duration, Path(tmp) / f'run-{r}', pacing='realtime',
                      realtime_factor=REALTIME_FACTOR,
                      sim_overrides={'realtime.wait_for_graph': 'true'},
                      controller_overrides={'enable_time': repr(10.0 * duration)},
                      timeout=60.0 + 3.0 * duration / REALTIME_FACTOR)
            runs.append(out['finished'])
    lat = [r['latency_ms'] for r in runs]
    short = [x['n'] for x in lat if x['n'] < cycles]
    if short:
        raise RuntimeError(f'only {min(short)} of {cycles} cycles measured in a run (the graph '
                           'came up late: see the simulator log)')
    keys = {'latency_p50_ms': median(x['p50'] for x in lat),
            'latency_p99_ms': median(x['p99'] for x in lat)}
    achieved = median(r['real_time_factor'] for r in runs)
    details = {'realtime_factor': REALTIME_FACTOR, 'achieved_real_time_factor': achieved,
               'cycles_per_run': [x['n'] for x in lat], 'runs': lat, 'repeats': repeats,
               'p99_range_ms': spread(x['p99'] for x in lat),
               'max_ms': median(x['max'] for x in lat)}
    rows = [
        ('latency: sensor -> command p50', f'{keys["latency_p50_ms"]:.3f} ms',
         f'realtime pacing x{REALTIME_FACTOR:g} (step every {STEP / REALTIME_FACTOR * 1e3:g} ms'
         f' wall), {min(x["n"] for x in lat)}+ cycles per run'),
        ('latency: sensor -> command p99', f'{keys["latency_p99_ms"]:.3f} ms',
         f'target <= 5; max {fmt(details["max_ms"])} ms; pace kept: real-time factor '
         f'{fmt(achieved)}'),
    ]
    ranks = [x.get('by_rank', []) for x in lat]
    if all(len(r) == CYCLES_PER_STEP for r in ranks):
        by_rank = [{q: median(r[k][q] for r in ranks) for q in ('p50', 'p99')}
                   for k in range(CYCLES_PER_STEP)]
        details['by_rank'] = by_rank
        rows.append(('latency: p50 / p99 by the sensor\'s rank in its step',
                     ' '.join(f'{b["p50"]:.2f}' for b in by_rank) + ' ms',
                     'p99 ' + ' '.join(f'{b["p99"]:.2f}' for b in by_rank) + ' ms (1st..4th '
                     'sensor: the 1st also waits for the other three to be sent and fused)'))
    notes = [f'latency: median over {repeats} run(s) of the per-run percentiles; each run has '
             f'>= {cycles} cycles (sensor message -> command), realtime pacing at '
             f'{REALTIME_FACTOR:g}x real time.']
    return {'keys': keys, 'rows': rows, 'details': details, 'notes': notes}
