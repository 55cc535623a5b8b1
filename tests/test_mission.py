"""Sawtooth missions: plans, and the shipped plan flown by the real graph (with
ros_testing.SAWTOOTH_PLAN: 2 yos to 20 m)."""

import re
import subprocess
import sys

import numpy as np
import pytest

from glider_bringup import demo
from glider_control.mission import MissionCore, MissionPlanError, YoPlan
from glider_dynamics import IX, Vehicle, rogue
from test_dynamics_vehicle import TEST_VEHICLE
from ros_testing import SAWTOOTH_PLAN
from test_graph import glide_deg, read_trajectory, speed


# -- plans ------------------------------------------------------------------------------------
@pytest.mark.parametrize('change, match', [
    (dict(top_depth=30.0, bottom_depth=2.0), 'depth limits inverted'),
    (dict(top_depth=-1.0), 'top_depth must be >= 0'),
    (dict(yos=-1), 'yos must be a whole number >= 1'),
    (dict(yos=2.5), 'yos must be a whole number'),
    (dict(dive_angle=-10.0), r'dive_angle -10 deg: .*condition \(41\)'),
    (dict(climb_angle=-30.0), 'climb_angle > 0'),
    (dict(speed=0.0), 'speed must be > 0'),
    (dict(speed=2.0), 'outside the actuator limits'),
    (dict(depth=3.0), "unknown plan key 'depth'"),
    (dict(surface='yes'), 'surface must be true or false'),
    (dict(bottom_depth=10 ** 400), 'bottom_depth must be finite'),
    (dict(speed=1e300), 'at 1e[+]300 m/s: no glide'),        # was an OverflowError
])
def test_bad_plans_are_rejected_at_load(change, match):
    with pytest.raises(MissionPlanError, match=match):
        YoPlan.from_mapping(change, rogue())


def test_a_plan_of_any_number_of_yos_is_as_small_as_one_of_three(tmp_path):
    """``plan.yos`` of 2**63 - 1 (the largest ROS integer parameter): the mission listed
    its 2 yos + 1 legs at start (a MemoryError, or the machine's OOM killer; found by a
    parameter sweep); now each leg is computed from its index, the same legs as listed for
    a small plan, and the plan checker lists the first and the last ones."""
    from glider_control.config import MissionConfig
    huge = 2 ** 63 - 1
    core = MissionConfig.from_parameters({'plan.yos': huge, 'plan.bottom_depth': 10.0},
                                         strict=True).build()
    assert core.start()[:2] == ('dive', 1)
    assert core.update(10.0)[:2] == ('climb', 1)
    assert core.plan.leg_count == 2 * huge + 1
    assert core.plan.leg(2 * huge) == ('surface', huge)
    assert core.plan.leg(2 * huge - 1) == ('climb', huge)
    with pytest.raises(IndexError):
        core.plan.leg(2 * huge + 1)
    small = YoPlan.from_mapping({'yos': 3, 'surface': False}, rogue())
    assert [small.leg(i) for i in range(small.leg_count)] == [
        ('dive', 1), ('climb', 1), ('dive', 2), ('climb', 2), ('dive', 3), ('climb', 3)]
    path = tmp_path / 'huge.yaml'
    path.write_text(f'yos: {huge}\n')
    out = subprocess.run([sys.executable, '-m', 'glider_control.mission', str(path)],
                         capture_output=True, text=True, timeout=60)
    lines = out.stdout.splitlines()
    assert out.returncode == 0 and len(lines) == 41, out.stdout[-2000:] + out.stderr
    assert lines[:2] == ['yo 1: dive', 'yo 1: climb']
    assert lines[-4:] == [f'... ({2 * huge + 1} legs in all)', f'yo {huge}: dive',
                          f'yo {huge}: climb', f'yo {huge}: surface']


def test_plan_file_and_legs(tmp_path):
    path = tmp_path / 'plan.yaml'
    path.write_text('yos: 2\nbottom_depth: 10.0\n')
    plan = YoPlan.from_yaml(path, rogue())
    assert plan.legs() == [('dive', 1), ('climb', 1), ('dive', 2), ('climb', 2),
                           ('surface', 2)]
    core = MissionCore(plan)
    assert core.start()[0] == 'dive'
    assert core.update(9.9) is None
    assert core.update(10.0)[:2] == ('climb', 1)
    assert core.update(2.5) is None and core.update(1.9)[:2] == ('dive', 2)
    core.update(10.1)
    assert core.update(2.0)[:2] == ('surface', 2)
    assert core.update(0.29)[0] == 'done'
    path.write_text('yos: [3\n')
    with pytest.raises(MissionPlanError, match='not valid YAML'):
        YoPlan.from_yaml(path, rogue())
    # Nothing ROGUE-specific: the same plan checks against another vehicle.
    assert YoPlan.from_mapping({'speed': 0.35}, Vehicle.from_yaml(TEST_VEHICLE)).speed == 0.35


def test_plan_checker_cli(tmp_path):
    import subprocess
    import sys
    bad = tmp_path / 'bad.yaml'
    bad.write_text('top_depth: 30\nbottom_depth: 2\n')
    out = subprocess.run([sys.executable, '-m', 'glider_control.mission', str(bad)],
                         capture_output=True, text=True, check=False)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert 'depth limits inverted' in out.stderr


# -- the graph --------------------------------------------------------------------------------
#: The session's sawtooth is ~580 s of simulated time: under a minute of wall time on an idle
#: 2-core machine, more when it is shared.
LONG = pytest.mark.timeout(1200)
PLAN = dict(top=2.0, bottom=30.0, angle=30.0, speed=0.30)
#: Stated depth overshoot: the turn takes ~28 s at up to 80 % of the pump limit.
OVERSHOOT = 2.0


def legs_from(log):
    """[(t_start, name, yo)] from the mission log."""
    legs = [(0.0, 'dive', 1)]
    for m in re.finditer(r'yo (\d+): (\w+) at [-\d.]+ deg, [\d.]+ m/s at [\d.]+ m, '
                         r't = ([\d.]+) s', log):
        legs.append((float(m.group(3)), m.group(2), int(m.group(1))))
    return legs


def feedback_starts(log):
    return [float(t) for t in re.findall(r'feedback from t = ([\d.]+) s', log)]


def check_legs(t, truth, legs, feedback):
    """Steady part of each leg, from 30 s after the LQR is back to the leg's end: the glide
    angle and speed as 10 s running means (the path over 3 m of travel; instantaneous
    pitch jitters by 0.2-0.4 deg RMS, more on the climbs, where the open loop is unstable),
    and the largest instantaneous deviation, for the report."""
    report = []
    ends = [start for start, _, _ in legs[1:]] + [t[-1]]
    for (start, name, yo), end in zip(legs, ends):
        if name == 'surface':
            continue
        back = max([f for f in feedback if f <= end] + [start])
        m = (t >= back + 30.0) & (t < end)
        assert m.sum() > 300, (name, yo, back, end)
        target = -PLAN['angle'] if name == 'dive' else PLAN['angle']
        xi = np.convolve(glide_deg(truth[m]), np.ones(100) / 100, mode='valid')
        v = np.convolve(speed(truth[m]), np.ones(100) / 100, mode='valid')
        report.append((name, yo, np.abs(xi - target).max(), np.abs(v - PLAN['speed']).max(),
                       np.abs(glide_deg(truth[m]) - target).max()))
    return report


@pytest.fixture(scope='module')
def sawtooth(sawtooth_flight):
    """(exit code, logs, trajectory arrays) of the session's sawtooth through the graph
    (conftest.SAWTOOTH_PLAN: 2 yos to 20 m)."""
    code, logs, out, _ = sawtooth_flight
    return code, logs, read_trajectory(out / 'trajectory.csv')


@LONG
def test_sawtooth_completes_within_limits(sawtooth):
    code, logs, (t, truth, est, cov, cmd) = sawtooth
    yos, bottom = SAWTOOTH_PLAN['yos'], SAWTOOTH_PLAN['bottom_depth']
    assert code == 0 and f'mission complete: {yos} yos' in logs['mission']
    legs = legs_from(logs['mission'])
    expected = [(name, k) for k in range(1, yos + 1) for name in ('dive', 'climb')] + [
        ('surface', yos)]
    assert [(n, y) for _, n, y in legs] == expected
    report = check_legs(t, truth, legs, feedback_starts(logs['controller']))
    for name, yo, dxi, dv, raw in report:
        print(f'yo {yo} {name}: 10 s means: max |xi - cmd| {dxi:.2f} deg, max |V - cmd| '
              f'{dv * 1000:.1f} mm/s; instantaneous max |xi - cmd| {raw:.2f} deg')
        assert dxi < 1.0 and dv < 0.01
    z = truth[:, IX['z']]
    print(f'depth {z.min():.2f} .. {z.max():.2f} m')
    assert z.max() < bottom + OVERSHOOT
    on_yos = t < legs[-1][0]                   # before the last climb to the surface
    assert z[on_yos][t[on_yos] > legs[1][0]].min() > PLAN['top'] - OVERSHOOT
    lim = rogue().actuators
    answered = np.all(np.isfinite(cmd), axis=1)     # the last stamp may be unanswered
    assert answered.sum() >= len(cmd) - 1
    cmd = cmd[answered]
    assert np.all(np.abs(cmd[:, 0]) <= lim.u1_max) and np.all(np.abs(cmd[:, 1]) <= lim.u3_max)
    assert np.all(np.abs(cmd[:, 2]) <= lim.u4_max)
    # No travel stop hit while the mission flies. After "mission complete" the glider floats
    # at the surface, most buoyant: the pump runs to the tank's end by design (and the graph
    # flies on until the launch has stopped it, a wall-clock dependent time).
    done = re.search(rf'mission complete: {yos} yos at [\d.]+ m, t = ([\d.]+) s',
                     logs['mission'])
    assert done, logs['mission'][-2000:]
    flying = t <= float(done.group(1))
    for name, lo, hi in (('rp1', lim.rp1_min, lim.rp1_max), ('rp3', lim.rp3_min, lim.rp3_max),
                         ('mb', lim.mb_min, lim.mb_max)):
        values = truth[flying, IX[name]]
        assert lo < values.min() and values.max() < hi                  # no stop hit
    assert logs['controller'].count('transition to the') == 2 * yos - 1


@LONG
def test_gps_fix_at_the_surface_resets_x(sawtooth):
    _, logs, (t, truth, est, _, _) = sawtooth
    found = re.search(r'position fix at ([\d.]+) s: x reset from ([-\d.]+) m to ([-\d.]+) m',
                      logs['observer'])
    assert found, logs['observer'][-2000:]
    t_fix = float(found.group(1))
    k = int(np.searchsorted(t, t_fix))
    assert truth[k, IX['z']] <= 0.5 + 1e-6          # only near the surface
    # After the fix the estimate is the fix (2 m GPS noise), not the dead reckoning.
    assert abs(est[k + 2, IX['x']] - float(found.group(3))) < 0.1
    assert abs(est[k + 2, IX['x']] - truth[k + 2, IX['x']]) < 3 * 2.0


def test_a_bad_plan_keeps_the_node_up(launch, tmp_path, ros_node, wait_until):
    bad = tmp_path / 'plan.yaml'
    bad.write_text('top_depth: 30.0\nbottom_depth: 2.0\n')
    group = launch(demo.launcher.NodeSpec('glider_control', 'mission',
                                          ['--ros-args', '-p', f'plan_file:={bad}']),
                   ns='/glider')
    node = ros_node('plan_checker')
    wait_until(lambda: 'rejected plan (#1): depth limits inverted' in group.output('mission'),
               15, message='no rejection logged')
    wait_until(lambda: node.count_publishers('/glider/control/glide_path') == 1, 15)
    assert group.running() == ['mission']
