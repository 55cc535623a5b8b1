"""Benchmark: ``scripts/setup.sh`` run again on a set-up checkout.

Once the environment and the workspace are built, a rerun only checks its stamps (the
requirements' hash against ``.venv``'s, the sources' against the workspace's) and changes
nothing; the target is well under 30 s. ``scripts/bench.sh`` has just run ``setup.sh``, so
each timed rerun starts from an up-to-date checkout; a run that installs or builds anything
is an error, not a figure (tests/test_setup.py checks that a rerun changes nothing).
"""

import os
import subprocess
import time

from bench.benchlib import REPO, fmt, median, spread

#: Timed reruns by mode.
SIZES = {'full': 5, 'quick': 3, 'smoke': 1}


def rerun():
    """One rerun of setup.sh: its wall time [s]."""
    env = {k: v for k, v in os.environ.items() if k != 'GLIDER_SETUP_FORCE'}
    start = time.perf_counter()
    result = subprocess.run(['bash', str(REPO / 'scripts' / 'setup.sh')], env=env, cwd=REPO,
                            capture_output=True, text=True, stdin=subprocess.DEVNULL,
                            timeout=600)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise RuntimeError(f'setup.sh exited {result.returncode}: '
                           f'{(result.stderr or result.stdout).strip()[-500:]}')
    if ('Python environment up to date' not in result.stdout
            or 'workspace up to date' not in result.stdout):
        raise RuntimeError('setup.sh installed or built something on a rerun (sources changed '
                           'during the benchmark?): ' + result.stdout.strip()[-500:])
    return wall


def run(mode):
    walls = [rerun() for _ in range(SIZES[mode])]
    keys = {'setup_rerun_s': median(walls)}
    rows = [('setup: rerun of scripts/setup.sh', f'{keys["setup_rerun_s"]:.2f} s',
             f'target well under 30 s; median of {len(walls)}, range '
             f'{fmt(spread(walls)[0])}-{fmt(spread(walls)[1])} s')]
    notes = [f'setup: {len(walls)} rerun(s) of scripts/setup.sh on the checkout bench.sh has '
             'just set up (stamps checked, nothing installed or built).']
    return {'keys': keys, 'rows': rows, 'details': {'walls_s': walls}, 'notes': notes}
