#!/usr/bin/env python3
"""Run the benchmarks, print a table and write the results as JSON.

Run it through ``scripts/bench.sh`` (which sets up and sources the environment, then runs
``python -m bench.run`` from the repository root)::

    scripts/bench.sh            # everything at full size (about 45 min on 2 cores)
    scripts/bench.sh --quick    # reduced sizes, a few minutes
    scripts/bench.sh --smoke    # tiny sizes: checks the machinery and the JSON (seconds)
    scripts/bench.sh --only model,dr --out /tmp/r.json

The JSON (default bench/results/latest.json) has every key of KEYS at the top level (null
when a benchmark could not run here), and under ``benchmarks`` each benchmark's details,
rows and notes, plus the machine, the mode, the load average before and after, and times.
"""

import argparse
import importlib
import json
import math
import sys
import time
from pathlib import Path

from bench import benchlib

HERE = Path(__file__).resolve().parent

#: Benchmark name -> module, in the order they run (the timing ones first, the in-process
#: estimation runs, which use both cores, last).
BENCHMARKS = {
    'model': 'model_speed',
    'model3d': 'model3d_speed',
    'graph': 'graph_speed',
    'executors': 'executors',
    'memory': 'memory',
    'latency': 'latency',
    'recorder': 'recorder_throughput',
    'dr': 'dead_reckoning',
    'fast': 'fast_time_speed',
    'real': 'real_data',
    'campaign': 'campaign_speed',
    'setup': 'setup_rerun',
}
#: The keys of the results file, by benchmark.
KEYS = {
    'model': ('model_steps_per_s', 'model_rtf', 'model_vs_solve_ivp'),
    'model3d': ('model3d_steps_per_s', 'model3d_rtf', 'model3d_steps_per_s_seawing',
                'model3d_rtf_seawing', 'model3d_steps_per_s_rogue', 'model3d_rtf_rogue',
                'model3d_steps_per_s_python', 'model3d_rtf_python',
                'model3d_steps_per_s_seawing_python', 'model3d_rtf_seawing_python',
                'model3d_steps_per_s_rogue_python', 'model3d_rtf_rogue_python'),
    'graph': ('graph_rtf', 'graph_rtf_onboard_composed', 'graph_rtf_all_composed',
              'graph_rtf_recorder', 'graph_rtf_all_composed_recorder'),
    'executors': ('executor_pingpong_per_s', 'executor_graph_rtf', 'executor_vs_rclpy_rtf'),
    'memory': ('memory_rss_growth_mib_per_sim_hour', 'memory_wall_per_sim_s_drift',
               'memory_cpu_per_sim_s_drift'),
    'latency': ('latency_p50_ms', 'latency_p99_ms'),
    'recorder': ('recorder_msgs_per_s', 'recorder_lost'),
    'dr': ('dr_error_observer_m', 'dr_error_slocum_m'),
    'fast': ('fast_time_rtf', 'fast_time_rtf_sawtooth'),
    'real': ('real_speed_rms_observer_mps', 'real_speed_rms_gliderflight_steady_mps',
             'real_speed_rms_gliderflight_dynamic_mps'),
    'campaign': ('campaign_runs_per_min', 'campaign_scaling_2_workers', 'campaign_1000_wall_s'),
    'setup': ('setup_rerun_s',),
}
ALL_KEYS = tuple(k for keys in KEYS.values() for k in keys)
DEFAULT_OUT = HERE / 'results' / 'latest.json'


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='bench.sh', description=__doc__.splitlines()[0])
    size = parser.add_mutually_exclusive_group()
    size.add_argument('--quick', action='store_true', help='reduced sizes (a few minutes)')
    size.add_argument('--smoke', action='store_true',
                      help='tiny sizes: only checks that every benchmark runs')
    parser.add_argument('--only', metavar='NAMES',
                        help=f'comma-separated subset of {",".join(BENCHMARKS)}')
    parser.add_argument('--out', metavar='FILE', default=str(DEFAULT_OUT),
                        help='results file (default bench/results/latest.json)')
    args = parser.parse_args(argv)
    args.mode = 'quick' if args.quick else 'smoke' if args.smoke else 'full'
    names = list(BENCHMARKS) if not args.only else [n.strip() for n in args.only.split(',')]
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        parser.error(f'unknown benchmark(s) {", ".join(unknown)} (choose from '
                     f'{", ".join(BENCHMARKS)})')
    args.names = names
    return args


def _clean(value):
    """JSON-safe: NaN and infinities as null, numpy scalars and tuples as plain values."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, 'item') and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def table(rows):
    """The printed table: what, value, note."""
    width = max([len(r[0]) for r in rows] + [10])
    vwidth = max([len(r[1]) for r in rows] + [5])
    lines = [f'{"benchmark":<{width}}  {"value":>{vwidth}}  notes',
             f'{"-" * width}  {"-" * vwidth}  {"-" * 5}']
    lines += [f'{what:<{width}}  {value:>{vwidth}}  {note}' for what, value, note in rows]
    return '\n'.join(lines)


def write_results(path, results):
    """Write ``results`` (JSON-safe) to ``path`` atomically; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + '.tmp')
    tmp.write_text(json.dumps(_clean(results), indent=2, sort_keys=False) + '\n')
    tmp.replace(path)
    return path


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    started = time.time()
    results = {key: None for key in ALL_KEYS}
    results.update(mode=args.mode, machine=benchlib.machine_info(),
                   load_average_before=benchlib.load_average(), benchmarks={})
    rows, notes, failed = [], [], []
    for name in args.names:
        t0 = time.time()
        print(f'bench: {name} ({args.mode}) ...', flush=True)
        try:
            out = importlib.import_module(f'bench.{BENCHMARKS[name]}').run(args.mode)
        except Exception as exc:            # report it, keep going with the others
            failed.append(name)
            print(f'bench: {name} failed: {type(exc).__name__}: {exc}', file=sys.stderr,
                  flush=True)
            results['benchmarks'][name] = {'error': f'{type(exc).__name__}: {exc}'}
            continue
        for key, value in out['keys'].items():
            results[key] = value
        out['wall_s'] = time.time() - t0
        results['benchmarks'][name] = out
        rows += out['rows']
        notes += out['notes']
        print(f'bench: {name} done in {out["wall_s"]:.0f} s', flush=True)
    results['load_average_after'] = benchlib.load_average()
    results['wall_s'] = time.time() - started
    results['failed'] = failed
    path = write_results(args.out, results)
    print()
    print(table(rows))
    print()
    for note in notes:
        print(f'- {note}')
    before, after = results['load_average_before'], results['load_average_after']
    if before and after:
        print(f'- load average (1 min) {before[0]:.2f} before, {after[0]:.2f} after; '
              f'{results["machine"]["cpus"]} CPUs')
    print(f'- results: {path} ({results["wall_s"]:.0f} s in all)')
    if failed:
        print(f'bench: failed: {", ".join(failed)}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
