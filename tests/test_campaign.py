"""Campaigns (``python -m glider_sim campaign``): the spec's validation, the runs against
independent fast-time flights, the table against a real Dask cluster (``dask scheduler`` and
two ``dask worker`` processes on localhost) and against ``--workers 1``, a worker killed
mid-campaign, resume, and the statistics against scipy.

The runs are short section IV flights (20 s), so that the whole module costs about a
minute on the shared machine; the standard studies are in share/glider_sim/campaigns and
their figures in docs/campaigns.md.
"""

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_testing import terminal_sigint, wait_until

SPEC = {
    'name': 'test-small',
    'mission': 'section4',
    'runs': 10,
    'seed': 2024,
    'duration': 20.0,
    'grid': {'delta': [0.0, 0.2]},
    'draw': {
        'simulator:mismatch.K_L': {'uniform': ['1 - delta', '1 + delta']},
        'simulator:mismatch.K_D': {'normal': [1.0, 'delta'], 'truncate': [0.7, 1.3]},
        'current': {'uniform': [-0.005, 0.005], 'sets': ['simulator:disturbance.current[1]']},
        'pump_bias': {'choice': [0.0, 1.0e-5], 'sets': ['simulator:actuator.bias[2]']},
    },
    'success': {'glide_within': 2.0, 'speed_within': 0.02, 'by': 15.0},
    'metrics': ['glide_angle_deg', 'speed', 'glide_error_deg', 'speed_error',
                'steady_glide_error_deg', 'max_pump_rate', 'stop_mb', 'dr_error_observer_m',
                'dr_error_slocum_m', 'dr_error_ratio', 't_end', 'lost'],
}
TOTAL = 20


def write_spec(folder, data=SPEC, name='spec.yaml'):
    path = Path(folder) / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def campaign_cli(*args, timeout=240):
    return subprocess.run([sys.executable, '-m', 'glider_sim', 'campaign', *map(str, args),
                           '--no-progress'], capture_output=True, text=True, timeout=timeout)


def read_rows(folder):
    import pyarrow.parquet as pq
    return pq.read_table(Path(folder) / 'results.parquet').to_pylist()


def same(a, b):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def assert_rows_equal(rows, expected, skip=('wall_s',)):
    assert [r['run'] for r in rows] == list(range(TOTAL))
    assert len(rows) == len(expected)
    for got, want in zip(rows, expected):
        assert set(got) == set(want)
        diff = {k: (got[k], want[k]) for k in got if k not in skip and not same(got[k], want[k])}
        assert not diff, (got['run'], diff)


@pytest.fixture(scope='module')
def spec_file(tmp_path_factory):
    return write_spec(tmp_path_factory.mktemp('spec'))


@pytest.fixture(scope='module')
def expected_rows(spec_file):
    """The rows computed in this process, one run after another, without Dask."""
    from glider_sim.campaign.spec import CampaignSpec
    from glider_sim.campaign.worker import run_one
    spec = CampaignSpec.from_yaml(spec_file)
    rows = [run_one(spec, i) for i in range(spec.total)]
    # Through Parquet, as the table stores them (the same types).
    import pyarrow as pa
    from glider_sim.campaign.runner import arrow_schema
    return pa.Table.from_pylist(rows, schema=arrow_schema(spec)).to_pylist()


class DaskCluster:
    """A ``dask scheduler`` and ``dask worker`` processes on localhost (ports chosen by the
    OS), each in its own process group; readiness from the scheduler file and the
    scheduler's own count of workers."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.file = self.folder / 'scheduler.json'
        self.dask = str(Path(sys.executable).with_name('dask'))
        self.workers = {}
        self.logs = []
        self.scheduler = self._start('scheduler', [
            'scheduler', '--host', '127.0.0.1', '--port', '0', '--no-dashboard',
            '--scheduler-file', str(self.file), '--idle-timeout', '600'])
        wait_until(lambda: self.file.is_file() and self.file.stat().st_size > 0, 60,
                   message='the dask scheduler wrote no scheduler file')
        self.address = json.loads(self.file.read_text())['address']
        from distributed import Client
        self.client = Client(self.address, timeout='30s')

    def _start(self, name, args):
        log = open(self.folder / f'{name}.log', 'w')
        self.logs.append(log)
        return subprocess.Popen([self.dask, *args], stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)

    def add_worker(self, name):
        self.workers[name] = self._start(name, [
            'worker', self.address, '--nthreads', '1', '--no-nanny', '--name', name,
            '--no-dashboard', '--local-directory', str(self.folder / name),
            '--death-timeout', '60'])

    def wait_for_workers(self, n):
        self.client.wait_for_workers(n, timeout=120)

    def names(self):
        """``{worker address: name}`` as the scheduler knows them."""
        return {addr: w['name'] for addr, w in self.client.scheduler_info()['workers'].items()}

    def close(self):
        self.client.close()
        for proc in list(self.workers.values()) + [self.scheduler]:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in list(self.workers.values()) + [self.scheduler]:
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        for log in self.logs:
            log.close()


@pytest.fixture(scope='module')
def cluster(tmp_path_factory):
    c = DaskCluster(tmp_path_factory.mktemp('dask'))
    try:
        for name in ('wA', 'wB'):
            c.add_worker(name)
        c.wait_for_workers(2)
        yield c
    finally:
        c.close()


# -- the spec ---------------------------------------------------------------------------------
@pytest.mark.parametrize('change, message', [
    ({'bogus': 1}, "unknown key 'bogus'"),
    ({'runs': -3}, 'runs=-3: must be a whole number >= 1'),
    ({'seed': -1}, 'seed=-1: must be a whole number >= 0'),
    ({'runs': 2.5}, 'runs=2.5'),
    ({'draw': {'simulator:mismatch.K_L': {'gauss': [1.0, 0.1]}}},
     "draw.simulator:mismatch.K_L: unknown distribution 'gauss'"),
    ({'draw': {'simulator:mismatch.K_L': {'uniform': [1.2, 0.8]}}}, 'lo > hi'),
    ({'draw': {'simulator:mismatch.K_L': {'uniform': [0.8]}}}, 'needs two values'),
    ({'draw': {'simulator:mismatch.K_L': {'normal': [1.0, -0.1]}}}, 'std -0.1: must be >= 0'),
    ({'draw': {'simulator:mismatch.K_L': {'uniform': [-0.5, 1.5]}}},
     '-0.5 for simulator:mismatch.K_L: must be a finite number > 0'),
    ({'draw': {'simulator:mismatch.K_X': {'uniform': [0.8, 1.2]}}},
     "the simulator has no parameter 'mismatch.K_X'"),
    ({'draw': {'x': {'uniform': ['1 - nolevel', 1.2], 'sets': ['simulator:mismatch.K_L']}}},
     "'nolevel' is not a grid axis"),
    ({'grid': {'simulator:disturbance.current[5]': [0.0]}}, 'has 2 values'),
    ({'grid': {'simulator:initial.glide_angle': []}}, 'non-empty list'),
    ({'parameters': {'observer:model': 'kalman'}}, 'must be one of linear, extended'),
    ({'mission': 'loop'}, "mission: 'loop' is not one of"),
    ({'success': {'glide_within': 0}}, 'success.glide_within'),
    ({'metrics': ['nope']}, "unknown metric 'nope'"),
    # Not strings where names are expected: one line, not TypeError (unhashable).
    ({'mission': ['section4']}, "mission: ['section4'] is not one of"),
    ({'mission': {'a': 1}}, "mission: {'a': 1} is not one of"),
    ({'plot': {'kind': ['envelope']}}, "plot.kind: ['envelope'] is not one of"),
    # Sizes past the limits (a linspace of 1e9 values took 24 GB; 1e15 runs were accepted).
    ({'grid': {'simulator:initial.glide_angle': {'linspace': [-40, -50, 1000000000]}}},
     'count 1000000000: at most 10000 values (MAX_LINSPACE)'),
    ({'runs': 10**15}, 'runs=1000000000000000: at most 10000000 runs in a campaign'),
    ({'grid': {'delta': {'linspace': [0.0, 0.2, 10000]}, 'eps': {'linspace': [0, 1, 2000]}}},
     '20000000 grid points x 10 runs = 200000000 runs: at most 10000000'),
    ({'duration': 1e300}, 'duration: 1e+300: at most 100000 s (MAX_DURATION)'),
])
def test_bad_spec_is_one_line_and_exit_2(tmp_path, capsys, change, message):
    from glider_sim.cli import main
    data = dict(SPEC, **change)
    status = main(['campaign', str(write_spec(tmp_path, data)), '--out', str(tmp_path / 'o')])
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not (tmp_path / 'o').exists()          # nothing written for a bad spec


def test_bad_spec_through_the_module_entry_point(tmp_path):
    result = campaign_cli(write_spec(tmp_path, dict(SPEC, runs=-1)), '--out', tmp_path / 'o')
    assert result.returncode == 2
    assert result.stderr.strip() == ('python -m glider_sim: error: runs=-1: must be a whole '
                                     'number >= 1')


def test_the_draws_of_a_run_depend_on_its_index_only(spec_file):
    from glider_sim.campaign.spec import CampaignSpec
    spec = CampaignSpec.from_yaml(spec_file)
    forward = [spec.draw_run(i) for i in range(spec.total)]
    backward = [spec.draw_run(i) for i in reversed(range(spec.total))][::-1]
    assert forward == backward
    # delta = 0 for the first ten (the grid's first point): the mismatch is exactly 1.
    assert all(levels['delta'] == 0.0 and drawn['simulator:mismatch.K_L'] == 1.0
               for levels, drawn, _ in forward[:10])
    kl = [d['simulator:mismatch.K_L'] for _, d, _ in forward[10:]]
    kd = [d['simulator:mismatch.K_D'] for _, d, _ in forward[10:]]
    assert all(0.8 <= v <= 1.2 for v in kl) and all(0.7 <= v <= 1.3 for v in kd)
    assert len({seed for _, _, seed in forward}) == spec.total


def test_a_run_is_the_shipped_files_plus_its_overrides(spec_file, expected_rows):
    """Run 13's row against fast time flown directly with the values as ``-p`` overrides
    (load_flight reads the shipped files itself)."""
    from glider_dynamics import IX
    from glider_sim import fast_time
    row = expected_rows[13]
    over = [f'simulator:mismatch.K_L:={row["simulator:mismatch.K_L"]!r}',
            f'simulator:mismatch.K_D:={row["simulator:mismatch.K_D"]!r}',
            f'simulator:disturbance.current:=[0.0, {row["current"]!r}]',
            f'simulator:actuator.bias:=[0.0, 0.0, {row["pump_bias"]!r}]']
    result = fast_time.fly(fast_time.load_flight('section4', overrides=over),
                           seed=row['seed'], duration=20.0)
    s = result.truth[-1]
    assert row['glide_angle_deg'] == math.degrees(s[IX['theta']]
                                                  - math.atan2(s[IX['v3']], s[IX['v1']]))
    assert row['speed'] == math.hypot(s[IX['v1']], s[IX['v3']])
    glide = np.degrees(result.truth[:, IX['theta']]
                       - np.arctan2(result.truth[:, IX['v3']], result.truth[:, IX['v1']]))
    late = result.t >= 15.0
    assert row['glide_error_deg'] == pytest.approx(np.max(np.abs(glide[late] + 30.0)),
                                                   rel=1e-12)
    assert row['success'] == (row['glide_error_deg'] <= 2.0 and row['speed_error'] <= 0.02
                              and row['stop_mb'] == 0 and not row['lost'])
    assert row['dr_error_observer_m'] == pytest.approx(
        abs(result.estimate[-1, IX['x']] - s[IX['x']]), rel=1e-12)
    assert row['dr_error_ratio'] == row['dr_error_observer_m'] / row['dr_error_slocum_m']


def test_an_infeasible_run_is_a_row_with_its_error(tmp_path):
    """A glide angle with no steady glide (2 deg: below ROGUE's feasible range) is not
    flown: its row says why and counts apart from the success rate."""
    from glider_sim.campaign.runner import summarize
    from glider_sim.campaign.spec import CampaignSpec
    from glider_sim.campaign.worker import run_one
    import pyarrow as pa
    from glider_sim.campaign.runner import arrow_schema
    spec = CampaignSpec.from_parameters({
        'mission': 'glide_step', 'runs': 1, 'seed': 1, 'duration': 10.0,
        'grid': {'simulator:initial.glide_angle': [-45.0, -2.0]}})
    rows = [run_one(spec, i) for i in range(spec.total)]
    assert rows[0]['error'] == '' and rows[1]['error'].startswith('simulator: initial glide')
    assert rows[1]['glide_angle_deg'] is None and rows[1]['success'] is False
    summary = summarize(spec, pa.Table.from_pylist(rows, schema=arrow_schema(spec)))
    assert summary['not_flown'] == 1 and summary['success']['flown'] == 1


def test_a_run_whose_numbers_break_down_is_a_row_with_its_error(monkeypatch):
    """A grid case whose LQR design has no finite solution (R = 1e300) and a flight that
    overflows are rows with their error, as an infeasible run is: the other runs of the
    batch are kept and the campaign can finish (it once failed on every rerun with
    'runs 2..2 failed: LinAlgError')."""
    from glider_sim import fast_time
    from glider_sim.campaign.spec import CampaignSpec
    from glider_sim.campaign.worker import run_batch
    spec = CampaignSpec.from_parameters({
        'mission': 'section4', 'runs': 1, 'seed': 1, 'duration': 5.0, 'success': {'by': 2.0},
        'grid': {'weights': {'cases': {'paper': {}, 'cheap': {
            'controller:lqr.R': [1.0e+300, 1.0e+300, 1.0e+300]}}}}})
    rows = run_batch(spec, [0, 1])
    assert rows[0]['error'] == '' and rows[0]['glide_angle_deg'] is not None
    assert 'LQR design has no finite solution' in rows[1]['error']
    assert rows[1]['glide_angle_deg'] is None and rows[1]['failed'] == 'error'

    def overflow(*args, **kwargs):
        raise OverflowError('cannot convert float infinity to integer')

    monkeypatch.setattr(fast_time, 'fly', overflow)
    row, = run_batch(spec, [0])
    assert row['error'] == 'OverflowError: cannot convert float infinity to integer'
    assert row['success'] is False


def test_wilson_interval_against_scipy():
    from scipy.stats import binomtest
    from glider_sim.campaign.metrics import wilson_interval
    for k, n in ((0, 10), (3, 10), (10, 10), (57, 200), (999, 1000)):
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method='wilson')
        assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_slocum_dead_reckoning_on_a_steady_glide():
    """On a steady 30 deg dive at 0.3 m/s with the true angle of attack, the
    constant-angle-of-attack method integrates dx = V cos(xi) dt exactly; with the angle
    of attack 1 deg off, the error is the known cot difference."""
    from glider_estimator.dead_reckoning import ConstantAoaDeadReckoning
    xi, v, alpha = math.radians(-30.0), 0.3, math.radians(2.0)
    theta = xi + alpha
    depth = -v * math.sin(xi) * 100.0                # [m] descended in 100 s
    off = alpha + math.radians(1.0)
    for assumed, expected in ((alpha, v * math.cos(xi) * 100.0),
                              (off, -depth / math.tan(theta - off))):
        dr = ConstantAoaDeadReckoning(assumed, x=5.0)
        for k in range(1001):
            dr.pitch(theta)
            dr.depth(-v * math.sin(xi) * k * 0.1)
        assert dr.x - 5.0 == pytest.approx(expected, rel=1e-9)
    dr.fix(1.5)
    assert dr.x == 1.5


# -- Dask ---------------------------------------------------------------------------------------
def test_the_table_on_a_dask_cluster_equals_one_worker_row_for_row(
        tmp_path, spec_file, cluster, expected_rows):
    """20 runs through --scheduler on a real scheduler with two worker processes, and the
    same with --workers 1 (an embedded LocalCluster): every column but the wall time is
    equal, and equal to the runs computed here one by one; the scheduler's task stream
    shows both workers computed batches of it."""
    import time
    cluster.client.get_task_stream()                # the scheduler records from now on
    since = time.time()
    on_cluster = campaign_cli(spec_file, '--out', tmp_path / 'cluster', '--scheduler',
                              cluster.address, '--batch', '2')
    names = cluster.names()
    flew = {names.get(t['worker']) for t in cluster.client.get_task_stream(start=since)
            if str(t['key']).startswith('glider-campaign-')}
    assert on_cluster.returncode == 0, on_cluster.stderr
    one = campaign_cli(spec_file, '--out', tmp_path / 'one', '--workers', '1')
    assert one.returncode == 0, one.stderr
    rows_cluster, rows_one = read_rows(tmp_path / 'cluster'), read_rows(tmp_path / 'one')
    assert_rows_equal(rows_cluster, rows_one)
    assert_rows_equal(rows_cluster, expected_rows)
    # Both workers flew runs, and the runs differ (the draws are not all the same).
    assert flew == {'wA', 'wB'}
    assert len({r['simulator:mismatch.K_L'] for r in rows_cluster}) == 11
    summary = json.loads((tmp_path / 'cluster' / 'summary.json').read_text())
    assert summary['runs'] == TOTAL and summary['this_invocation']['workers'] == 2
    k = sum(r['success'] for r in rows_cluster)
    assert summary['success']['successes'] == k and summary['success']['flown'] == TOTAL
    assert summary['success']['ci95'][0] <= k / TOTAL <= summary['success']['ci95'][1]
    assert [g['delta'] for g in summary['groups']] == [0.0, 0.2]
    p50 = np.percentile([r['glide_error_deg'] for r in rows_cluster], 50)
    assert summary['metrics']['glide_error_deg']['p50'] == pytest.approx(p50)
    assert 'succeeded' in on_cluster.stdout


def test_resume_computes_only_the_missing_runs(tmp_path, spec_file, cluster, expected_rows):
    from glider_sim.campaign.runner import CampaignDirError, run_campaign
    from glider_sim.campaign.spec import CampaignSpec
    spec = CampaignSpec.from_yaml(spec_file)
    out = tmp_path / 'out'
    first = run_campaign(spec, out, scheduler=cluster.address, batch=3, progress=False,
                         log=lambda m: None)
    assert first['this_invocation']['computed'] == TOTAL
    parts = sorted((out / 'parts').glob('part-*.parquet'))
    assert len(parts) == 7                          # 20 runs in batches of 3
    removed = [parts[1], parts[4]]                  # runs 3-5 and 12-14
    kept = {p: p.read_bytes() for p in parts if p not in removed}
    for p in removed:
        p.unlink()
    # The runs stored came from other code (another commit, as after a `git pull`): the
    # resume says so once, naming both, and goes on.
    record = json.loads((out / 'campaign.json').read_text())
    here = record['code']
    record['code'] = {'version': '0.0.1', 'commit': 'f' * 40}
    (out / 'campaign.json').write_text(json.dumps(record))
    said = []
    again = run_campaign(spec, out, scheduler=cluster.address, batch=3, progress=False,
                         log=said.append)
    assert [m for m in said if m.startswith('warning')] == [
        f'warning: the runs stored in {out} were computed by code 0.0.1 ({"f" * 40}), '
        f"these by {here['version'] or '?'} ({here['commit'] or 'no commit'}): the table "
        'may mix rows of the two'], said
    now = again['this_invocation']
    assert now['computed'] == 6 and now['stored_before'] == 14
    assert all(p.read_bytes() == data for p, data in kept.items())   # not recomputed
    import pyarrow.parquet as pq
    new = set(p for p in (out / 'parts').glob('part-*.parquet')) - set(kept)
    assert sorted(r for p in new for r in pq.read_table(p).column('run').to_pylist()) == \
        [3, 4, 5, 12, 13, 14]
    assert_rows_equal(read_rows(out), expected_rows)
    # Complete: a third run computes nothing, also under another name and plot (they do
    # not change the runs).
    renamed = CampaignSpec.from_parameters(dict(SPEC, name='renamed', plot={
        'kind': 'envelope', 'x': 'delta'}))
    assert renamed.key == spec.key
    assert run_campaign(renamed, out, scheduler=cluster.address, progress=False,
                        log=lambda m: None)['this_invocation']['computed'] == 0
    assert json.loads((out / 'campaign.json').read_text())['name'] == 'renamed'
    assert (out / 'plot.png').stat().st_size > 0
    # Another spec into the same folder is refused (the CLI: one line, exit 2).
    with pytest.raises(CampaignDirError, match='holds another campaign'):
        run_campaign(CampaignSpec.from_parameters(dict(SPEC, seed=1)), out,
                     scheduler=cluster.address, progress=False)
    other = write_spec(tmp_path, dict(SPEC, seed=1), 'other.yaml')
    result = campaign_cli(other, '--out', out, '--scheduler', cluster.address)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert 'holds another campaign' in result.stderr


def test_the_plots_of_the_three_kinds(tmp_path, cluster):
    """A small region of attraction on the cluster, then the same runs (the plot is not part
    of the key) drawn as a histogram and, through campaign-plot, as an envelope."""
    from glider_sim.campaign.runner import run_campaign
    from glider_sim.campaign.spec import CampaignSpec
    from glider_sim.cli import main
    data = {'mission': 'glide_step', 'runs': 1, 'seed': 3, 'duration': 8.0,
            'grid': {'angle': {'values': [-50.0, -40.0], 'sets':
                               ['simulator:initial.glide_angle']},
                     'v0': {'values': [0.25, 0.3], 'sets': ['simulator:initial.speed']},
                     'feedback': {'values': ['truth', 'estimate'], 'sets': [
                         'simulator:lockstep.feedback', 'controller:feedback']}},
            'success': {'by': 6.0, 'glide_within': 15.0, 'speed_within': 0.1},
            'plot': {'kind': 'region', 'x': 'angle', 'y': 'v0'}}
    out = tmp_path / 'roa'
    summary = run_campaign(CampaignSpec.from_parameters(data), out, scheduler=cluster.address,
                           progress=False, log=lambda m: None)
    assert summary['runs'] == 8 and len(summary['groups']) == 8
    region = (out / 'plot.png').read_bytes()
    assert region[:8] == b'\x89PNG\r\n\x1a\n'
    data['plot'] = {'kind': 'histogram', 'columns': ['dr_error_observer_m', 'dr_error_slocum_m'],
                    'ratio': 'dr_error_ratio'}
    again = run_campaign(CampaignSpec.from_parameters(data), out, scheduler=cluster.address,
                         progress=False, log=lambda m: None)
    assert again['this_invocation']['computed'] == 0
    assert (out / 'plot.png').read_bytes() != region
    data['plot'] = {'kind': 'envelope', 'x': 'v0', 'metrics': ['glide_error_deg']}
    run_campaign(CampaignSpec.from_parameters(data), out, scheduler=cluster.address,
                 progress=False, log=lambda m: None)
    assert main(['campaign-plot', str(out), '--out', str(tmp_path / 'e.png')]) == 0
    assert (tmp_path / 'e.png').stat().st_size > 0
    assert main(['campaign-plot', str(tmp_path)]) == 2      # not a campaign folder


class _Future:
    """A finished batch's future as distributed's Future behaves (distributed/client.py,
    Future._exception and Future._result): ``exception()`` is the task's exception when it
    erred and None otherwise, a cancelled future's too; ``result()`` raises the task's
    exception, or the cancellation (a FutureCancelledError with its reason), or what the
    gather of the result raised (the waiting while a lost result is computed again is
    distributed's own)."""

    def __init__(self, rows=None, exc=None, cancelled=None, gather=None):
        self.rows, self.exc, self.cancel_reason, self.gather = rows, exc, cancelled, gather

    def exception(self):
        return self.exc

    def result(self):
        from distributed.client import FutureCancelledError
        if self.exc is not None:
            raise self.exc
        if self.cancel_reason is not None:
            raise FutureCancelledError('batch', self.cancel_reason)
        if self.gather is not None:
            raise self.gather
        return self.rows


def test_a_batch_lost_with_its_worker_is_stored_resubmitted_or_failed_by_what_it_became():
    """A worker killed after its batch finished loses the result: as_completed gives the
    future as 'lost', and distributed computes it again. That batch is stored once it is
    there (it was once reported 'failed: NoneType: None', which ended the campaign); a
    KilledWorker or a cancellation is resubmitted, up to RESUBMIT times; an exception inside
    the batch ends the campaign; a cancellation because the scheduler was lost, or a result
    that cannot be fetched from it, is 'lost' (the campaign ends: scheduler lost)."""
    from distributed.client import FutureCancelledError
    from distributed.comm import CommClosedError
    from distributed.scheduler import KilledWorker

    from glider_sim.campaign import runner
    settle = runner._settle
    rows = [{'run': 8}]
    assert settle(_Future(rows=rows)) == ('finished', rows, None)
    killed = KilledWorker('batch', 'tcp://127.0.0.1:1', 3)
    status, rows, exc = settle(_Future(exc=killed))
    assert (status, rows, exc) == ('error', None, killed)
    status, rows, cancelled = settle(_Future(cancelled='unknown'))
    assert (status, rows, type(cancelled)) == ('cancelled', None, FutureCancelledError)
    status, _, lost = settle(_Future(cancelled=runner.LOST))
    assert status == 'cancelled' and lost.reason == 'scheduler-connection-lost'
    status, _, broken = settle(_Future(gather=CommClosedError('in ConnectionPool.gather')))
    assert status == 'unreachable'

    outcome = runner.batch_outcome
    assert outcome('finished', None, 0) == 'store'
    for status, exc in (('error', killed), ('cancelled', cancelled)):
        assert [outcome(status, exc, a) for a in range(runner.RESUBMIT + 1)] == \
            ['resubmit'] * runner.RESUBMIT + ['fail']
    assert outcome('error', ValueError('inside the batch'), 0) == 'fail'
    assert outcome('cancelled', lost, 0) == 'lost' and outcome('unreachable', broken, 0) == 'lost'


def test_a_worker_killed_mid_campaign_loses_nothing(tmp_path, spec_file, cluster,
                                                    expected_rows):
    """SIGKILL to a worker that holds runs, once 4 runs are stored (stopped first, so that
    the batches it holds are the ones it loses): the scheduler records them released with
    the worker's cleanup, and the campaign completes on the other worker, with every run
    stored exactly once and the same rows. The worker is started again afterwards (the
    cluster is the module's)."""
    out = tmp_path / 'killed'
    proc = subprocess.Popen([sys.executable, '-m', 'glider_sim', 'campaign', str(spec_file),
                             '--out', str(out), '--scheduler', cluster.address, '--batch',
                             '1', '--no-progress'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        def stored():
            return len(list((out / 'parts').glob('part-*.parquet'))) \
                if (out / 'parts').is_dir() else 0

        victim = {}

        def busy_worker():
            if stored() < 4:
                return False
            names = cluster.names()
            for addr, keys in cluster.client.processing().items():
                if keys and names.get(addr) in cluster.workers:
                    victim['name'], victim['stored'] = names[addr], stored()
                    victim['address'] = addr
                    return True
            return False

        wait_until(busy_worker, 120, message='no worker was busy after 4 runs were stored')
        assert victim['stored'] < TOTAL
        dying = cluster.workers[victim['name']]
        dying.send_signal(signal.SIGSTOP)           # it finishes nothing more
        held = [str(k) for k in cluster.client.processing()[victim['address']]]
        dying.kill()
        dying.wait(timeout=30)
        stdout, stderr = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if victim.get('name') and cluster.workers[victim['name']].poll() is not None:
            cluster.add_worker(victim['name'])      # the module's cluster, as it was
            cluster.wait_for_workers(2)
    assert proc.returncode == 0, stderr

    def lost(dask_scheduler, keys):
        return [k for k in keys if any(
            t[1] == 'processing' and str(t[4]).startswith('handle-worker-cleanup')
            for t in dask_scheduler.story(k))]

    assert held and cluster.client.run_on_scheduler(lost, keys=held) == held
    import pyarrow.parquet as pq
    runs = sorted(r for p in (out / 'parts').glob('part-*.parquet')
                  for r in pq.read_table(p).column('run').to_pylist())
    assert runs == list(range(TOTAL))               # none missing, none twice
    assert_rows_equal(read_rows(out), expected_rows)
    assert sorted(cluster.names().values()) == ['wA', 'wB']


# -- a scheduler that cannot be used, or is lost ----------------------------------------------
@pytest.mark.parametrize('address, message', [
    ('', '--scheduler: an empty address'),
    ('nonsense', "scheduler address 'nonsense': missing port number"),
    ('http://127.0.0.1:1', "the scheme 'http' is not one of tcp, tls, ws, wss"),
    ('tcp://127.0.0.1:notaport', "scheduler address 'tcp://127.0.0.1:notaport': invalid"),
    ('inproc://x', "the scheme 'inproc' is not one of"),
    ('tcp://127.0.0.1:70000', 'port 70000 is not in 1..65535'),
])
def test_a_malformed_scheduler_address_is_one_line_and_exit_2(tmp_path, capsys, address,
                                                              message):
    """Each was a traceback (or, for '', silently a LocalCluster); nothing is written."""
    from glider_sim.cli import main
    status = main(['campaign', str(write_spec(tmp_path)), '--out', str(tmp_path / 'o'),
                   '--scheduler', address, '--no-progress'])
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not (tmp_path / 'o').exists()


def campaign_on(tmp_path, address, connect_timeout):
    """The campaign CLI on a spec in ``tmp_path``, --out ``tmp_path/o``, with ``--scheduler
    address`` and Dask's connect timeout ``connect_timeout`` (e.g. '3s'): its
    CompletedProcess."""
    env = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=connect_timeout)
    return subprocess.run(
        [sys.executable, '-m', 'glider_sim', 'campaign', str(write_spec(tmp_path)),
         '--out', str(tmp_path / 'o'), '--scheduler', address, '--no-progress'],
        capture_output=True, text=True, env=env, timeout=300)


def test_something_else_listening_at_the_address_is_one_line_and_exit_2(tmp_path):
    """An HTTP server at the scheduler's address (a dashboard's port given by mistake) took
    the connection and never answered the handshake: the campaign hung past its 20 s
    timeout (dask/distributed#8071). Now the whole connection has the connect timeout (3 s
    here): rc 2, one line naming the address, no --out folder."""
    import http.server
    import threading
    server = http.server.ThreadingHTTPServer(('127.0.0.1', 0),
                                             http.server.SimpleHTTPRequestHandler)
    server.RequestHandlerClass.log_message = lambda *args: None
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    address = f'tcp://127.0.0.1:{server.server_address[1]}'
    try:
        result = campaign_on(tmp_path, address, '3s')
    finally:
        server.shutdown()
        server.server_close()
        thread.join()
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [
        f'python -m glider_sim: error: no Dask scheduler answered at {address} within 3 s '
        '(distributed.comm.timeouts.connect)']
    assert not (tmp_path / 'o').exists()


@pytest.mark.parametrize('where', ['refused', 'unknown host'])
def test_a_refused_port_or_an_unknown_host_is_said_as_such(tmp_path, where):
    """A port where nothing listens (here a socket bound but not listening, which refuses
    the connection), or a host that does not resolve: the campaign waited the whole connect
    timeout (distributed retries a refusal) and then said only that nothing answered. Now
    the line says why, without waiting: rc 2, one line, no --out folder. The connect timeout
    is set to 10 minutes, so a wait for it would show as the subprocess' timeout."""
    import socket
    listener = socket.socket()
    listener.bind(('127.0.0.1', 0))
    address = (f'tcp://127.0.0.1:{listener.getsockname()[1]}' if where == 'refused'
               else 'tcp://no-such-host.invalid:8786')
    try:
        result = campaign_on(tmp_path, address, '600s')
    finally:
        listener.close()
    said = (f'nothing listens at {address}: the connection was refused (is the Dask '
            'scheduler running, on that port?)' if where == 'refused' else
            f"cannot reach a Dask scheduler at {address}: the host 'no-such-host.invalid' "
            'is not known')
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'python -m glider_sim: error: {said}'), \
        result.stderr
    assert not (tmp_path / 'o').exists()


def _lines(stream):
    """A queue of the lines of ``stream``, read by a thread (so that waiting for one has a
    failure bound)."""
    import queue
    import threading
    lines = queue.Queue()

    def read():
        for line in stream:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=read, daemon=True).start()
    return lines


def test_a_scheduler_without_workers_is_waited_for_and_a_lost_one_is_one_line(
        tmp_path, cluster, expected_rows):
    """A scheduler with no workers: one line says so and the campaign waits (it waited for
    ever without a word); a worker joins and runs are stored. Then the scheduler is killed:
    rc 2 and one line, 'scheduler lost' (it was rc 1 and 36 lines of CommClosedError), the
    parts stored are kept, the invocation is recorded, and a rerun on another scheduler
    computes only the rest."""
    from glider_sim.campaign.runner import run_campaign
    from glider_sim.campaign.spec import CampaignSpec
    data = dict(SPEC, runs=30)                      # 60 runs on one worker: time to kill
    spec_path = write_spec(tmp_path, data)
    (tmp_path / 'dask').mkdir()
    own = DaskCluster(tmp_path / 'dask')
    out = tmp_path / 'lost'
    env = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT='5s')
    proc = subprocess.Popen([sys.executable, '-m', 'glider_sim', 'campaign', str(spec_path),
                             '--out', str(out), '--scheduler', own.address, '--batch', '1',
                             '--no-progress'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    try:
        err = _lines(proc.stderr)
        first = err.get(timeout=120)                # a failure bound
        assert first.strip() == (f'the Dask scheduler at {own.address} has no workers yet: '
                                 'waiting for one (Ctrl-C to stop)')
        own.add_worker('wC')

        def stored():
            return len(list((out / 'parts').glob('part-*.parquet'))) \
                if (out / 'parts').is_dir() else 0

        wait_until(lambda: stored() >= 2, 120, message='no runs were stored')
        os.killpg(own.scheduler.pid, signal.SIGKILL)
        own.scheduler.wait(timeout=30)
        proc.wait(timeout=180)
        rest = []
        while (line := err.get(timeout=30)) is not None:
            rest.append(line)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        own.close()
    assert proc.returncode == 2, rest
    assert len(rest) == 1 and 'scheduler lost' in rest[0] and 'rerun to resume' in rest[0], rest
    import pyarrow.parquet as pq
    kept = sorted(r for p in (out / 'parts').glob('part-*.parquet')
                  for r in pq.read_table(p).column('run').to_pylist())
    assert 2 <= len(kept) < 60
    line = json.loads((out / 'invocations.jsonl').read_text().splitlines()[-1])
    assert line['outcome'].startswith('failed: SchedulerError') and line['computed'] == len(kept)
    again = run_campaign(CampaignSpec.from_yaml(spec_path), out, scheduler=cluster.address,
                         progress=False, log=lambda m: None)
    assert again['this_invocation']['stored_before'] == len(kept)
    assert again['this_invocation']['computed'] == 60 - len(kept)


def test_a_failed_campaign_cancels_its_other_batches(tmp_path, monkeypatch):
    """A batch that raises ends the campaign and the other batches are cancelled on the
    scheduler (client.cancel was given key strings, which cancel nothing: with a client
    passed in, the tasks kept running). On an in-process cluster, with the batches held on
    an Event until the check is made; the invocation is recorded as failed."""
    from distributed import Client, Event, LocalCluster
    from glider_sim.campaign import runner, worker
    from glider_sim.campaign.spec import CampaignSpec
    spec = CampaignSpec.from_parameters(dict(SPEC, runs=4))
    out = tmp_path / 'failed'

    def batch(spec, indices):
        if indices[0] == 0:
            raise RuntimeError('a bug in the batch')
        Event('glider-test-release').wait()
        return [worker.run_one(spec, i) for i in indices]

    monkeypatch.setattr(worker, 'run_batch', batch)
    monkeypatch.setattr(runner, 'RETRIES', 0)

    def campaign_tasks(dask_scheduler):
        return {str(k): ts.state for k, ts in dask_scheduler.tasks.items()
                if str(k).startswith('glider-campaign-')}

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      **runner.LOCAL_CLUSTER_OPTIONS) as cl, Client(cl) as client:
        release = Event('glider-test-release', client=client)
        try:
            with pytest.raises(runner.CampaignError, match='a bug in the batch') as info:
                runner.run_campaign(spec, out, client=client, batch=1, progress=False,
                                    log=lambda m: None)
            # (info keeps run_campaign's frames, and so its futures, alive.)
            assert info.value is not None
            assert client.run_on_scheduler(campaign_tasks) == {}
        finally:
            release.set()
    line = json.loads((out / 'invocations.jsonl').read_text().splitlines()[-1])
    assert line['outcome'].startswith('failed: CampaignError: runs 0..0 failed')


def test_a_damaged_results_folder_is_one_line_and_exit_2(tmp_path, capsys):
    """A part file cut to zero bytes (a pyarrow traceback), a campaign.json that is not a
    mapping (AttributeError), an --out under a file ('cannot use the local cluster: Not a
    directory'): one line naming the file, exit 2, before any cluster is started."""
    from glider_sim.cli import main
    from glider_sim.campaign.runner import prepare
    from glider_sim.campaign.spec import CampaignSpec
    spec_path = write_spec(tmp_path)
    spec = CampaignSpec.from_yaml(spec_path)

    def campaign(out):
        status = main(['campaign', str(spec_path), '--out', str(out), '--no-progress',
                       '--workers', '1'])
        err = capsys.readouterr().err.strip().splitlines()
        assert status == 2 and len(err) == 1, err
        return err[0]

    cut = prepare(spec, tmp_path / 'cut')
    part = cut / 'parts' / 'part-000002-0001.parquet'
    part.write_bytes(b'')
    assert f'{part} cannot be read' in campaign(cut)
    listed = prepare(spec, tmp_path / 'listed')
    (listed / 'campaign.json').write_text('[1, 2]\n')
    assert 'campaign.json is not a campaign record' in campaign(listed)
    message = campaign(spec_path / 'x')
    assert f'{spec_path} is not a folder' in message and 'cluster' not in message


@pytest.mark.parametrize('signum, code, said', [
    (signal.SIGINT, 130, 'interrupted'), (signal.SIGTERM, 143, 'interrupted (SIGTERM)')])
def test_ctrl_c_is_one_line_and_recorded(tmp_path, signum, code, said):
    """SIGINT to the campaign's process group (Ctrl-C) once runs are stored: rc 130, one
    line on stderr (the LocalCluster's workers printed 67 lines of KeyboardInterrupt; they
    ignore SIGINT now), the parts kept, and the invocation's line in invocations.jsonl
    (none was written). SIGTERM (what a batch system sends) the same, rc 143 (it killed the
    process without a word or a record)."""
    out = tmp_path / 'stopped'
    # 1000 runs (minutes of work): the signal comes while most are still to do.
    proc = subprocess.Popen([sys.executable, '-m', 'glider_sim', 'campaign',
                             str(write_spec(tmp_path, dict(SPEC, runs=500))), '--out',
                             str(out), '--workers', '2',
                             '--batch', '1', '--no-progress'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=terminal_sigint)
    try:
        wait_until(lambda: (out / 'parts').is_dir()
                   and len(list((out / 'parts').glob('part-*.parquet'))) >= 2, 120,
                   message='no runs were stored')
        os.killpg(proc.pid, signum)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == code, stderr
    assert stderr.strip().splitlines() == [
        f'python -m glider_sim: {said}: the runs stored in {out} are kept; rerun the '
        'same command to resume']
    line = json.loads((out / 'invocations.jsonl').read_text().splitlines()[-1])
    stored = len(list((out / 'parts').glob('part-*.parquet')))
    assert line['outcome'] == 'interrupted' and line['computed'] == stored >= 2
