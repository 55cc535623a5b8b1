"""``python -m glider_dynamics``: the design-analysis CLI."""

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from glider_dynamics import linearize, lqr, paper_glides, rogue, PAPER_Q, PAPER_R
from glider_dynamics.cli import main

from test_dynamics_vehicle import TEST_VEHICLE


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'glider_dynamics', *args],
                          capture_output=True, text=True, check=False, stdin=subprocess.DEVNULL)


def test_json_report_for_the_30_degree_glide():
    out = run_cli('equilibrium', '--glide-angle', '-30', '--speed', '0.3', '--lqr', '--json')
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    for key in ('theta_deg', 'alpha_deg', 'speed', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3',
                'mb', 'm0', 'open_loop_eigenvalues', 'ctrb_rank', 'obsv_rank_rp1_rp3_mb',
                'obsv_rank_theta_rp1_mb', 'lqr_gain', 'closed_loop_eigenvalues'):
        assert key in res
    assert res['theta_deg'] == pytest.approx(-23.74, abs=0.01)
    assert res['rp3'] == 0.04 and res['mb'] == pytest.approx(1.354, abs=1e-3)
    assert res['ctrb_rank'] == 10
    assert res['obsv_rank_rp1_rp3_mb'] == 9 and res['obsv_rank_theta_rp1_mb'] == 9
    K = np.array(res['lqr_gain'])
    assert K.shape == (3, 10)
    A, B = linearize(rogue(), paper_glides(rogue())[-30])
    assert np.allclose(K, lqr(A, B, PAPER_Q, PAPER_R)[0])
    assert all(re < 0 for re, _ in res['closed_loop_eigenvalues'])
    assert len(res['open_loop_eigenvalues']) == 10


def test_a_shipped_vehicle_by_name_and_a_reader_that_is_gone():
    """``equilibrium --vehicle slocum`` takes the shipped vehicle as ``spiral`` does (it
    said "slocum: No such file or directory"); a reader of the output that is gone
    (``| head``) ends the command quietly with 141 (it was ": Broken pipe", exit 2)."""
    from glider_dynamics.vehicle import shipped_vehicle
    out = run_cli('equilibrium', '--vehicle', 'slocum', '--glide-angle', '-30', '--speed',
                  '0.3', '--json')
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)['vehicle'] == shipped_vehicle('slocum').name
    proc = subprocess.Popen([sys.executable, '-m', 'glider_dynamics', 'equilibrium',
                             '--glide-angle', '-30', '--speed', '0.3', '--lqr'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)
    proc.stdout.close()                 # the reader is gone before the first line
    stderr = proc.stderr.read()
    assert proc.wait(timeout=120) == 141, stderr
    assert stderr == '', stderr


def test_discrete_design_and_ballast_form():
    out = run_cli('equilibrium', '--glide-angle', '-45', '--ballast', '1.3541', '--lqr',
                  '--period', '0.5', '--json')
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res['speed'] == pytest.approx(0.365, abs=1e-3)
    assert res['lqr_period'] == 0.5
    assert all(re < 0 for re, _ in res['closed_loop_eigenvalues'])    # s-plane values


def test_text_report_and_other_vehicle():
    out = run_cli('equilibrium', '--vehicle', TEST_VEHICLE, '--glide-angle', '35',
                  '--speed', '0.3', '--rp3', '0.02', '--lqr')
    assert out.returncode == 0, out.stderr
    assert 'Steady glide of testglider at xi = 35.00 deg' in out.stdout
    assert 'Controllability rank: 10 of 10' in out.stdout
    assert 'r_p3      2.000 cm' in out.stdout
    assert out.stdout.count('\n  u') == 3


@pytest.mark.parametrize('args, needle', [
    (['--glide-angle', '-10', '--speed', '0.3'], 'condition (41) fails'),
    (['--glide-angle', '-30', '--speed', '0'], 'speed must be > 0'),
    (['--glide-angle', '-30', '--ballast', '0.5'], 'cannot fly'),
    (['--glide-angle', '-30'], 'one of the arguments --speed --ballast is required'),
    (['--glide-angle', 'steep', '--speed', '0.3'], "invalid float value: 'steep'"),
    (['--glide-angle', '-30', '--speed', '0.3', '--period', '0.1'], '--period needs --lqr'),
    (['--glide-angle', '-30', '--speed', '0.3', '--lqr', '--period', '-1'],
     '--period must be > 0'),
    (['--glide-angle', '-30', '--speed', '0.3', '--lqr', '--period', 'inf'],
     '--period must be > 0 s and finite'),
    (['--glide-angle', '-30', '--speed', 'inf'], 'speed must be > 0 m/s and finite'),
    (['--vehicle', '/nonexistent.yaml', '--glide-angle', '-30', '--speed', '0.3'],
     'cannot read vehicle file'),
    (['--glide-angle', '-90', '--speed', '0.3', '--rp3', 'nan'], 'rp3 must be finite'),
])
def test_bad_input_one_line_exit_2(args, needle):
    out = run_cli('equilibrium', *args)
    assert out.returncode == 2
    assert out.stdout == ''
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], out.stderr


@pytest.mark.parametrize('args', [
    ['equilibrium', '--glide-angle', '-30', '--speed', '1e200'],
    ['equilibrium', '--glide-angle', '-30', '--ballast', '1e300'],
    ['equilibrium', '--glide-angle', '-30', '--speed', '0.3', '--rp3', '1e300'],
    ['spiral', '--radius', '20', '--glide-angle', '-30', '--speed', '1e300'],
    ['spiral', '--roll-mass-angle', '10', '--rp1', '1e300', '--ballast', '0.05'],
])
def test_huge_values_are_one_line_and_exit_2(args):
    """Values so far out of range that the model's arithmetic overflows: one line, no
    traceback and no numpy warnings."""
    out = run_cli(*args)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('glider_dynamics: error: '), out.stderr


@pytest.mark.parametrize('duration', ['1e300', '1e9'])
def test_reproduce_duration_beyond_an_hour_is_one_line_and_exit_2(tmp_path, duration):
    out = run_cli('reproduce', '--out', str(tmp_path / 'r'), '--duration', duration)
    assert out.returncode == 2
    assert out.stderr == ('glider_dynamics: error: --duration must be more than 5 s and at '
                          f'most 3600 s (got {float(duration)})\n')
    assert not (tmp_path / 'r').exists()


def test_bad_yaml_one_line_exit_2(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('m: 11.22\nm_h: [8\n')
    out = run_cli('equilibrium', '--vehicle', str(bad), '--glide-angle', '-30', '--speed', '1')
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert 'not valid YAML' in out.stderr
    bad.write_text(open(TEST_VEHICLE).read().replace('m_bar: 9.0', 'm_bar: 60.0'))
    out = run_cli('equilibrium', '--vehicle', str(bad), '--glide-angle', '-30', '--speed', '1')
    assert out.returncode == 2 and 'm_bar must be less than m' in out.stderr


def test_no_command_is_a_usage_error(capsys):
    assert main([]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_reproduce_writes_table_figures_and_csv(tmp_path):
    out = run_cli('reproduce', '--out', str(tmp_path), '--duration', '60')
    assert out.returncode == 0, out.stderr
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ['fig10_actuators.png', 'fig8_glide_path.png', 'fig9_states.png',
                     'section4.csv', 'spiral_glide_angle.png', 'spiral_radius.png',
                     'spiral_seawing.csv', 'table2.csv']
    for png in tmp_path.glob('*.png'):
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 10000
    rows = list(csv.DictReader(open(tmp_path / 'section4.csv')))
    assert float(rows[-1]['t']) == pytest.approx(60.0)
    assert abs(float(rows[-1]['xi_deg']) + 30) < 0.5
    assert rows[0]['lin_x'] == '' and rows[-1]['lin_x'] != ''
    table = {r['variable']: r for r in csv.DictReader(open(tmp_path / 'table2.csv'))}
    assert math.isclose(float(table['theta']['-30 computed']), -23.74, abs_tol=0.01)
    assert table['theta']['-30 paper'] == '-23.7'
