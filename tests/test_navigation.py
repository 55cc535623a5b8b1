"""Navigation (issue 16) and the 3-D simulator (issue 15): the sea surface, GPS at the
surface, the current field, the navigator's dead reckoning and current estimate, heading
gains from the 3-D linearization, waypoint plans, and the box mission in fast time."""

import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

from glider_control.config import MissionConfig
from glider_control.heading import design_heading_gains, lateral_model, turn_gain
from glider_control.waypoints import (
    WaypointMission, WaypointPlan, WaypointPlanError, great_circle, project, unproject)
from glider_dynamics import steady_glide
from glider_dynamics.model3d import (
    GliderModel3D, embed_planar, quaternion_from_euler, roll_pitch_heading, rotation_matrix)
from glider_dynamics.model import IX
from glider_dynamics.surface import HullSurface, MassHold, SurfaceGliderModel, floating_state
from glider_dynamics.vehicle import shipped_vehicle
from glider_estimator.navigation import LateFixError, NavigationConfig, NavigationError
from glider_msgs.msg import ActuatorCommand
from glider_ros.conversions import BadMessageError, command_to_msg, msg_to_hold
from glider_ros.config import ConfigError
from glider_sim import fast_time
from glider_sim.config import SimulatorConfig

import navigation_figures as figures

SLOCUM = shipped_vehicle('slocum')
RATES = {f'sensors.{n}.rate': 2.0 for n in ('pitch', 'moving_mass', 'ballast', 'depth',
                                            'heading', 'roll')}


# -- the surface -------------------------------------------------------------------------------
def test_the_hull_floats_where_its_displaced_mass_carries_it():
    surface = HullSurface(0.107)
    assert surface.submerged_fraction(0.2) == 1.0 and surface.submerged_fraction(-0.2) == 0.0
    assert surface.submerged_fraction(0.0) == pytest.approx(0.5)
    z = surface.floating_depth(SLOCUM, SLOCUM.actuators.mb_min)
    carried = (SLOCUM.m_h + SLOCUM.m_bar + SLOCUM.actuators.mb_min) / SLOCUM.m
    assert surface.submerged_fraction(z) == pytest.approx(carried, abs=1e-12)
    assert 0.0 < z < surface.hull_radius


def _hull_by_quadrature(surface, z, roll, pitch):
    """The displaced mass and its first moment by numerical integration over the hull's
    slices (scipy.integrate.quad along the axis of quad across each slice's chord), for the
    independent answer: a point at body (xi, y, w) of the cylinder is at depth z + zeta .
    (xi, y, w)."""
    from scipy.integrate import quad
    r, length = surface.hull_radius, surface.hull_length(SLOCUM)
    zeta = rotation_matrix(quaternion_from_euler(roll, pitch, 0.7))[2]
    rho = SLOCUM.m / (math.pi * r * r * length)
    # in each slice, the unit vector n across the axis along zeta's part in the slice plane
    ct = math.hypot(zeta[1], zeta[2])
    n = np.array([0.0, zeta[1], zeta[2]]) / ct
    out = np.zeros(4)
    for j, weight in enumerate((lambda xi, e: 1.0, lambda xi, e: xi, lambda xi, e: e)):
        def slice_integral(xi):
            d = (z + zeta[0] * xi) / ct           # the centre's distance below the water line
            lo = max(-r, -d)                    # e along n: submerged where e > -d
            if lo >= r:
                return 0.0
            return quad(lambda e: weight(xi, e) * 2.0 * math.sqrt(max(r * r - e * e, 0.0)),
                        lo, r, epsabs=1e-13)[0]
        half = 0.5 * length
        cuts = sorted(c for c in ((-r * ct - z) / zeta[0], (r * ct - z) / zeta[0])
                      if -half < c < half) if zeta[0] else []
        value = quad(slice_integral, -half, half, points=cuts or None, epsabs=1e-12,
                     limit=200)[0]
        out[j] = rho * value
    return out[0], out[1], out[2] * n[1], out[2] * n[2]


@pytest.mark.parametrize('z, roll, pitch', [
    (0.063, 0.0, 0.0), (0.063, 0.0, 0.03), (0.0, 0.4, -0.2), (0.1, 1.0, 0.5),
    (-0.05, 0.0, -0.45), (0.3, 0.0, 0.45), (0.02, 0.2, 1e-7)])
def test_hull_hydrostatics_match_integration_over_the_slices(z, roll, pitch):
    """The closed form of the submerged hull's displaced mass and first moment against
    quadrature over its slices, awash, tilted and rolled (the level and nearly level
    branches too)."""
    surface = HullSurface(0.107)
    zeta = rotation_matrix(quaternion_from_euler(roll, pitch, 0.7))[2]
    got = surface.hydrostatics(SLOCUM)(z, *zeta)
    want = _hull_by_quadrature(surface, z, roll, pitch)
    assert got[0] == pytest.approx(want[0], rel=1e-8)
    assert np.abs(np.array(got[1:]) - want[1:]).max() < 1e-8 * SLOCUM.m * 0.1
    assert surface.hydrostatics(SLOCUM)(0.5, *zeta) == (SLOCUM.m, 0.0, 0.0, 0.0)


def test_floating_pitch_period_is_the_waterplane_one():
    """Small pitch oscillations of the floating Slocum (3-D model, moving mass held by its
    servo, no water damping) against the textbook restoring moment of a waterplane:
    ``C = rho g I_T - g m a + m_bar g r_p3`` (I_T = b L^3 / 12 the waterplane's second
    moment about the pitch axis, b its breadth, a the submerged centroid's depth below the
    axis), ``T = 2 pi sqrt(J / C)`` with J the pitch inertia of the body and the held mass,
    its surge coupling removed."""
    surface = HullSurface(0.107)
    mb = SLOCUM.actuators.mb_min
    z = surface.floating_depth(SLOCUM, mb)
    r, length, rho = surface.hull_radius, surface.hull_length(SLOCUM), surface.density
    b = 2.0 * math.sqrt(r * r - z * z)
    area = r * r * (math.acos(-z / r) + z / r * math.sqrt(1 - (z / r) ** 2))
    a = 2.0 / 3.0 * (r * r - z * z) ** 1.5 / area
    m = rho * area * length
    r3 = SLOCUM.actuators.rp3_nominal
    g = SLOCUM.g
    C = rho * g * b * length ** 3 / 12.0 - g * m * a + SLOCUM.m_bar * g * r3
    M1 = SLOCUM.m_h + mb + SLOCUM.m_f1 + SLOCUM.m_bar
    J = SLOCUM.J2 + SLOCUM.m_bar * r3 ** 2 - (SLOCUM.m_bar * r3) ** 2 / M1
    period = 2.0 * math.pi * math.sqrt(J / C)
    model = GliderModel3D(SLOCUM, hydrostatics=surface.hydrostatics(SLOCUM),
                          hydrodynamics=False)
    s = embed_planar(floating_state(SLOCUM, surface))
    s[3:7] = quaternion_from_euler(0.0, math.radians(0.05), 0.0)
    s[16:19] = SLOCUM.m_bar * np.cross(s[7:10], s[13:16])        # the mass at rest
    servo = model.servo(0.0)
    dt, pitch = 0.005, []
    for _ in range(2000):                                         # 10 s
        s = model.step(s, np.zeros(5), dt, servo)
        pitch.append(roll_pitch_heading(s)[1])
    pitch = np.array(pitch)
    up = np.nonzero((pitch[:-1] < 0.0) & (pitch[1:] >= 0.0))[0]
    t_up = (up + pitch[up] / (pitch[up] - pitch[up + 1])) * dt   # upward zero crossings
    measured = np.diff(t_up).mean()
    print(f'floating pitch period {measured:.4f} s, waterplane {period:.4f} s (C {C:.1f} '
          f'N m/rad, I_T {b * length ** 3 / 12:.4f} m^4)')
    assert measured == pytest.approx(period, rel=0.003)


def _float_servo_spectral_radius(servo_frequency):
    """Spectral radius of the sampled loop of the floating Slocum (the planar surface model's
    linearization at the float, ZOH at the waypoint mission's 0.5 s period) with the
    controller's float command, its gain by central differences of the controller itself;
    without the exact integrators (eigenvalue 1: x, which nothing feeds back)."""
    from scipy.linalg import expm
    flight = fast_time.load_flight('waypoints', overrides=[
        f'controller:float.servo_frequency:={servo_frequency}', 'controller:float.hold:=false'])
    ctl = flight.controller.build()
    surface = HullSurface(0.107)
    s0 = floating_state(SLOCUM, surface)
    ctl.set_float()
    t_ns = 10 ** 12                                      # long after the float hold began
    ctl.command(0, s0)
    K = np.zeros((3, 11))
    for j in range(11):
        e = np.zeros(11)
        e[j] = 1e-6
        K[:, j] = (ctl.command(t_ns, s0 + e)[0] - ctl.command(t_ns, s0 - e)[0]) / 2e-6
    A, B = SurfaceGliderModel(SLOCUM, surface).jacobian(s0, np.zeros(3))
    M = np.zeros((14, 14))
    M[:11, :11], M[:11, 11:] = A, B
    E = expm(M * ctl.period)
    eig = np.linalg.eigvals(E[:11, :11] + E[:11, 11:] @ K)
    return float(np.abs(eig[np.abs(eig - 1.0) > 1e-6]).max())


def test_the_sampled_float_servo_is_unstable_about_the_level_float():
    """The open defect (docs/navigation.md), measured: floating, the hull's pitch is in the
    moving-mass servo's loop, and sampled at the box's 0.5 s period the shipped 1 rad/s
    servo makes the level float unstable (0.5 rad/s would be stable in the small, but not
    for the disturbances a dive's end brings: that is not shipped)."""
    ctl = fast_time.load_flight('waypoints').controller
    assert ctl.float_servo_frequency == 0.0 and ctl.servo_frequency == 1.0    # the same
    small, shipped = _float_servo_spectral_radius(0.5), _float_servo_spectral_radius(1.0)
    print(f'spectral radius: 0.5 rad/s {small:.4f}, 1 rad/s {shipped:.4f}')
    assert small < 0.99 and shipped > 1.0


# -- the float hold: the vehicle's own servo holds the moving mass while floating -----------
def test_the_planar_mass_hold_obeys_its_servo_law():
    """The held model's relative accelerations of the mass, from its derivatives through
    (25)-(29) (d/dt of ``p1 / m_bar - v1 - r3 w``, ``p3 / m_bar - v3 + r1 w``), are the
    servo's ``-omega^2 (r - target) - 2 zeta omega dr/dt``; the Jacobian of the held model
    (central differences) has no u1, u3 columns and matches the derivatives' slopes."""
    for waterplane in (False, True):
        model = SurfaceGliderModel(SLOCUM, HullSurface(0.107, waterplane=waterplane))
        hold = MassHold.of(SLOCUM, 0.012, 0.05)
        assert (hold.omega, hold.zeta) == (SLOCUM.three_d.servo_omega,
                                           SLOCUM.three_d.servo_zeta)
        s = floating_state(SLOCUM, model.surface) + np.array(
            [0, 0.02, 0.3, 0.05, 0.03, -0.01, -0.02, 0.0005, 0.2, -0.1, 0.0])
        f = hold.derivatives(model, s, 0.002)
        full = model._rhs(s.tolist(), *hold.forces(model, s.tolist(), 0.002), 0.002)
        assert np.allclose(f, full, rtol=1e-12, atol=1e-15)   # the inputs enter affinely
        w, r1, r3 = s[IX['omega2']], s[IX['rp1']], s[IX['rp3']]
        dr1, dr3 = f[IX['rp1']], f[IX['rp3']]
        m_bar = SLOCUM.m_bar
        a1 = f[IX['pp1']] / m_bar - f[IX['v1']] - dr3 * w - r3 * f[IX['omega2']]
        a3 = f[IX['pp3']] / m_bar - f[IX['v3']] + dr1 * w + r1 * f[IX['omega2']]
        kp, kd = hold.omega ** 2, 2 * hold.zeta * hold.omega
        assert a1 == pytest.approx(-kp * (r1 - 0.012) - kd * dr1, rel=1e-12, abs=1e-15)
        assert a3 == pytest.approx(-kp * (r3 - 0.05) - kd * dr3, rel=1e-12, abs=1e-15)
        A, B = hold.jacobian(model, s, [5.0, -5.0, 0.002])
        assert not B[:, :2].any() and B[IX['mb'], 2] == 1.0
        e = np.zeros(11)
        e[IX['theta']] = 1e-4
        slope = (hold.derivatives(model, s + e, 0.002) - hold.derivatives(model, s - e, 0.002)) \
            / 2e-4
        assert np.abs(A[:, IX['theta']] - slope).max() < 1e-5 * np.abs(slope).max()


def _static_float(waterplane, rp1, rp3):
    """The float's depth and pitch from the hydrostatic balance alone (scipy): the weight
    carried by the displaced water, and the moving mass's moment about the CB balanced by
    the buoyancy's (``m_bar (rp1 cos th + rp3 sin th) = h1 cos th + h3 sin th``, zero without
    the waterplane: ``th = atan2(-rp1, rp3)``)."""
    from scipy.optimize import fsolve
    model = SurfaceGliderModel(SLOCUM, HullSurface(0.107, waterplane=waterplane))
    weight = SLOCUM.m_h + SLOCUM.m_bar + SLOCUM.actuators.mb_min

    def balance(v):
        m, moment = model.buoyancy_moment(v[0], v[1])
        return [m - weight, SLOCUM.m_bar * SLOCUM.g * (rp1 * math.cos(v[1])
                                                       + rp3 * math.sin(v[1])) - moment]
    z, th = fsolve(balance, [0.05, math.atan2(-rp1, rp3)], xtol=1e-13)
    assert np.abs(balance([z, th])).max() < 1e-9
    return z, th


@pytest.mark.parametrize('model, waterplane', [('2d', False), ('2d', True), ('3d', False),
                                               ('3d', True)])
def test_a_floating_glider_settles_with_its_mass_held(model, waterplane):
    """The simulator's float hold (``set_mass_hold``, the command's HOLD): the Slocum
    floating at its most buoyant, its mass driven by 4 N for 20 s (the hull tumbles), then
    held at rp1 = 12 mm by the plant's own servo: pitch and r_p1 converge to the static
    float of the hydrostatic balance (:func:`_static_float`), in 2-D and 3-D, with the
    waterplane and without."""
    rp1, rp3 = 0.012, SLOCUM.actuators.rp3_nominal
    z_s, th_s = _static_float(waterplane, rp1, rp3)
    cfg = SimulatorConfig.from_parameters(dict(RATES, **{
        'model': model, 'vehicle_file': 'slocum', 'initial.float': True,
        'surface.enabled': True, 'surface.hull_radius': 0.107,
        'surface.waterplane': waterplane, 'step': 0.5, 'substep': 0.1}), strict=True)
    core = cfg.build()
    core.set_command([4.0, 0.0, 0.0])
    pitch = []
    for k in range(800):                    # 400 s
        if k == 40:
            core.set_command([0.0, 0.0, 0.0])
            core.set_mass_hold((rp1, rp3))
        core.advance()
        pitch.append(core.state[IX['theta']])
    pitch = np.array(pitch)
    s = core.state
    print(f'{model}, waterplane {waterplane}: peak pitch {math.degrees(np.abs(pitch).max()):.1f}'
          f' deg; last 100 s {math.degrees(pitch[-200:].min()):.3f} .. '
          f'{math.degrees(pitch[-200:].max()):.3f} deg against the static '
          f'{math.degrees(th_s):.3f} deg; rp1 {s[IX["rp1"]] * 1000:.4f} mm; z {s[1]:.4f} '
          f'against {z_s:.4f} m')
    assert np.abs(pitch[:40]).max() > math.radians(20.0)           # the kick tumbled it
    assert np.abs(pitch[-200:] - th_s).max() < math.radians(0.05)
    assert s[IX['rp1']] == pytest.approx(rp1, abs=1e-5)
    assert s[IX['z']] == pytest.approx(z_s, abs=2e-3)
    assert abs(s[IX['omega2']]) < 1e-4 and np.abs(s[IX['v1']:IX['v3'] + 1]).max() < 1e-3


def test_the_held_float_is_stable_where_the_sampled_servo_is_not():
    """The linearization of the floating Slocum with its mass held by its own servo (the
    planar surface model, :meth:`MassHold.jacobian`) has every mode decaying (but x and mb,
    which nothing feeds back): the loop is the plant's, continuous, so the 0.5 s control
    period does not enter (the sampled servo's is unstable: the test above)."""
    for waterplane in (False, True):
        surface = HullSurface(0.107, waterplane=waterplane)
        s0 = floating_state(SLOCUM, surface)
        model = SurfaceGliderModel(SLOCUM, surface)
        A, _ = MassHold.of(SLOCUM, 0.0, s0[IX['rp3']]).jacobian(model, s0, np.zeros(3))
        eig = np.linalg.eigvals(A)
        moving = eig[np.abs(eig) > 1e-7]
        print(f'waterplane {waterplane}: slowest held mode {moving.real.max():.4f} /s')
        assert len(moving) == 9 and moving.real.max() < -0.01


def test_the_observer_models_the_hold():
    """The extended observer (the box's) takes the command's hold as its process input: its
    prediction alone, from a tumbling estimate, settles at the static float."""
    obs = fast_time.load_flight('waypoints').observer.build()
    x = obs.x
    x[IX['theta']], x[IX['omega2']], x[IX['rp1']] = 0.8, 0.2, -0.03
    obs.restore(0, x, obs.P)
    obs.set_input(0, np.zeros(3), (0.01, x[IX['rp3']]))
    for k in range(1, 601):                         # 300 s, predicted only
        obs.predict_to(k * 500_000_000)
    _, th_s = _static_float(False, 0.01, x[IX['rp3']])
    assert obs.x[IX['theta']] == pytest.approx(th_s, abs=1e-3)
    assert obs.x[IX['rp1']] == pytest.approx(0.01, abs=1e-5)


def test_the_observers_prediction_takes_the_plants_min_step():
    """The box's extended observer predicts as its plant integrates: with the step raised to
    the plant's ``min_step`` (min(0.1 s, noise_period); SurfaceGliderModel.integrate), not at
    the simulator's 0.02 s. The same prediction at 0.02 s differs, by the RK4 error only."""
    obs = fast_time.load_flight('waypoints').observer.build()
    plant = obs._plant
    assert plant.min_step == pytest.approx(0.1)
    x, u = obs.x, np.array([0.0, 0.0, 1e-4])
    obs.set_input(0, u)
    obs.predict_to(500_000_000)                     # 0.5 s: 5 steps of 0.1 s
    assert np.array_equal(obs.x, plant.integrate(x, u, 0.5, 0.02))
    fine = np.array(plant._rk4_stepwise(x.tolist(), *u.tolist(), 0.02, 25))
    assert not np.array_equal(obs.x, fine) and np.allclose(obs.x, fine, rtol=0, atol=1e-8)


def test_the_command_carries_the_mass_hold():
    msg = command_to_msg([0.0, 0.0, -0.002], 5, 'base_link_frd', hold=(0.01, 0.05))
    assert msg.mass_mode == ActuatorCommand.HOLD and msg_to_hold(msg) == (0.01, 0.05)
    assert msg_to_hold(command_to_msg([0.1, 0.0, 0.0], 5, 'base_link_frd')) is None
    bad = command_to_msg([0.0, 0.0, 0.0], 5, 'base_link_frd', hold=(math.nan, 0.05))
    with pytest.raises(BadMessageError, match='not finite'):
        msg_to_hold(bad)
    bad.mass_mode = 7
    with pytest.raises(BadMessageError, match='unknown mass_mode'):
        msg_to_hold(bad)


def test_the_controller_floats_with_the_mass_held():
    """Floating, the controller's command is the pump's alone and carries the hold at
    (float.rp1, the glide path's rp3); a glide path ends it; ``float.hold:=false`` keeps the
    sampled servo (u1 from the controller, no hold)."""
    flight = fast_time.load_flight('waypoints', overrides=['controller:float.rp1:=0.01'])
    ctl = flight.controller.build()
    s = floating_state(SLOCUM, HullSurface(0.107))
    ctl.set_float()
    s[IX['mb']] += 0.05
    ctl.command(0, s)
    u, mode = ctl.command(5 * 10 ** 9, s)            # the pump on its profile to mb_min
    assert mode == 'float' and u[0] == 0.0 and u[1] == 0.0 and u[2] < 0.0
    assert ctl.hold == (0.01, ctl.eq.rp3)
    ctl.set_glide_path(-0.45, 0.35, ctl.eq.rp3)
    ctl.command(10 ** 9, s)
    assert ctl.hold is None
    sampled = fast_time.load_flight('waypoints', overrides=[
        'controller:float.hold:=false', 'controller:float.rp1:=0.01']).controller.build()
    sampled.set_float()
    sampled.command(0, s)
    u, _ = sampled.command(5 * 10 ** 9, s)
    assert sampled.hold is None and u[0] != 0.0 and u[2] < 0.0


@pytest.mark.parametrize('waterplane', [True, False])
def test_surface_model_jacobian_matches_central_differences(waterplane):
    surface = HullSurface(0.107, waterplane=waterplane)
    model = SurfaceGliderModel(SLOCUM, surface)
    u = np.array([0.3, -0.2, 0.001])
    for s in (floating_state(SLOCUM, surface) + np.array([0, 0.05, 0.1, 0.01, 0.02, 0.01, 0.01,
                                                          0, 0.1, 0.05, 0.05]),
              steady_glide(SLOCUM, 0.4, speed=0.3).state(z=0.05)):
        A, _ = model.jacobian(s, u)
        An = np.zeros_like(A)
        for j in range(11):
            e = np.zeros(11)
            e[j] = 1e-6
            An[:, j] = (model.derivatives(s + e, u) - model.derivatives(s - e, u)) / 2e-6
        assert np.abs(A - An).max() < 1e-7 * max(1.0, np.abs(A).max())


def test_deep_water_is_bitwise_the_planar_model():
    s = steady_glide(SLOCUM, -0.45, speed=0.35).state(z=50.0)
    from glider_dynamics import GliderModel
    a = GliderModel(SLOCUM).integrate(s, [0.1, 0.0, 0.001], 10.0, 0.02)
    b = SurfaceGliderModel(SLOCUM, HullSurface(0.107)).integrate(s, [0.1, 0.0, 0.001],
                                                                 10.0, 0.02)
    assert np.array_equal(a, b)


def test_sawtooth_stays_in_the_water_after_mission_complete(tmp_path):
    """A 1-yo sawtooth with the surface: the glider floats after "mission complete" (5 min)
    and never rises above -freeboard."""
    plan = tmp_path / 'plan.yaml'
    plan.write_text('yos: 1\n')
    flight = fast_time.load_flight('sawtooth', overrides=[
        f'mission:plan_file:={plan}', 'simulator:surface.enabled:=true',
        'simulator:surface.hull_radius:=0.08', 'observer:surface.enabled:=true',
        'observer:surface.hull_radius:=0.08'])
    run = fast_time.fly(flight, duration=3000.0, after=300.0)
    assert run.done and run.lost is None
    z = run.truth[:, 1]
    done = next(t for t, name, _ in run.legs if name == 'done')
    after = run.t > done + 100.0
    print(f'min z {z.min():.4f} m (freeboard 0.08 m); after done: z {z[after].min():.3f} .. '
          f'{z[after].max():.3f} m, |w| max {np.abs(np.diff(z[after])).max() / 0.1:.4f} m/s')
    assert z.min() >= -0.08
    assert ('float' in [m for _, m in run.modes])
    assert np.ptp(z[after]) < 0.05 and z[after].max() < 0.08 + 0.05   # floating there


# -- GPS, current field, 3-D core --------------------------------------------------------------
def test_gps_only_at_the_surface_after_the_time_to_first_fix():
    cfg = SimulatorConfig.from_parameters(dict(RATES, **{
        'model': '3d', 'vehicle_file': 'slocum', 'initial.float': True, 'surface.enabled': True,
        'surface.hull_radius': 0.107, 'step': 0.5, 'substep': 0.1,
        'sensors.position_fix.ttff': 30.0}), strict=True)
    core = cfg.build()
    times = []
    for _ in range(120):
        core.advance()
        if core.position_fix() is not None:
            times.append(core.t)
    # surfaced (first polled) at 0.5 s: the first fix 30 s later, on the 1 Hz grid
    assert times[0] == 31.0 and np.allclose(np.diff(times), 1.0) and times[-1] == 60.0
    deep = SimulatorConfig.from_parameters(dict(RATES, **{
        'model': '3d', 'vehicle_file': 'slocum', 'initial.z': 20.0, 'initial.glide_angle':
        -26.0, 'initial.speed': 0.35, 'step': 0.5, 'substep': 0.1}), strict=True).build()
    for _ in range(60):
        deep.advance()
        assert deep.position_fix() is None


def test_the_3d_core_publishes_heading_and_roll_and_drifts_with_the_current():
    cfg = SimulatorConfig.from_parameters(dict(RATES, **{
        'model': '3d', 'vehicle_file': 'slocum', 'initial.glide_angle': -26.0,
        'initial.speed': 0.35, 'initial.z': 30.0, 'initial.heading': 90.0,
        'current.east': [0.0], 'current.north': [0.2], 'step': 0.5, 'substep': 0.1}),
        strict=True)
    core = cfg.build()
    assert set(core.sensors) >= {'heading', 'roll'}
    values, var = core.measure('heading')
    assert values[0] == pytest.approx(math.pi / 2, abs=0.05) and var[0] > 0
    x0 = core.pose()[0]
    for _ in range(20):
        core.advance()
    moved = core.pose()[0] - x0
    assert moved[0] == pytest.approx(0.2 * 10.0, rel=0.02)       # the current carries it north


def test_a_planar_vehicle_cannot_fly_3d():
    from glider_ros.config import ConfigError
    with pytest.raises(ConfigError, match='no three_d'):
        SimulatorConfig.from_parameters({'model': '3d', 'vehicle_file': str(
            __import__('ros_testing').REPO_ROOT / 'tests' / 'data' / 'testglider.yaml')},
            strict=True)


# -- the navigator -----------------------------------------------------------------------------
def _glide(v1=0.35, theta=-0.42, z=50.0):
    s = np.zeros(11)
    s[1], s[2], s[4] = z, theta, v1
    return s


def test_navigator_estimates_the_current_from_a_dive_and_rejects_bad_fixes():
    nav = NavigationConfig(enabled=True).build()
    NS = 1_000_000_000
    c = np.array([0.05, -0.12])
    nav.measure_heading(0, 0.0, 1e-4)
    nav.step(0, _glide(z=0.1))
    nav.fix(0, 0.0, 0.0, 4.0)
    true = np.zeros(2)
    for k in range(1, 2001):                 # 1000 s at 0.5 s, heading north
        nav.measure_heading(k * NS // 2, 0.0, 1e-4)
        nav.step(k * NS // 2, _glide())
        true += (np.array([0.35 * math.cos(-0.42), 0.0]) + c) * 0.5
    with pytest.raises(NavigationError, match='under water'):
        nav.fix(1000 * NS, *true, 4.0)
    with pytest.raises(NavigationError, match='finite'):
        nav.fix(1000 * NS, math.nan, 0.0, 4.0)
    nav.step(1000 * NS + NS // 2, _glide(z=0.2))
    assert nav.fix(1000 * NS + NS // 2, *true, 4.0) == 'current from the dive'
    assert np.abs(nav.current - c).max() < 0.005
    assert np.allclose(nav.position, true)


def test_navigator_rejects_a_fix_older_than_the_last_one():
    """A fix stamped before the last fix applied (a late GPS message) would reset the
    position to where the glider was and move the dive's anchor back in time: refused,
    nothing changed."""
    nav = NavigationConfig(enabled=True).build()
    NS = 1_000_000_000
    nav.measure_heading(0, 0.0, 1e-4)
    nav.step(0, _glide(z=0.1))
    nav.fix(10 * NS, 5.0, 1.0, 4.0)
    nav.step(11 * NS, _glide(z=0.1))
    before = (nav.position.copy(), nav.position_var, nav.fixes, nav.last_fix_ns)
    with pytest.raises(LateFixError, match='out of order'):
        nav.fix(9 * NS, 0.0, 0.0, 4.0)
    assert isinstance(LateFixError('x'), NavigationError)
    assert np.array_equal(nav.position, before[0])
    assert (nav.position_var, nav.fixes, nav.last_fix_ns) == before[1:]
    assert nav.fix(10 * NS, 5.5, 1.0, 4.0) == 'reset'         # the same stamp: taken
    assert nav.fixes == 2 and nav.last_fix_ns == 10 * NS


def test_a_fix_stamped_ahead_of_the_dead_reckoning_never_shrinks_the_variance():
    """A fix stamped 1000 s ahead, then 200 s of dead reckoning: the position variance
    grew from the fix's 4 m^2 (before, it shrank and went negative: -5 m^2)."""
    nav = NavigationConfig(enabled=True).build()
    NS = 1_000_000_000
    nav.measure_heading(0, 0.0, 1e-4)
    nav.step(0, _glide(z=0.1))
    nav.fix(1000 * NS, 0.0, 0.0, 4.0)
    variances = []
    for k in range(1, 400):
        nav.step(k * NS // 2, _glide(z=0.1))
        variances.append(nav.position_var)
    assert min(variances) >= 4.0 and np.all(np.diff(variances) >= 0.0)


def test_the_position_variance_before_any_fix_does_not_depend_on_the_clocks_origin():
    """Dead reckoning from the initial position for 100 s grows its variance the same on a
    clock that starts at 0 (simulated time) and on one at the epoch (wall time, a real
    deployment): before, the growth was measured from t = 0 when there was no fix yet, so
    on wall time the std was kilometres after a second."""
    NS = 1_000_000_000
    grown = []
    for t0 in (0, 1_797_000_000 * NS):
        nav = NavigationConfig(enabled=True, position_std=10.0).build()
        nav.measure_heading(t0, 0.0, 1e-4)
        for k in range(201):
            nav.step(t0 + k * NS // 2, _glide())
        grown.append(nav.position_var)
    # speed_std 5 mm/s over 100 s: (0.005 * 100)^2 = 0.25 m^2 on the initial 100 m^2.
    assert grown[0] == pytest.approx(100.0 + 0.25, abs=0.01)    # (in steps of 0.5 s)
    assert grown[1] == pytest.approx(grown[0])


# -- heading control ---------------------------------------------------------------------------
def test_heading_gains_stabilise_the_3d_linearization():
    for xi in (-26.0, 26.0):                       # the Slocum steers its dives and climbs
        eq = steady_glide(SLOCUM, math.radians(xi), speed=0.35)
        K_psi, K_r, eig = design_heading_gains(SLOCUM, eq.rp1, eq.mb, 0.5, 'rudder')
        assert K_psi > 0 and np.all(eig.real < 0)
    rogue = shipped_vehicle('rogue')
    eq = steady_glide(rogue, math.radians(-26.0), speed=0.3)
    _, _, eig = design_heading_gains(rogue, eq.rp1, eq.mb, 0.1, 'roll')
    assert np.all(eig.real < 0)


def fin_response(t, heading, fin, pitch, roll, depth):
    """Least-squares slopes of the heading rate [rad/s] and of the roll [rad] on the fin
    angle [rad] of a Slocum log, in its dives and in its climbs (deeper than 3 m)."""
    rate = np.gradient(np.unwrap(heading), t)
    out = {}
    for glide, sel in (('dive', pitch < math.radians(-15)), ('climb', pitch > math.radians(15))):
        sel = sel & (depth > 3.0)
        A = np.vstack([fin[sel], np.ones(sel.sum())]).T
        out[glide] = (np.linalg.lstsq(A, rate[sel], rcond=None)[0][0],
                      np.linalg.lstsq(A, roll[sel], rcond=None)[0][0])
    return out


def test_the_slocum_rudder_turns_dives_and_climbs_as_real_slocums_do():
    """The shipped Slocum's rudder against two real Slocum flights (dbdreader's logs: m_fin,
    m_heading, m_roll at 4.5 s): the turn rate per fin angle has the same sign in the dives
    and the climbs, and the model's is within a factor 3 of the logs' in both (the logs'
    are closed-loop slopes); the roll per fin angle (what K_MR was chosen from,
    docs/vehicles.md) has the logs' signs: to port in the dives, to starboard in the climbs."""
    import os

    import dbdreader

    from glider_bag import datasets
    try:
        data = datasets.dbdreader_data()
    except datasets.DatasetError as exc:
        pytest.fail(f'the real data sets could not be fetched: {exc}')
    logs = []
    for name in datasets.DBD_FLIGHTS:
        log = dbdreader.DBD(os.path.join(data, name), cacheDir=os.path.join(data, 'cac'))
        try:
            logs.append(fin_response(*log.get_sync('m_heading', 'm_fin', 'm_pitch', 'm_roll',
                                                   'm_depth')))
        finally:
            log.close()
    for glide, xi in (('dive', -24.0), ('climb', 24.0)):    # the logs' mean pitch: 22-24 deg
        eq = steady_glide(SLOCUM, math.radians(xi), speed=0.35)
        A, B, _ = lateral_model(SLOCUM, eq.rp1, eq.mb, 'rudder')
        rate = turn_gain(A, B)
        roll = -np.linalg.solve(A[:4, :4], B[:4, 0])[0]
        real = [log[glide] for log in logs]
        print(f'{glide}: model {rate:.4f} rad/s and {roll:.4f} rad per rad; logs '
              + ', '.join(f'{r:.4f} rad/s and {p:.4f} rad' for r, p in real))
        for real_rate, real_roll in real:
            assert real_rate > 0.0 and rate > 0.0
            assert real_rate / 3.0 < rate < 3.0 * real_rate
            assert np.sign(real_roll) == np.sign(roll) == (-1.0 if glide == 'dive' else 1.0)


def test_the_heading_holds_through_the_compass_filter():
    """The shipped heading design, fed by the navigator's filtered compass (0.5 deg noise)
    and driving the rate-limited rudder of the full 3-D model: a 90 deg turn on the dive and
    on the climb, then the heading within 2 deg (10 s means) for the last 300 s."""
    from glider_control.config import ControllerConfig
    from glider_dynamics.model3d import GliderModel3D, MassServo, roll_pitch_heading
    from glider_dynamics.spiral import straight_glide3d
    from glider_estimator.navigation import NavigationConfig
    cfg = ControllerConfig.from_parameters({
        'vehicle_file': 'slocum', 'period': 0.5, 'glide_path.angle': -26.0,
        'glide_path.speed': 0.35, 'heading.enabled': True, 'heading.max_angle': 25.0},
        strict=True)
    model = GliderModel3D(SLOCUM)
    rng = np.random.default_rng(3)
    rudder = SLOCUM.three_d.rudder
    for xi in (-26.0, 26.0):
        steer = cfg.build_heading()
        steer.set_glide(math.radians(xi), 0.35)
        steer.set_course(math.radians(90.0))
        eq = steady_glide(SLOCUM, math.radians(xi), speed=0.35)
        s = straight_glide3d(model, eq.rp1, eq.mb).state().tolist()
        servo = MassServo.for_settings(SLOCUM, eq.rp1, 0.0, 0.05).packed()
        nav = NavigationConfig(enabled=True).build()
        delta, errors = 0.0, []
        for k in range(1400):                              # 700 s at 2 Hz
            heading = roll_pitch_heading(np.array(s))[2]
            errors.append(math.remainder(heading - math.radians(90.0), 2 * math.pi))
            nav.measure_heading(k * 500_000_000, heading + math.radians(0.5) *
                                rng.standard_normal(), math.radians(0.5) ** 2)
            cmd = steer.command(nav.heading, nav.heading_rate).rudder
            for _ in range(5):                             # 0.1 s steps, rate-limited
                delta += max(-rudder.rate_max * 0.1, min(rudder.rate_max * 0.1, cmd - delta))
                s = model.step_list(s, [0.0, 0.0, 0.0, 0.0, delta], 0.1, 1, servo)
        means = np.degrees(np.array(errors[-600:]).reshape(-1, 20).mean(axis=1))
        print(f'{xi:+.0f} deg glide: last 300 s, 10 s means within '
              f'{np.abs(means).max():.2f} deg')
        assert np.abs(means).max() < 2.0


# -- waypoint plans ----------------------------------------------------------------------------
BOX = {'waypoints': [{'name': 'A', 'x': 1000.0, 'y': 0.0}]}


@pytest.mark.parametrize('change, match', [
    ({'waypoints': [{'x': 2e5, 'y': 0.0}]}, 'out of range'),
    ({'waypoints': [{'lat': 95.0, 'lon': 0.0}], 'origin': {'lat': 0.0, 'lon': 0.0}},
     'out of range'),
    ({'waypoints': [{'lat': 1.0, 'lon': 0.0}]}, 'need an origin'),
    ({'waypoints': [{'x': math.nan, 'y': 0.0}]}, 'must be finite'),
    ({'waypoints': [{'x': 1.0}]}, 'give x and y'),
    ({'defaults': {'top_depth': 200.0}}, 'top_depth'),
    ({'defaults': {'dive_angle': -80.0}}, 'dive_angle'),
    ({'waypoints': []}, 'non-empty'),
    ({'waypoints': [{'x': 10 ** 400, 'y': 0.0}]}, 'x must be finite'),
    ({'waypoints': [{'x': 1000.0, 'y': 0.0, 'speed': 1e300}]}, 'no glide'),
    ({'waypoints': [{'x': 1000.0, 'y': 0.0, 'capture_radius': 1e12}]}, 'capture_radius'),
    ({'waypoints': [{'lat': 89.9, 'lon': 90.0}], 'origin': {'lat': 89.9, 'lon': 0.0}},
     'near a pole'),
    ({'waypoints': [{'lat': 90.0, 'lon': 90.0}], 'origin': {'lat': 89.95, 'lon': 0.0}},
     'near a pole'),
    ({'waypoints': [{'lat': 89.95, 'lon': 180.0}], 'origin': {'lat': 89.9, 'lon': 0.0}},
     'near a pole'),
])
def test_bad_waypoint_plans_are_rejected_at_load(change, match):
    with pytest.raises(WaypointPlanError, match=match):
        WaypointPlan.from_mapping(dict(BOX, **change), SLOCUM)


def test_the_course_follows_the_track_line_and_homing_does_not(tmp_path):
    """Line following steers back to the line (leg A: north, 0 -> 1000 m) by the bounded
    intercept ``-atan(e / L)``; homing points at the waypoint; past it, both home."""
    plan = tmp_path / 'a.yaml'
    plan.write_text('waypoints:\n  - {name: A, x: 1000.0, y: 0.0}\n')

    def mission(**track):
        params = {'plan_file': str(plan), **{f'track.{k}': v for k, v in track.items()}}
        m = MissionConfig.from_parameters(params, strict=True, vehicle=SLOCUM).build()
        m.start()
        m.phase = 'dive'
        return m
    follow = mission(follow=True, look_ahead=150.0, max_intercept=30.0)
    home = mission(follow=False)
    for (x, y), expected in (((500.0, 20.0), -math.atan(20.0 / 150.0)),    # starboard
                             ((500.0, -20.0), math.atan(20.0 / 150.0)),    # port
                             ((500.0, 400.0), -math.radians(30.0)),        # the bound
                             ((300.0, 0.0), 0.0)):
        follow.navigate(0, x, y)
        home.navigate(0, x, y)
        assert follow.progress.cross_track == pytest.approx(y)
        assert follow.course == pytest.approx(expected, abs=1e-12)
        assert home.course == pytest.approx(math.atan2(-y, 1000.0 - x), abs=1e-12)
    follow.navigate(0, 1060.0, 60.0)                         # past A, outside its radius
    assert follow.course == pytest.approx(math.atan2(-60.0, -60.0))
    with pytest.raises(ConfigError, match='track.look_ahead'):
        MissionConfig.from_parameters({'plan_file': str(plan), 'track.look_ahead': 0.0},
                                      strict=True, vehicle=SLOCUM)


def test_lat_lon_waypoints_across_the_antimeridian_and_far_north_are_taken():
    plan = WaypointPlan.from_mapping({'origin': {'lat': 10.0, 'lon': 179.9},
                                      'waypoints': [{'lat': 10.0, 'lon': -179.9}]}, SLOCUM)
    assert plan.waypoints[0].y == pytest.approx(21_901.2, abs=0.5)
    plan = WaypointPlan.from_mapping({'origin': {'lat': 78.0, 'lon': 15.0},     # Svalbard
                                      'waypoints': [{'lat': 78.2, 'lon': 16.0}]}, SLOCUM)
    assert math.hypot(plan.waypoints[0].x, plan.waypoints[0].y) == pytest.approx(
        great_circle(78.2, 16.0, 78.0, 15.0), rel=0.01)


def _mission(folder, plan, name='plan.yaml'):
    """The waypoint mission of ``plan`` (a mapping), built as the node builds it: from a
    plan file, through MissionConfig."""
    path = folder / name
    path.write_text(yaml.safe_dump(plan))
    mission = MissionConfig.from_parameters({'plan_file': str(path)}, strict=True,
                                            vehicle=SLOCUM).build()
    assert isinstance(mission, WaypointMission)
    return mission


def _one_leg(folder, **waypoint):
    mission = _mission(folder, {'start_at_surface': False, 'waypoints': [
        dict({'name': 'A', 'x': 100.0, 'y': 0.0}, **waypoint)]},
        f'leg{len(list(folder.glob("leg*.yaml")))}.yaml')
    mission.start()
    return mission


@pytest.mark.parametrize('variance', [math.inf, math.nan, -1.0])
def test_no_waypoint_is_reached_on_an_unknown_position(tmp_path, variance):
    """On the waypoint, but with a variance that says nothing of where the glider is:
    not reached (before, it was reached as if the position were exact)."""
    mission = _one_leg(tmp_path)
    assert mission.navigate(10 ** 9, 100.0, 0.0, 0, (0.0, 0.0), False, variance) is None
    assert mission.index == 0 and mission.reached == []
    mission.navigate(2 * 10 ** 9, 100.0, 0.0, 0, (0.0, 0.0), False, 1.0)
    assert [r[1] for r in mission.reached] == ['A']


def test_a_waypoint_its_capture_margin_cannot_fit_in_is_reported_once(tmp_path):
    """A 2 m capture radius against 3 sigma of 6 m at a fix: the mission would circle the
    waypoint for ever; it says so once per leg, counted."""
    mission = _one_leg(tmp_path, capture_radius=2.0)
    for k in range(1, 4):
        mission.navigate(k * 10 ** 9, 100.0, 0.0, k, (0.0, 0.0), False, 4.0)
    assert mission.reached == [] and mission.unreachable == 1
    assert [text for _, text in mission.events] == [
        'cannot reach A: 3 sigma of the position at a fix (6.0 m) is not inside its capture '
        'radius 2 m']
    fine = _one_leg(tmp_path, capture_radius=10.0)
    fine.navigate(10 ** 9, 50.0, 0.0, 1, (0.0, 0.0), False, 4.0)
    fine.navigate(2 * 10 ** 9, 50.0, 0.0, 2, (0.0, 0.0), False, 4.0)
    assert fine.unreachable == 0 and fine.events == []
    # A mission started late, under water: its first estimate has 30 fixes and the variance
    # grown since the last (2000 m^2): not a fix, nothing said (it said 'cannot reach').
    late = _one_leg(tmp_path)
    late.navigate(10 ** 9, 0.0, 0.0, 30, (0.0, 0.0), False, 2000.0)
    late.navigate(2 * 10 ** 9, 0.0, 0.0, 30, (0.0, 0.0), False, 2100.0)
    late.navigate(3 * 10 ** 9, 0.0, 0.0, 31, (0.0, 0.0), False, 4.0)
    assert late.unreachable == 0 and late.events == []


def test_the_float_ends_after_the_first_fix_of_a_restarted_observer(tmp_path):
    """The observer restarts during a float (its fix count back to 0): the first fix it
    then takes starts the surface time (before, the float waited until the count passed the
    old one: 200 s late here)."""
    mission = _mission(tmp_path, {'surface': {'time': 60.0, 'max_time': 1800.0},
                                  'waypoints': [{'x': 1000.0, 'y': 0.0}]})
    assert mission.start()[0] == 'float'
    mission.navigate(0, 0.0, 0.0, 20, (0.0, 0.0), False, 4.0)
    dive = None
    for k in range(1, 100):                 # every 10 s; restarted at 10 s, fixes from 30 s
        if mission.navigate(k * 10 ** 10, 0.0, 0.0, max(0, k - 2), (0.0, 0.0), False, 4.0):
            dive = k * 10
            break
    assert dive == 90 and mission.phase == 'dive'


def test_flat_earth_projection_round_trips():
    x, y = project(41.51, -70.69, 41.50, -70.70)
    assert x == pytest.approx(1111.95, abs=0.1) and y == pytest.approx(832.9, abs=0.5)
    assert unproject(x, y, 41.50, -70.70) == pytest.approx((41.51, -70.69))


def test_mission_cli_checks_a_waypoint_plan(tmp_path):
    good = fast_time.share_file('glider_control', 'box.yaml', 'plans')
    out = subprocess.run([sys.executable, '-m', 'glider_control.mission', good, '--vehicle',
                          'slocum'], capture_output=True, text=True, check=False)
    assert out.returncode == 0 and out.stdout.count('leg ') == 4
    bad = tmp_path / 'bad.yaml'
    bad.write_text('waypoints:\n  - {x: 500000.0, y: 0.0}\n')
    out = subprocess.run([sys.executable, '-m', 'glider_control.mission', str(bad)],
                         capture_output=True, text=True, check=False)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert 'out of range' in out.stderr
    binary = tmp_path / 'binary.yaml'
    binary.write_bytes(b'\xff\xfe\x00waypoints')
    for module in ('glider_control.waypoints', 'glider_control.mission'):
        out = subprocess.run([sys.executable, '-m', module, str(binary)],
                             capture_output=True, text=True, check=False)
        assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
        assert 'not UTF-8 text' in out.stderr


# -- a small box in fast time ----------------------------------------------------------------
#: The box mission's settings (config/waypoints.yaml, plans/box.yaml) on a 300 m box with yos
#: of 5-30 m: the same checks as the full box (which tests/test_navigation_box.py flies, opt
#: in) for a quarter of its cost.
SMALL_BOX = """\
start_at_surface: true
surface: {depth: 0.5, time: 120.0, max_time: 1200.0}
defaults: {capture_radius: 50.0, top_depth: 5.0, bottom_depth: 30.0, dive_angle: -26.0,
           climb_angle: 26.0, speed: 0.35, surface_every: 2}
waypoints:
  - {name: A, x: 300.0, y: 0.0}
  - {name: B, x: 300.0, y: 300.0}
  - {name: C, x: 0.0, y: 300.0}
  - {name: D, x: 0.0, y: 0.0}
"""
SMALL_WAYPOINTS = [(0.0, 0.0), (300.0, 0.0), (300.0, 300.0), (0.0, 300.0), (0.0, 0.0)]


@pytest.fixture(scope='module')
def small_box(tmp_path_factory):
    plan = tmp_path_factory.mktemp('plan') / 'small_box.yaml'
    plan.write_text(SMALL_BOX)
    flight = fast_time.load_flight('waypoints', overrides=[f'mission:plan_file:={plan}'])
    return fast_time.fly(flight, duration=12000.0, after=300.0), flight


@pytest.mark.timeout(900)
def test_a_small_box_in_fast_time(small_box):
    """Every waypoint reached within its 50 m capture radius (the true position when the
    mission declares it), the DAC within 2 cm/s of the true depth average from the second
    surfacing on, the hull never above its freeboard, and the heading held within 2 deg
    (10 s means) in the steady part of every glide (navigation_figures.heading_hold)."""
    run, flight = small_box
    nav = run.nav
    print(f'{run.t[-1]:.0f} s simulated in {run.wall_s:.0f} s wall, {run.cpu_s:.0f} s CPU '
          f'(real-time factor {run.real_time_factor:.0f}, {run.t[-1] / run.cpu_s:.0f} per CPU s)')
    assert run.done and run.lost is None
    reached = nav['reached']
    assert [name for _, name, _, _ in reached] == list('ABCD')
    for (t, name, _, _), wp in zip(reached, SMALL_WAYPOINTS[1:]):
        k = int(np.searchsorted(nav['t'], t))
        miss = math.hypot(*(nav['pose'][k, :2] - wp))
        print(f'waypoint {name} at {t:.0f} s: true distance {miss:.1f} m')
        assert miss <= 50.0
    dives = [e for e in nav['estimates'] if e[1] == 'dive']
    assert len(dives) >= 3
    for t, _, c, P, T in dives[1:]:                  # from the second surfacing on
        sel = (nav['t'] >= t - T) & (nav['t'] <= t)
        error = np.abs(c - nav['true_current'][sel].mean(axis=0)).max()
        print(f'DAC at {t:.0f} s: ({c[0]:.4f}, {c[1]:.4f}) m/s, error {error * 100:.2f} cm/s')
        assert error < 0.02
    assert run.truth[:, 1].min() >= -flight.simulator.surface.freeboard
    hold = figures.heading_hold(nav['t'], nav['pose'][:, 5], nav['heading_cmd'][:, 0],
                                figures.glides_of(run.legs, run.t[-1]))
    steady = [h for h in hold if h is not None]
    print(f'heading: {len(steady)} of {len(hold)} glides with a steady part, 10 s means '
          f'within {math.degrees(max(h[0] for h in steady)):.2f} deg; the longest turn '
          f'{max(h[2] for h in steady):.0f} s')
    # The yos of 25 m are short: a 90 deg turn can take a whole glide (the full box's 95 m
    # glides have a steady part each).
    assert len(steady) >= len(hold) // 2
    assert max(h[0] for h in steady) < math.radians(2.0)
    print('cross-track per leg (with correction):', [f'{d:.1f}' for d in figures.cross_track(
        nav['t'], nav['pose'], [r[0] for r in reached], SMALL_WAYPOINTS)])
