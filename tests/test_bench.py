"""scripts/bench.sh: the benchmark runner's table and results file, at smoke size (every
benchmark at tiny sizes; the figures themselves come from full or --quick runs).

The suite runs the in-process benchmarks and the two short launched ones at smoke size
(about 15 s). The ones that launch whole graphs (graph, executors, memory, campaign: 45 s
more at smoke size) run with ``GLIDER_BENCH_SMOKE=all``, and every time ``scripts/bench.sh``
measures them."""

import json
import math
import os
import subprocess

import pytest

from ros_testing import REPO_ROOT

#: The benchmarks the suite runs at smoke size: in process, or one short launched pair.
SUITE = ('model', 'model3d', 'latency', 'recorder', 'dr', 'fast', 'real')
ALL = os.environ.get('GLIDER_BENCH_SMOKE') == 'all'


def smoke_run(tmp_path, names):
    """``scripts/bench.sh --smoke`` on ``names`` (all of them when None): its results and
    its printed table."""
    out = tmp_path / 'results.json'
    cmd = [str(REPO_ROOT / 'scripts' / 'bench.sh'), '--smoke', '--out', str(out)]
    if names is not None:
        cmd += ['--only', ','.join(names)]
    result = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=280)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return json.loads(out.read_text()), result.stdout


def check_keys(data, names):
    from bench import run
    assert data['mode'] == 'smoke' and data['failed'] == []
    assert set(data['benchmarks']) == set(names)
    for name in names:
        for key in run.KEYS[name]:
            if key == 'recorder_lost' and data[key] is None:
                # Only when every rung of the (short) ladder kept up: no 2x rung to lose at.
                ladder = data['benchmarks']['recorder']['details']['ladders'][0]['phases']
                assert all(p['sustained'] for p in ladder)
                continue
            assert isinstance(data[key], (int, float)) and math.isfinite(data[key]), key
        assert data['benchmarks'][name]['rows'], name
    # The keys of the benchmarks not run are there, as null.
    for key in run.ALL_KEYS:
        if not any(key in run.KEYS[name] for name in names):
            assert key in data and data[key] is None, key
    assert data['machine']['cpus'] >= 1 and len(data['load_average_before']) == 3


def test_every_benchmark_has_keys_and_a_module():
    from bench import run
    assert set(run.KEYS) == set(run.BENCHMARKS) and set(SUITE) <= set(run.BENCHMARKS)
    assert len(run.ALL_KEYS) == len(set(run.ALL_KEYS))
    for module in run.BENCHMARKS.values():
        assert (REPO_ROOT / 'bench' / f'{module}.py').is_file(), module


def test_smoke_run_of_the_suites_benchmarks_writes_their_keys(tmp_path, ros_workspace):
    data, stdout = smoke_run(tmp_path, SUITE)
    check_keys(data, SUITE)
    # The table is printed with a line per row.
    assert 'model: ' in stdout and 'latency: sensor -> command p99' in stdout


@pytest.mark.skipif(not ALL, reason='opt in: GLIDER_BENCH_SMOKE=all (every benchmark, '
                    'about 60 s)')
def test_smoke_run_writes_every_key(tmp_path, ros_workspace):
    from bench import run
    data, stdout = smoke_run(tmp_path, None)
    check_keys(data, tuple(run.BENCHMARKS))
    assert 'graph: real-time factor (separate processes)' in stdout
    assert 'graph: real-time factor (all composed in one process)' in stdout


def test_results_writer_is_json_safe(tmp_path):
    import numpy as np

    from bench import run
    path = run.write_results(tmp_path / 'sub' / 'r.json',
                             {'a': math.nan, 'b': np.float64(2.5), 'c': (1, np.int64(2)),
                              'd': {'e': math.inf}})
    assert json.loads(path.read_text()) == {'a': None, 'b': 2.5, 'c': [1, 2], 'd': {'e': None}}


def test_unknown_benchmark_is_a_usage_error():
    from bench import run
    with pytest.raises(SystemExit) as exc:
        run.parse_args(['--only', 'model,nope'])
    assert exc.value.code == 2
