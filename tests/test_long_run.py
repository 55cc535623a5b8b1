"""A 20,000 s lockstep run through the demo's own command line completes with summary.json
and every row of the CSV (issue 11; the run the monitor used to lose at its stop).

Opt-in: ``GLIDER_LONG_RUN=1 ./scripts/test.sh tests/test_long_run.py`` (about 8 min at
40x real time on an idle 2-core machine, much longer under load); ``GLIDER_LONG_RUN=S``
runs S simulated seconds instead. The memory and wall-time-per-second goals of a long run
are measured by the benchmark (``python -m bench.run memory``), not here.
"""

import csv
import json
import os
import subprocess
import sys

import pytest

LONG_RUN = os.environ.get('GLIDER_LONG_RUN', '')
DURATION = 20000.0 if LONG_RUN in ('1', '') else float(LONG_RUN)

pytestmark = pytest.mark.skipif(not LONG_RUN, reason='opt-in: GLIDER_LONG_RUN=1 runs the '
                                '20,000 s lockstep run (about 8 min)')


@pytest.mark.timeout(7200)
def test_a_long_lockstep_demo_writes_its_summary_and_every_row(ros_env, ros_domain_id,
                                                               ros_workspace, tmp_path):
    out = tmp_path / 'run'
    proc = subprocess.run(
        [sys.executable, '-m', 'glider_bringup.demo', '--duration', repr(DURATION),
         '--no-bag', '--out', str(out), '--domain-id', str(ros_domain_id)],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    print(proc.stdout[-3000:])
    assert proc.returncode == 0, proc.stdout[-3000:]
    summary = json.loads((out / 'summary.json').read_text())
    steps = int(round(DURATION / 0.1))
    assert summary['complete'] is True
    assert summary['rows'] == steps + 1 and summary['t_end'] == pytest.approx(DURATION)
    with open(out / 'trajectory.csv', newline='') as stream:
        reader = csv.reader(stream)
        header = next(reader)
        k = header.index('t')
        rows = 0
        last = None
        for row in reader:
            assert len(row) == len(header)
            t = float(row[k])
            assert last is None or t == pytest.approx(last + 0.1, abs=1e-6)
            last, rows = t, rows + 1
    assert rows == steps + 1 and last == pytest.approx(DURATION)
    # Still on the commanded glide at the end (the section IV experiment: -30 deg, 0.3 m/s).
    assert abs(summary['glide_angle_deg'] + 30.0) < 0.5
    assert abs(summary['speed'] - 0.3) < 0.005
    print(f"{rows} rows, {summary['wall_time']:.0f} s wall, real-time factor "
          f"{summary['real_time_factor']:.1f}")
