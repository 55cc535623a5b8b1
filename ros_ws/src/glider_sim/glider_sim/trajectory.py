"""The outputs of a run, streamed: ``trajectory.csv`` and ``summary.json`` (no rclpy).

One CSV row per truth stamp: the true state, the last estimate of that stamp with its
covariance, and the command of that stamp (NaN where there is none). Rows are written as
they complete and flushed, and the summary statistics are running sums, so memory stays
bounded however long the run; ``summary.json`` is rewritten every ``summary_period`` seconds
of wall time and at :meth:`TrajectoryWriter.close`, so a run stopped in any way leaves a
readable summary of what was written.

The monitor node feeds :class:`TrajectoryWriter` from its subscriptions. The messages of a
stamp come in any order, and a subscription may match its publisher later than another (a
late-joining reader gets the history): a row is written once it has its truth, estimate
and command and ``lag`` newer truth stamps have been seen, or once ``max_lag`` newer ones
have (then with what it has), or at the end. The fast-time runner
(:mod:`glider_sim.fast_time`) writes complete rows directly with
:meth:`TrajectoryWriter.row`; both give the same files.
"""

import bisect
import csv
import json
import math
import os
from pathlib import Path
from typing import Optional

import numpy as np

NS = 1_000_000_000
STATE_FIELDS = ('x', 'z', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3', 'mb')
#: States in the NEES: the dynamic ones (x is not observable, z is measured directly).
NEES_STATES = STATE_FIELDS[2:]
_NEES_IDX = [STATE_FIELDS.index(n) for n in NEES_STATES]
N = len(STATE_FIELDS)
HEADER = (['t'] + [f'truth_{f}' for f in STATE_FIELDS] + [f'est_{f}' for f in STATE_FIELDS]
          + ['u1', 'u3', 'u4'] + [f'cov_{i}_{j}' for i in range(N) for j in range(N)])
_NAN_STATE = ['nan'] * N
_NAN_COMMAND = ['nan'] * 3
_NAN_COV = ['nan'] * (N * N)


def _glide(s):
    return math.degrees(s[2] - math.atan2(s[5], s[4])), math.hypot(s[4], s[5])


class RunningSummary:
    """The summary statistics of rows given in time order, in bounded memory.

    ``t_end``, ``depth_min``/``depth_max`` [m], ``glide_angle_deg`` and ``speed`` [m/s] at
    the end and at ``report_time``, ``rms_error_v1``/``rms_error_v3`` [m/s] after
    ``settle_time``, and ``anees``: the average NEES of the dynamic states over
    t >= ``settle_time``, sampled every ``nees_every`` seconds (``anees_samples``,
    ``anees_dof``); a sample whose covariance is not positive definite (singular, from a
    foreign estimator) is skipped, the next row sampled instead (``anees_skipped``).
    """

    def __init__(self, settle_time=30.0, report_time=60.0, nees_every=2.0):
        self.settle_time = float(settle_time)
        self.report_time = float(report_time)
        self.nees_every = float(nees_every)
        self.rows = 0
        self._last = None
        self._report = None
        self._depth = [math.inf, -math.inf]
        self._sq = [0.0, 0.0]
        self._settled = 0
        self._nees_sum = 0.0
        self._nees_n = 0
        self._nees_skipped = 0
        self._next_nees = None

    def add(self, t, truth, estimate=None, covariance=None):
        """One row: time [s], true state (11,), estimate (11,) and covariance (11, 11) or
        None."""
        self.rows += 1
        self._last = (t, truth)
        z = float(truth[1])
        self._depth[0] = min(self._depth[0], z)
        self._depth[1] = max(self._depth[1], z)
        if self._report is None and t >= self.report_time - 1e-9:
            self._report = (t, truth)
        if estimate is None or t < self.settle_time - 1e-9:
            return
        self._sq[0] += (float(truth[4]) - float(estimate[4])) ** 2
        self._sq[1] += (float(truth[5]) - float(estimate[5])) ** 2
        self._settled += 1
        if self._next_nees is None:
            self._next_nees = t
        if t + 1e-9 >= self._next_nees and covariance is not None:
            err = np.asarray(truth, dtype=float) - np.asarray(estimate, dtype=float)
            e = err[_NEES_IDX]
            P = np.asarray(covariance, dtype=float).reshape(N, N)[np.ix_(_NEES_IDX, _NEES_IDX)]
            try:
                np.linalg.cholesky(P)       # a singular P raised out of the monitor
            except np.linalg.LinAlgError:
                self._nees_skipped += 1
                return
            self._nees_sum += float(e @ np.linalg.solve(P, e))
            self._nees_n += 1
            self._next_nees = t + self.nees_every

    def result(self) -> dict:
        """The statistics so far ({} before the first row)."""
        if self._last is None:
            return {}
        t_end, s_end = self._last
        out = {'t_end': t_end, 'rows': self.rows, 'depth_min': self._depth[0],
               'depth_max': self._depth[1]}
        out['glide_angle_deg'], out['speed'] = _glide(s_end)
        if self._report is not None:
            out['report_time'] = self._report[0]
            out['glide_angle_deg_at_report'], out['speed_at_report'] = _glide(self._report[1])
        if self._settled:
            out['rms_error_v1'] = math.sqrt(self._sq[0] / self._settled)
            out['rms_error_v3'] = math.sqrt(self._sq[1] / self._settled)
            out['anees'] = self._nees_sum / self._nees_n if self._nees_n else math.nan
            out['anees_samples'] = self._nees_n
            out['anees_dof'] = len(_NEES_IDX)
            if self._nees_skipped:
                out['anees_skipped'] = self._nees_skipped
        return out


def _floats(values):
    """The values as a list of Python floats."""
    return np.asarray(values, dtype=float).reshape(-1).tolist()


def write_json(path, data):
    """Write ``data`` as JSON to ``path`` atomically (a temporary file, then a rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', encoding='utf-8') as stream:
        json.dump(data, stream, indent=2)
    os.replace(tmp, path)


class TrajectoryWriter:
    """Streams ``trajectory.csv`` and ``summary.json`` into ``out_dir`` (see the module
    docstring); with ``out_dir`` None it only keeps the summary statistics.

    Parameters
    ----------
    out_dir : path, optional
    settle_time, report_time, nees_every : float
        Of the :class:`RunningSummary` [s].
    lag : int
        A complete row is written once this many newer truth stamps were seen (a stamp may
        have several estimates: the last one wins).
    max_lag : int
        An incomplete row is written once this many newer truth stamps were seen (its
        missing estimate or command, if they come later, count as ``late_messages``); this
        bounds the memory.
    summary_period : float
        Wall time between rewrites of summary.json [s] (0: at every :meth:`poll`).
    flush_rows : int
        Flush the CSV every this many rows (1: each row, as the monitor does).
    """

    def __init__(self, out_dir=None, settle_time=30.0, report_time=60.0, nees_every=2.0,
                 lag=50, max_lag=3000, summary_period=1.0, flush_rows=1):
        self.summary = RunningSummary(settle_time, report_time, nees_every)
        self.lag = int(lag)
        self.max_lag = max(int(max_lag), self.lag)
        self.summary_period = float(summary_period)
        self.flush_rows = max(1, int(flush_rows))
        self.extra = {}                 # more keys for summary.json (wall time, rejections)
        self.late = 0                   # messages of stamps already written
        self.closed = False
        self._pending = {}              # t_ns -> [truth, estimate, covariance, command]
        self._truth_stamps = []         # pending stamps with a truth, in arrival order
        self._written_ns = None
        self._unflushed = 0
        self._summary_wall = None
        self.out_dir = None if out_dir is None else Path(out_dir)
        self._csv = None
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            self._csv = open(self.out_dir / 'trajectory.csv', 'w', newline='',
                             encoding='utf-8')
            csv.writer(self._csv).writerow(HEADER)
            self._csv.flush()

    # -- messages in any order (the monitor) ----------------------------------------------------
    def _slot(self, t_ns):
        if self._written_ns is not None and t_ns <= self._written_ns:
            self.late += 1
            return None
        slot = self._pending.get(t_ns)
        if slot is None:
            if len(self._pending) > 2 * self.max_lag:      # no truths come: bound memory
                for stamp in sorted(self._pending)[:self.max_lag]:
                    if self._pending[stamp][0] is None:
                        del self._pending[stamp]
                        self.late += 1
            slot = self._pending[t_ns] = [None, None, None, None]
        return slot

    def truth(self, t_ns: int, s):
        """The true state (11,) at ``t_ns``."""
        slot = self._slot(t_ns)
        if slot is None:
            return
        if slot[0] is None:
            bisect.insort(self._truth_stamps, t_ns)
        slot[0] = s
        self._emit_ready()

    def estimate(self, t_ns: int, s, P=None):
        """An estimate (11,) with its covariance (11, 11) at ``t_ns`` (the last one wins)."""
        slot = self._slot(t_ns)
        if slot is not None:
            slot[1], slot[2] = s, P
            self._emit_ready()

    def command(self, t_ns: int, u):
        """The command (3,) stamped ``t_ns`` (the last one wins)."""
        slot = self._slot(t_ns)
        if slot is not None:
            slot[3] = u
            self._emit_ready()

    def _emit_ready(self):
        stamps = self._truth_stamps
        while len(stamps) > self.lag:
            slot = self._pending[stamps[0]]
            complete = slot[1] is not None and slot[3] is not None
            if not complete and len(stamps) <= self.max_lag:
                return
            self._emit(stamps[0])
            stamps.pop(0)

    def _emit(self, t_ns):
        # The slot goes only once its row is written: a node interrupted in between (a
        # KeyboardInterrupt in a callback) still writes it at close.
        if self._written_ns is None or t_ns > self._written_ns:
            self.row(t_ns, *self._pending[t_ns])
        self._pending.pop(t_ns, None)
        for stamp in [k for k in self._pending if k < t_ns]:
            if self._pending[stamp][0] is None:         # no truth: never a row
                del self._pending[stamp]

    # -- complete rows in time order (fast time) --------------------------------------------------
    def row(self, t_ns: int, truth, estimate=None, covariance=None, command=None):
        """Write the row of stamp ``t_ns`` (later than the last one written)."""
        t = t_ns / NS
        truth = _floats(truth)
        estimate = None if estimate is None else _floats(estimate)
        if self._csv is not None:
            # The reprs of the floats (exact), comma-separated: what csv.writer writes for
            # them (no quoting is ever needed), at a fraction of its cost.
            line = ','.join([f'{t:.9f}', *map(repr, truth), *(
                _NAN_STATE if estimate is None else map(repr, estimate)), *(
                _NAN_COMMAND if command is None else map(repr, _floats(command))), *(
                _NAN_COV if covariance is None else map(repr, _floats(covariance)))])
            self._csv.write(line + '\r\n')
        self._written_ns = t_ns
        self.summary.add(t, truth, estimate, covariance)
        if self._csv is None:
            return
        self._unflushed += 1
        if self._unflushed >= self.flush_rows:
            self._csv.flush()
            self._unflushed = 0

    # -- outputs ------------------------------------------------------------------------------
    def result(self, final=False) -> dict:
        """summary.json's content: the statistics, ``late_messages``, ``complete`` (True
        once closed) and :attr:`extra`."""
        out = self.summary.result()
        out.update(self.extra)
        out['late_messages'] = self.late
        out['complete'] = bool(final)
        return out

    def poll(self, now_s: float):
        """Rewrite summary.json when ``summary_period`` of wall time has passed."""
        if self.out_dir is None:
            return
        if self._summary_wall is None or now_s - self._summary_wall >= self.summary_period:
            self._summary_wall = now_s
            self._csv.flush()
            write_json(self.out_dir / 'summary.json', self.result())

    def close(self) -> dict:
        """Write the rows still pending, flush, write the final summary.json; returns it."""
        if self.closed:
            return self.result(final=True)
        for t_ns in list(self._truth_stamps):
            self._emit(t_ns)
        self._truth_stamps = []
        self._pending.clear()
        self.closed = True
        summary = self.result(final=True)
        if self.out_dir is not None:
            self._csv.flush()
            self._csv.close()
            write_json(self.out_dir / 'summary.json', summary)
        return summary

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_csv_rows(path: os.PathLike, limit: Optional[int] = None):
    """The rows of a trajectory.csv as lists of strings (header excluded), for comparisons
    bit for bit (the values are ``repr`` of the floats)."""
    with open(path, newline='', encoding='utf-8') as stream:
        reader = csv.reader(stream)
        next(reader)
        return [r for k, r in enumerate(reader) if limit is None or k < limit]
