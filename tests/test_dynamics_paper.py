"""Section IV on the nonlinear model: 45 deg down to 30 deg down by LQR switched on at 5 s."""

import math

import numpy as np
import pytest

from glider_dynamics import IX, GlideController, Vehicle, rogue, simulate, steady_glide
from glider_dynamics.paper import section4_experiment

from test_dynamics_vehicle import TEST_VEHICLE


@pytest.fixture(scope='module')
def run():
    return section4_experiment(rogue(), duration=120.0)


def test_converges_to_the_30_degree_glide_by_60_s(run):
    nonlinear, _, _ = run
    k = nonlinear.at(60.0)
    assert abs(math.degrees(nonlinear.glide_angle[k]) + 30.0) < 0.5
    assert abs(nonlinear.speed[k] - 0.30) < 0.005
    # and keeps converging: at 120 s it is within 0.05 deg and 0.5 mm/s.
    assert abs(math.degrees(nonlinear.glide_angle[-1]) + 30.0) < 0.05
    assert abs(nonlinear.speed[-1] - 0.30) < 0.0005


def test_holds_the_45_degree_glide_until_the_controller_starts(run):
    nonlinear, _, _ = run
    k = nonlinear.at(5.0)
    assert np.all(nonlinear.u[:k] == 0.0)
    assert np.allclose(np.degrees(nonlinear.glide_angle[:k + 1]), -45.0, atol=1e-6)


def test_linear_and_nonlinear_closed_loops_agree(run):
    """Figs. 9-10 overlay the linear and nonlinear runs; here they agree within 3 deg of
    glide angle and 2 cm/s of speed over a transient of about 23 deg and 9 cm/s."""
    nonlinear, linear, _ = run
    k = nonlinear.at(5.0)
    xi_nl, xi_lin = np.degrees(nonlinear.glide_angle[k:]), np.degrees(linear.glide_angle)
    assert np.ptp(xi_nl) > 20.0
    assert np.max(np.abs(xi_nl - xi_lin)) < 3.0
    assert np.max(np.abs(nonlinear.speed[k:] - linear.speed)) < 0.02
    late = linear.t >= 60.0
    assert np.max(np.abs(xi_nl[late] - xi_lin[late])) < 0.5
    for name in ('rp1', 'mb'):
        gap = np.max(np.abs(nonlinear.s[k:, IX[name]] - linear.s[:, IX[name]]))
        assert gap < 0.3 * np.ptp(nonlinear.s[k:, IX[name]])


def test_transient_shape(run):
    """The shape of Figs. 8-10: pitch rises from -41.6 deg past the new -23.7 deg and
    settles; the moving mass travels forward of its new position and back; all within
    ROGUE's travel."""
    nonlinear, _, controller = run
    v = rogue()
    theta = np.degrees(nonlinear.s[:, IX['theta']])
    assert theta.max() > -23.7 and abs(theta[-1] - math.degrees(controller.eq.theta)) < 0.05
    rp1 = nonlinear.s[:, IX['rp1']]
    assert rp1.min() < controller.eq.rp1 < rp1.max()
    lim = v.actuators
    assert lim.rp1_min < rp1.min() and rp1.max() < lim.rp1_max
    assert lim.rp3_min < nonlinear.s[:, IX['rp3']].min()
    assert nonlinear.s[:, IX['rp3']].max() < lim.rp3_max
    assert np.abs(nonlinear.u[:, 0]).max() < lim.u1_max


def test_converges_with_the_actuator_limits_enforced():
    nonlinear, _, _ = section4_experiment(rogue(), duration=60.0, limits=True)
    assert np.abs(nonlinear.u[:, 2]).max() == pytest.approx(rogue().actuators.u4_max)
    assert abs(math.degrees(nonlinear.glide_angle[-1]) + 30.0) < 0.5
    assert abs(nonlinear.speed[-1] - 0.30) < 0.005


@pytest.mark.parametrize('start', [30, 45])
def test_upward_glide_is_not_in_the_region_of_attraction(start):
    """The paper's remark, with ROGUE's pump rate limit: from an upward glide, the LQR for
    30 deg down loses the vehicle, which loops (pitch turns through more than 180 deg) and
    is not on the 30 deg glide two minutes later."""
    nonlinear, _, _ = section4_experiment(rogue(), duration=120.0, limits=True, start=start)
    theta = np.degrees(nonlinear.s[:, IX['theta']])
    assert np.ptp(theta) > 180.0
    assert abs(math.degrees(nonlinear.glide_angle[-1]) + 30.0) > 5.0


def test_with_an_unbounded_pump_the_30_degree_climb_is_recovered():
    """What happens without limits: the same LQR does bring the 30 deg climb to the 30 deg
    dive, asking a pump rate of more than 1 kg/s, twenty times ROGUE's limit."""
    nonlinear, _, _ = section4_experiment(rogue(), duration=120.0, start=30)
    assert abs(math.degrees(nonlinear.glide_angle[-1]) + 30.0) < 0.5
    assert np.abs(nonlinear.u[:, 2]).max() > 20 * rogue().actuators.u4_max


def test_another_vehicle_from_yaml():
    v = Vehicle.from_yaml(TEST_VEHICLE)
    target = steady_glide(v, math.radians(-30), speed=0.35)
    start = steady_glide(v, math.radians(-40), ballast=target.mb)
    controller = GlideController.design(v, target)
    traj = simulate(v, start.state(), controller, 200.0, dt=0.02, enable_time=5.0,
                    limits=True)
    assert abs(math.degrees(traj.glide_angle[-1]) + 30.0) < 0.5
    assert abs(traj.speed[-1] - 0.35) < 0.005
