"""scripts/bench.sh: the benchmark runner's table and results file, at smoke size (every
benchmark at tiny sizes; the figures themselves come from full or --quick runs)."""

import json
import math
import subprocess

import pytest

from ros_testing import REPO_ROOT


def test_smoke_run_writes_every_key(tmp_path, ros_workspace):
    from bench import run
    out = tmp_path / 'results.json'
    result = subprocess.run([str(REPO_ROOT / 'scripts' / 'bench.sh'), '--smoke', '--out',
                             str(out)], cwd=REPO_ROOT, capture_output=True, text=True,
                            timeout=280)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    data = json.loads(out.read_text())
    assert data['mode'] == 'smoke' and data['failed'] == []
    for key in run.ALL_KEYS:
        if key == 'recorder_lost' and data[key] is None:
            # Only when every rung of the (short) ladder kept up: no 2x rung to lose at.
            ladder = data['benchmarks']['recorder']['details']['ladders'][0]['phases']
            assert all(p['sustained'] for p in ladder)
            continue
        assert isinstance(data[key], (int, float)) and math.isfinite(data[key]), key
    assert set(data['benchmarks']) == set(run.BENCHMARKS)
    assert data['machine']['cpus'] >= 1 and len(data['load_average_before']) == 3
    for name in run.KEYS:
        assert data['benchmarks'][name]['rows'], name
    # The table is printed with a line per row.
    assert 'graph: real-time factor (separate processes)' in result.stdout
    assert 'graph: real-time factor (all composed in one process)' in result.stdout
    assert 'latency: sensor -> command p99' in result.stdout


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
