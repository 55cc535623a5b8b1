"""Benchmark: Monte Carlo campaigns on Dask (``python -m glider_sim campaign``).

The campaign is the shipped ``section4_monte_carlo.yaml`` (share/glider_sim/campaigns): the
section IV experiment, 120 s of ROGUE from the 45 deg dive with the LQR for the 30 deg dive
on the observer's estimate, the true vehicle's K_L, K_D, K_M and added masses each
U(0.9, 1.1) of the file and a vertical current, every run its own noise.

* ``campaign_runs_per_min``: runs per minute of wall time with an embedded LocalCluster of
  2 worker processes (one per CPU), the cluster started and its workers warmed up (imports
  and a first flight) before the clock starts; the campaign's own overhead (the part files
  written as batches finish, the table, the summary) is inside.
* ``campaign_scaling_2_workers``: the 2-worker throughput against 1 worker, measured
  CPU-aware because the two cores are shared with other work (the wall-clock ratio says
  more about the other helpers' load than about the campaign). The throughput a
  configuration of k workers would have on k free cores is
  ``k * busy_k / cpu_per_run_k``: ``cpu_per_run`` is the CPU time of the workers and of
  the client (which writes the part files) per run, from getrusage, and ``busy`` the
  fraction of the workers' wall time spent in tasks (Dask's task stream: the gaps between
  tasks count against it). The scaling is the ratio of the two. The raw wall-clock ratio,
  the machine's free capacity during each measurement (our CPU time plus the /proc/stat
  idle time, per wall second) and the load averages are in the details; the
  configurations are interleaved (1, 2, 1, 2 in the full mode) and the medians taken.
* ``campaign_1000_wall_s``: the whole 1,000-run campaign through the command line, ``nice
  -n 10 python -m glider_sim campaign ... --workers 2`` (start-up, cluster, the runs, the
  table), wall time. Full mode only runs all 1,000; quick runs 100 and reports the figure
  scaled to 1,000 runs (``measured_runs`` says how many); smoke scales the 2-worker
  measurement (4 runs of 10 s: only the machinery). ``GLIDER_BENCH_CAMPAIGN_RUNS=1000``
  runs that many in the quick mode too (the measurements at quick size, the whole
  campaign measured).
"""

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.benchlib import fmt, median

SIZES = {'full': {'runs': 120, 'reps': 2, 'big': 1000, 'duration': None},
         'quick': {'runs': 40, 'reps': 1, 'big': 100, 'duration': None},
         'smoke': {'runs': 4, 'reps': 1, 'big': 4, 'duration': 10.0}}
SPEC_NAME = 'section4_monte_carlo.yaml'


def _spec_data(runs, duration):
    import yaml

    from glider_sim.fast_time import share_file
    path = share_file('glider_sim', SPEC_NAME, 'campaigns')
    data = yaml.safe_load(Path(path).read_text())
    data['runs'] = runs
    if duration:
        data['duration'] = duration
        data['success'] = dict(data.get('success', {}), by=duration / 2)
    return data, path


def _machine_idle():
    """Idle + iowait CPU seconds of the whole machine so far (/proc/stat)."""
    with open('/proc/stat') as stream:
        fields = stream.readline().split()[1:]
    tick = os.sysconf('SC_CLK_TCK')
    return (int(fields[3]) + int(fields[4])) / tick


def measure(workers, runs, duration, folder):
    """One timed campaign on a warmed-up LocalCluster of ``workers``; returns its figures."""
    import logging

    from distributed import Client, LocalCluster, get_task_stream

    from glider_sim.campaign.runner import LOCAL_CLUSTER_OPTIONS, run_campaign
    from glider_sim.campaign.spec import CampaignSpec
    from glider_sim.campaign.worker import process_cpu_seconds, warm_up
    data, path = _spec_data(runs, duration)
    spec = CampaignSpec.from_parameters(data, base_dir=Path(path).parent)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      silence_logs=logging.ERROR, **LOCAL_CLUSTER_OPTIONS) as cluster, \
            Client(cluster) as client:
        client.wait_for_workers(workers)
        client.run(warm_up)
        cpu0 = sum(client.run(process_cpu_seconds).values()) + process_cpu_seconds()
        idle0 = _machine_idle()
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        with get_task_stream(client) as stream:
            summary = run_campaign(spec, folder, progress=False, client=client,
                                   log=lambda m: None)
        wall = time.perf_counter() - t0
        cpu = sum(client.run(process_cpu_seconds).values()) + process_cpu_seconds() - cpu0
        idle = _machine_idle() - idle0
    busy = sum(ss['stop'] - ss['start'] for task in stream.data
               for ss in task['startstops'] if ss['action'] == 'compute')
    busy_fraction = min(1.0, busy / (workers * wall))
    cpu_per_run = cpu / runs
    return {'workers': workers, 'runs': runs, 'wall_s': wall, 'cpu_s': cpu,
            'cpu_per_run_s': cpu_per_run, 'busy_fraction': busy_fraction,
            'idle_cpu_s': idle, 'free_capacity_cores': min(float(workers), (cpu + idle) / wall),
            'load_before': load0, 'runs_per_min': 60.0 * runs / wall,
            'runs_per_min_free': 60.0 * workers * busy_fraction / cpu_per_run,
            'success_rate': summary['success']['rate']}


def big_campaign(runs, duration, folder):
    """The campaign through the command line, niced, 2 workers; its wall time [s]."""
    import yaml
    data, _ = _spec_data(runs, duration)
    Path(folder).mkdir(parents=True, exist_ok=True)
    spec = Path(folder) / 'spec.yaml'
    spec.write_text(yaml.safe_dump(data, sort_keys=False))
    out = Path(folder) / 'out'
    t0 = time.perf_counter()
    result = subprocess.run(['nice', '-n', '10', sys.executable, '-m', 'glider_sim',
                             'campaign', str(spec), '--out', str(out), '--workers', '2',
                             '--no-progress'], capture_output=True, text=True, timeout=7200)
    wall = time.perf_counter() - t0
    if result.returncode != 0:
        raise RuntimeError(f'campaign failed: {result.stderr[-500:]}')
    summary = json.loads((out / 'summary.json').read_text())
    return {'runs': runs, 'wall_s': wall, 'load_before': None,
            'success_rate': summary['success']['rate'],
            'campaign_wall_s': summary['this_invocation']['wall_s'],
            'stdout': result.stdout.strip().splitlines()}


def run(mode):
    size = SIZES[mode]
    results = {1: [], 2: []}
    with tempfile.TemporaryDirectory(prefix='bench-campaign-') as tmp:
        n = 0
        for _ in range(size['reps']):
            for workers in (1, 2):
                n += 1
                results[workers].append(measure(workers, size['runs'], size['duration'],
                                                Path(tmp) / f'm{n}'))
        load = os.getloadavg()[0]
        if mode == 'smoke':     # the machinery only: the 2-worker measurement stands in
            big = {'runs': size['runs'], 'wall_s': results[2][-1]['wall_s'],
                   'note': 'smoke: the 2-worker measurement, without the CLI start-up'}
        else:
            runs = int(os.environ.get('GLIDER_BENCH_CAMPAIGN_RUNS', size['big']))
            big = big_campaign(runs, size['duration'], Path(tmp) / 'big')
        big['load_before'] = load
    one, two = results[1], results[2]
    raw = median(a['wall_s'] for a in one) / median(b['wall_s'] for b in two)
    free = median(b['runs_per_min_free'] for b in two) / \
        median(a['runs_per_min_free'] for a in one)
    per_min = median(b['runs_per_min'] for b in two)
    wall_1000 = big['wall_s'] * 1000.0 / big['runs']
    keys = {'campaign_runs_per_min': per_min, 'campaign_scaling_2_workers': free,
            'campaign_1000_wall_s': wall_1000}
    caps = ', '.join(f'{r["free_capacity_cores"]:.2f}' for r in one + two)
    busy = ', '.join(f'{r["busy_fraction"]:.2f}' for r in one + two)
    cpr = ', '.join(f'{r["cpu_per_run_s"]:.3f}' for r in one + two)
    seconds = size['duration'] or 120.0
    rows = [
        ('campaign: section IV runs per minute (2 workers)', fmt(per_min),
         f'{size["runs"]} runs of {seconds:g} s; on 2 free cores '
         f'{fmt(median(b["runs_per_min_free"] for b in two))}/min'),
        ('campaign: 2 workers / 1 worker (CPU-aware)', f'{free:.2f}',
         f'target >= 1.7; raw wall ratio {raw:.2f}; busy {busy}; CPU s/run {cpr}; free '
         f'cores {caps} (1 worker first)'),
        ('campaign: 1000-run section IV campaign wall', f'{wall_1000:.0f} s',
         (f'measured, nice -n 10, 2 workers, load {big["load_before"]:.1f}'
          if big['runs'] == 1000 else f'scaled from {big["runs"]} runs measured')),
    ]
    loads = ', '.join(f'{r["load_before"]:.1f}' for r in one + two)
    notes = [f'campaign: LocalCluster with one thread per worker process; load average '
             f'(1 min) {loads} before the measurements; the CPU-aware scaling is the ratio of '
             'workers * busy fraction / CPU seconds per run (workers and client).']
    return {'keys': keys, 'rows': rows, 'notes': notes,
            'details': {'one_worker': one, 'two_workers': two, 'raw_wall_scaling': raw,
                        'big': big, 'measured_runs': big['runs'], 'mode': mode}}
