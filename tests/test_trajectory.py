"""The streamed run outputs (glider_sim.trajectory, no rclpy): rows written as they complete
whatever the order of a stamp's messages, flushed, bounded memory, running statistics equal
to the batch ones, and a summary.json that is there before the end."""

import csv
import json
import math

import numpy as np
import pytest

from glider_sim.trajectory import HEADER, NS, TrajectoryWriter, read_csv_rows

STEP = NS // 10


def _rows(n, seed=3):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        truth = np.array([k * 0.03, 0.5 * k * 0.01, -0.4, 0.0, 0.29, 0.01, 0.004, 0.04, 0.1,
                          0.2, 1.35]) + rng.normal(0, 1e-3, 11)
        est = truth + rng.normal(0, 2e-3, 11)
        A = rng.normal(0, 1e-2, (11, 11))
        cov = A @ A.T + np.eye(11) * 1e-4
        out.append((k * STEP, truth, est, cov, rng.normal(0, 0.01, 3)))
    return out


def _batch_summary(rows, settle=30.0, report=60.0, every=2.0):
    """The statistics as the monitor computed them before, from all rows at once."""
    t = np.array([r[0] / NS for r in rows])
    truth = np.array([r[1] for r in rows])
    err = truth - np.array([r[2] for r in rows])
    late = t >= settle - 1e-9
    idx = list(range(2, 11))
    nees, next_t = [], t[late][0]
    for k in np.where(late)[0]:
        if t[k] + 1e-9 >= next_t:
            e = err[k, idx]
            nees.append(e @ np.linalg.solve(rows[k][3][np.ix_(idx, idx)], e))
            next_t = t[k] + every
    k60 = int(np.searchsorted(t, report - 1e-9))
    return {'rms_error_v1': np.sqrt(np.mean(err[late, 4] ** 2)),
            'rms_error_v3': np.sqrt(np.mean(err[late, 5] ** 2)), 'anees': np.mean(nees),
            'anees_samples': len(nees), 'depth_max': truth[:, 1].max(),
            'glide_angle_deg_at_report': math.degrees(
                truth[k60, 2] - math.atan2(truth[k60, 5], truth[k60, 4]))}


def test_messages_in_any_order_give_the_rows_in_time_order(tmp_path):
    rows = _rows(400)
    rng = np.random.default_rng(1)
    w = TrajectoryWriter(tmp_path, lag=20)
    pending_max = 0
    for t_ns, truth, est, cov, cmd in rows:
        events = [('truth', truth), ('estimate', est), ('command', cmd)]
        rng.shuffle(events)
        for kind, value in events:
            if kind == 'truth':
                w.truth(t_ns, value)
            elif kind == 'estimate':
                w.estimate(t_ns, est * 0.0, cov)           # an earlier estimate of the stamp
                w.estimate(t_ns, value, cov)               # the last one wins
            else:
                w.command(t_ns, value)
        pending_max = max(pending_max, len(w._pending))
    assert pending_max <= 21                                # bounded: lag + the current one
    # Rows are on disk before the end (flushed), except the last ``lag``.
    assert len(read_csv_rows(tmp_path / 'trajectory.csv')) == 400 - 20
    summary = w.close()
    written = read_csv_rows(tmp_path / 'trajectory.csv')
    assert len(written) == 400 and summary['rows'] == 400 and summary['late_messages'] == 0
    for (t_ns, truth, est, cov, cmd), row in zip(rows, written):
        assert row[0] == f'{t_ns / NS:.9f}'
        assert [float(v) for v in row[1:12]] == truth.tolist()     # repr: exact
        assert [float(v) for v in row[12:23]] == est.tolist()
        assert [float(v) for v in row[23:26]] == cmd.tolist()
        assert [float(v) for v in row[26:]] == cov.reshape(-1).tolist()
    with open(tmp_path / 'trajectory.csv', newline='') as stream:
        assert next(csv.reader(stream)) == HEADER


def test_running_statistics_equal_the_batch_ones(tmp_path):
    rows = _rows(1200)
    w = TrajectoryWriter(tmp_path)
    for row in rows:
        w.row(*row)
    summary = w.close()
    expected = _batch_summary(rows)
    for key, value in expected.items():
        assert summary[key] == pytest.approx(value, rel=1e-12), key
    assert summary['t_end'] == pytest.approx(119.9) and summary['complete'] is True
    assert json.loads((tmp_path / 'summary.json').read_text()) == summary


def test_an_estimate_with_a_covariance_that_is_not_one_is_no_nees_sample(tmp_path):
    """The row of an estimate whose covariance is singular (zero: a foreign estimator on
    estimate/state) raised LinAlgError out of the running summary, and the monitor node
    died; an indefinite one gave a negative NEES. The row is written, the NEES sample
    skipped (counted) and taken from the next row; the rest of the summary is the batch
    one's over the same samples."""
    rows = _rows(1200)
    bad = {300: np.zeros((11, 11)), 321: -np.eye(11)}       # NEES samples (every 2 s)
    flown = [(t, truth, est, bad.get(k, cov), cmd)
             for k, (t, truth, est, cov, cmd) in enumerate(rows)]
    w = TrajectoryWriter(tmp_path)
    for row in flown:
        w.row(*row)
    summary = w.close()
    assert summary['anees_skipped'] == 2 and summary['rows'] == 1200
    expected = _batch_summary([rows[k] for k in range(1200) if k not in (300, 321)])
    assert summary['anees'] == pytest.approx(expected['anees'], rel=1e-12)
    assert summary['anees_samples'] == expected['anees_samples']
    written = read_csv_rows(tmp_path / 'trajectory.csv')
    assert [float(v) for v in written[300][26:]] == [0.0] * 121


def test_late_and_missing_messages(tmp_path):
    w = TrajectoryWriter(tmp_path, lag=2, max_lag=2)
    s = np.zeros(11)
    s[4] = 0.3
    w.estimate(0, s, np.eye(11))                # before its truth: kept
    for k in range(4):
        w.truth(k * STEP, s)
    w.estimate(0, s, np.eye(11))                # row 0 is written: late
    w.command(5 * STEP, [0.0, 0.0, 0.0])         # no truth ever: no row
    summary = w.close()
    rows = read_csv_rows(tmp_path / 'trajectory.csv')
    assert len(rows) == 4 and summary['late_messages'] == 1
    assert rows[0][12] == '0.0' and rows[1][12] == 'nan' and rows[1][23] == 'nan'


def test_a_subscription_that_matches_late_loses_nothing(tmp_path):
    """The estimates of the first 150 stamps arrive after 200 truths and commands (the
    monitor's estimate subscription matched its publisher later and gets the history): the
    rows wait for them, within ``max_lag``."""
    rows = _rows(300)
    w = TrajectoryWriter(tmp_path, lag=50, max_lag=1000)
    for t_ns, truth, est, cov, cmd in rows[:200]:
        w.truth(t_ns, truth)
        w.command(t_ns, cmd)
        if t_ns >= 150 * STEP:
            w.estimate(t_ns, est, cov)
    assert read_csv_rows(tmp_path / 'trajectory.csv') == []        # row 0 waits
    for t_ns, truth, est, cov, cmd in rows[:150]:
        w.estimate(t_ns, est, cov)
    assert len(read_csv_rows(tmp_path / 'trajectory.csv')) == 150
    for t_ns, truth, est, cov, cmd in rows[200:]:
        w.truth(t_ns, truth)
        w.estimate(t_ns, est, cov)
        w.command(t_ns, cmd)
    summary = w.close()
    written = read_csv_rows(tmp_path / 'trajectory.csv')
    assert summary['late_messages'] == 0 and len(written) == 300
    assert all('nan' not in row for row in written)


def test_the_summary_is_written_during_the_run(tmp_path):
    w = TrajectoryWriter(tmp_path, lag=0, summary_period=1.0)
    for t_ns, truth, est, cov, cmd in _rows(50):
        w.row(t_ns, truth, est, cov, cmd)
    w.poll(100.0)
    first = json.loads((tmp_path / 'summary.json').read_text())
    assert first['rows'] == 50 and first['complete'] is False
    w.row(50 * STEP, *_rows(51)[-1][1:])
    w.poll(100.5)                               # less than the period: not rewritten
    assert json.loads((tmp_path / 'summary.json').read_text())['rows'] == 50
    w.poll(101.0)
    assert json.loads((tmp_path / 'summary.json').read_text())['rows'] == 51
    assert not list(tmp_path.glob('*.tmp'))     # written atomically
    w.extra = {'wall_time': 2.0}
    assert w.close()['wall_time'] == 2.0


def test_without_a_folder_only_the_statistics_are_kept():
    w = TrajectoryWriter(None)
    for row in _rows(10):
        w.row(*row)
    w.poll(0.0)
    assert w.close()['rows'] == 10


def test_memory_stays_bounded_without_truths():
    w = TrajectoryWriter(None, lag=5, max_lag=10)
    for k in range(1000):
        w.estimate(k * STEP, np.zeros(11), np.eye(11))
    assert len(w._pending) <= 21 and w.late > 900
