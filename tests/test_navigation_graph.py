"""Navigation through the real node graph (issue 16): a one-waypoint mission with one
surfacing flown by the demo's waypoint graph (the Slocum in 3-D, the surface, the current,
GPS, the observer's navigation, heading control, the waypoint mission, the recorder), and
bad navigation input: each rejected or handled with a log line and counted, no node dying.
The whole box through the graph: tests/test_navigation_box.py (opt in, GLIDER_NAV_GRAPH)."""

import math
import re
import time

import numpy as np
import pytest

from glider_bringup import demo
from glider_bringup.launcher import NodeSpec
from test_graph_bad_input import wait_for_text

import navigation_figures as figures

#: One waypoint 250 m north, yos of 5-30 m surfacing after each: float, dive, climb,
#: surface (fixes, the DAC from the dive), dive again, the waypoint, the last climb.
SHORT_PLAN = """\
start_at_surface: true
surface: {depth: 0.5, time: 30.0, max_time: 600.0}
defaults: {capture_radius: 50.0, top_depth: 5.0, bottom_depth: 30.0, dive_angle: -26.0,
           climb_angle: 26.0, speed: 0.35, surface_every: 1}
waypoints:
  - {name: A, x: 250.0, y: 0.0}
"""
FREEBOARD = 0.107                           # the Slocum's hull radius (config/waypoints.yaml)


def waypoint_specs(out, plan, duration=3000.0, bag=True, sim=(), mission=()):
    """The demo's waypoint graph on ``plan`` (a path), with extra ``-p`` items."""
    specs = demo.specs(out, duration, 'estimate', mission='waypoints', bag=bag)
    for spec in specs:
        extra = {'simulator': sim, 'mission': (f'plan_file:={plan}', *mission)}.get(
            spec.executable, ())
        spec.args.extend(arg for item in extra for arg in ('-p', item))
    return specs


@pytest.mark.timeout(600)
def test_a_one_waypoint_mission_through_the_graph(launch, tmp_path):
    plan = tmp_path / 'plan.yaml'
    plan.write_text(SHORT_PLAN)
    out = tmp_path / 'run'
    out.mkdir()
    group = launch(*waypoint_specs(out, plan, sim=['sensors.position_fix.ttff:=20.0']),
                   ns='/glider', sim_time=True)
    start = time.monotonic()
    code = group.wait_for_exit('mission', timeout=500)     # it ends the run when done
    wall = time.monotonic() - start
    group.stop()
    assert code == 0 and group.stopped_cleanly, {
        n: group.output(n)[-3000:] for n in group.processes}
    log = group.output('mission')
    assert 'mission complete' in log and 'rejected' not in log
    reached = re.search(r'waypoint A reached at .* \(t = ([0-9.]+) s\)', log)
    assert reached, log[-3000:]
    t_reached = float(reached.group(1))

    bag = next(out.glob('*.mcap'))
    f = figures.bag_figures(bag, 0.35 * math.cos(math.radians(26.0)))
    t, pose = f['t'], f['pose']
    miss = math.hypot(*(pose[np.searchsorted(t, t_reached), :2] - (250.0, 0.0)))
    true = 0.15 / math.sqrt(2.0)                            # uniform: towards 045 deg
    hold = figures.heading_hold(t, f['psi'], f['psi_cmd'], figures.glides_of(f['legs'], t[-1]))
    steady = [h for h in hold if h is not None]
    rate = t[-1] / wall
    print(f'{t[-1]:.0f} s simulated in {wall:.1f} s wall ({rate:.0f}x real time); waypoint A '
          f'at {t_reached:.0f} s, true distance {miss:.1f} m; {len(f["fixes"])} fixes; DAC '
          f'{f["current"][-1].round(4).tolist()} (true {true:.4f}); min z {pose[:, 2].min():.3f}'
          f' m; heading: {len(steady)} of {len(hold)} glides steady, within '
          f'{math.degrees(max(h[0] for h in steady)):.2f} deg')
    assert miss <= 50.0
    # fixes came at the surface, and the DAC went out on estimate/current
    assert len(f['fixes']) and f['current_types'] == {'TwistWithCovarianceStamped'}
    assert f['current_frames'] == {'map_ned'}
    # The last dive's DAC: a gross check (sign, frame, units) of a 0.15 m/s current, within
    # 3 cm/s, with a standard deviation under 2 cm/s. One 5-30 m yo of ~5 min between fixes
    # of 2 m noise gives ~0.8 cm/s (measured errors 0.5-2.2 cm/s, the graph's 3-D runs differ
    # from run to run); the acceptance figure (2 cm/s after the second surfacing of the box's
    # 5-100 m yos) is tests/test_navigation_box.py's.
    error, std = np.abs(f['current'][-1] - true), f['current_std'][-1]
    print(f'DAC error {error.round(4).tolist()} m/s, its standard deviations '
          f'{std.round(4).tolist()} m/s')
    assert np.all(error < 0.03) and np.all(std < 0.02)
    assert pose[:, 2].min() >= -FREEBOARD
    # the heading held where the glides are steady (navigation_figures.heading_hold)
    assert steady and max(h[0] for h in steady) < math.radians(2.0)


@pytest.mark.timeout(300)
def test_bad_navigation_input_is_rejected_and_counted(launch, tmp_path, ros_node,
                                                      wait_until):
    """A GPS driver that reports fixes under water, a NaN fix, a current the glider cannot
    beat, and a plan with a waypoint out of range: each rejected or handled, logged and
    counted, and every node keeps running."""
    from glider_msgs.msg import PositionFix
    from glider_ros.qos import DATA_QOS

    plan = tmp_path / 'plan.yaml'
    plan.write_text(SHORT_PLAN)
    group = launch(*waypoint_specs(tmp_path, plan, bag=False, sim=[
        'sensors.position_fix.ttff:=20.0', 'sensors.position_fix.max_depth:=1000.0',
        'current.north:=[-0.4]', 'current.east:=[0.0]']), ns='/glider', sim_time=True)
    # 0.4 m/s against the 0.31 m/s the glide makes through the water: reported once the
    # surface drift has given the first current estimate; the glider flies on.
    wait_for_text(group, 'mission', 'cannot make way to A', timeout=120)
    wait_for_text(group, 'mission', 'rejected cannot make way (#1)')
    # The bad driver's fixes while the glider is under water.
    wait_for_text(group, 'observer', 'GPS does not work under water', timeout=120)
    assert re.search(r'rejected submerged fix \(#\d+\): fix at', group.output('observer'))
    # A NaN fix.
    node = ros_node('bad_gps')
    pub = node.create_publisher(PositionFix, '/glider/sensors/position_fix', DATA_QOS)
    wait_until(lambda: pub.get_subscription_count() >= 1, 10, message='no observer')
    pub.publish(PositionFix(x=math.nan, y=0.0, variance=4.0, variance_y=4.0))
    wait_for_text(group, 'observer', 'x=nan, y=0.0, variance=4.0, variance_y=4.0: need finite')
    for name, proc in group.processes.items():
        assert proc.returncode is None, (name, group.output(name)[-3000:])
    # A plan with a waypoint 200 km out: rejected at load, the node stays up idle.
    bad = tmp_path / 'far.yaml'
    bad.write_text('waypoints:\n  - {name: far, x: 200000.0, y: 0.0}\n')
    other = launch(NodeSpec('glider_control', 'mission', [
        '--ros-args', '-p', 'vehicle_file:=slocum', '-p', f'plan_file:={bad}']),
        ns='/elsewhere', sim_time=True)
    wait_for_text(other, 'mission', 'rejected plan (#1)')
    assert 'out of range' in other.output('mission')
    assert other.processes['mission'].returncode is None
