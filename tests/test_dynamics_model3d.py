"""The 3-D model of section II (eq. (18)): its planar restriction, the physics checks, the
analytic Jacobian, mirror symmetry, the vehicle files, limits and conversions."""

import math

import numpy as np
import pytest

from glider_dynamics import (
    GlideController, GliderModel, Vehicle, VehicleParameterError, paper_glides, rogue, simulate,
    steady_glide)
from glider_dynamics.buoyancy import excess_mass
from glider_dynamics.model3d import (
    IX3, GliderModel3D, MassServo, apply_limits3d, embed_planar, euler_from_quaternion,
    mass_position, quaternion_from_euler, rate_limit, reduce_planar, roll_pitch_heading,
    rotation_matrix, saturate3d)
from glider_dynamics.simulate3d import planar_controller, simulate3d
from glider_dynamics.vehicle import SHIPPED_VEHICLES, shipped_vehicle, vehicle_path

from test_dynamics_model import numerical_jacobian
from test_dynamics_vehicle import TEST_VEHICLE


@pytest.fixture(scope='module')
def vehicles():
    return {name: shipped_vehicle(name) for name in SHIPPED_VEHICLES}


def glide_state(vehicle, rng, roll=0.0):
    """A state off equilibrium: attitude, rates and mass perturbed, moving at ~0.3 m/s."""
    lim = vehicle.actuators
    s = np.zeros(20)
    s[2] = 20.0
    s[3:7] = quaternion_from_euler(roll + 0.2 * rng.normal(), -0.4 + 0.1 * rng.normal(),
                                   rng.uniform(-3, 3))
    s[7:10] = 0.05 * rng.normal(size=3)
    s[10:13] = [0.3, 0.02 * rng.normal(), 0.02]
    gamma = 0.2 if vehicle.three_d.roll_mass is not None else 0.0
    s[13:16] = mass_position(vehicle, 0.5 * (lim.rp1_min + lim.rp1_max), gamma) \
        + 0.005 * rng.normal(size=3)
    s[16:19] = vehicle.m_bar * s[10:13] + 0.01 * rng.normal(size=3)
    s[19] = vehicle.neutral_ballast + 0.05
    return s


# -- the vertical-plane restriction -------------------------------------------------------------
def test_vertical_plane_restriction_of_the_section_iv_run():
    """The paper's form of (18), started in the vertical plane with no lateral input, flies
    the 600 s section IV closed loop (the LQR for -30 deg on at 5 s, computing its commands
    from the planar reduction of the 3-D state) on today's planar model's trajectory."""
    vehicle = rogue()
    glides = paper_glides(vehicle)
    controller = GlideController.design(vehicle, glides[-30])
    planar = simulate(vehicle, glides[-45].state(), controller.command, 600.0, dt=0.02,
                      enable_time=5.0)
    model = GliderModel3D(vehicle, form='paper')
    traj = simulate3d(model, embed_planar(planar.s[0]), 600.0, dt=0.02,
                      controller=planar_controller(controller), enable_time=5.0)
    assert traj.t.shape == planar.t.shape
    shared = [IX3[n] for n in ('x', 'z', 'omega2', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3',
                               'mb')]
    reduced = np.insert(traj.s[:, shared], 2, traj.euler()[:, 1], axis=1)
    err = np.max(np.abs(reduced - planar.s), axis=0)
    assert np.max(err) < 1e-8, err
    # The lateral states stay exactly zero and the heading north.
    lateral = [IX3[n] for n in ('y', 'q1', 'q3', 'omega1', 'omega3', 'v2', 'rp2', 'pp2')]
    assert np.max(np.abs(traj.s[:, lateral])) == 0.0
    # The run is the paper's: it ends on the -30 deg glide, and the commands were the same.
    assert math.degrees(traj.glide_angle()[-1]) == pytest.approx(-30.0, abs=0.01)
    assert np.max(np.abs(traj.u[:, [0, 2, 3]] - planar.u)) < 1e-8


def test_exact_form_adds_the_moving_mass_term_the_paper_drops():
    """'exact' - 'paper' torque is -P_p x (Omega x r_p): zero on a steady glide (Omega = 0),
    not zero in a pitching glider."""
    vehicle = rogue()
    exact, paper = GliderModel3D(vehicle), GliderModel3D(vehicle, form='paper')
    eq = paper_glides(vehicle)[-30]
    s = embed_planar(eq.state())
    assert np.allclose(exact.derivatives(s, np.zeros(5)), paper.derivatives(s, np.zeros(5)),
                       atol=1e-15)
    s[IX3['omega2']] = 0.1
    diff = exact.derivatives(s, np.zeros(5)) - paper.derivatives(s, np.zeros(5))
    w, r, pp = s[7:10], s[13:16], s[16:19]
    term = -np.cross(pp, np.cross(w, r))
    J = np.array([vehicle.three_d.J1, vehicle.J2, vehicle.three_d.J3])
    assert np.allclose(diff[7:10], term / J, rtol=1e-9)
    assert np.all(diff[10:] == 0.0)


# -- physics: conservation without water forces -------------------------------------------------
def _rk4_locked(model, s, dt, n):
    """RK4 with the moving mass locked to the body (the internal force does no work)."""
    def f(x):
        return model.derivatives(x, model.lock_input(x))
    for _ in range(n):
        k1 = f(s)
        k2 = f(s + 0.5 * dt * k1)
        k3 = f(s + 0.5 * dt * k2)
        k4 = f(s + dt * k3)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def _tumbling_state(vehicle, rp):
    s = np.zeros(20)
    s[3:7] = quaternion_from_euler(0.4, -0.3, 0.8)
    s[7:10] = [0.15, -0.2, 0.1]
    s[10:13] = [0.4, 0.05, -0.03]
    s[13:16] = rp
    s[16:19] = vehicle.m_bar * (s[10:13] + np.cross(s[7:10], s[13:16]))   # dr_p/dt = 0
    s[19] = vehicle.neutral_ballast                                        # m_0 = 0
    return s


@pytest.mark.parametrize('name', ['rogue', 'seawing'])
def test_energy_and_momentum_conserved_without_water_forces(vehicles, name):
    """Neutral buoyancy, no viscous forces, the mass locked: energy, inertial linear momentum
    and the vertical angular momentum are invariants (the gravity torque on the offset mass
    is horizontal). RK4's drift falls ~16x when the step halves: the integrator's error."""
    vehicle = vehicles[name]
    model = GliderModel3D(vehicle, hydrodynamics=False)
    rp = mass_position(vehicle, 0.5 * (vehicle.actuators.rp1_min + vehicle.actuators.rp1_max),
                       0.3)
    s0 = _tumbling_state(vehicle, rp)
    E0 = model.energy(s0)
    p0, pi0 = model.inertial_momenta(s0)
    drifts = []
    for dt in (0.02, 0.01):
        s = _rk4_locked(model, s0, dt, int(round(5.0 / dt)))
        p, pi = model.inertial_momenta(s)
        assert np.max(np.abs(s[13:16] - rp)) < 1e-9          # the mass stayed locked
        drifts.append((abs(model.energy(s) - E0), np.max(np.abs(p - p0)),
                       abs(pi[2] - pi0[2])))
    for k in range(3):
        assert drifts[1][k] < 1e-6, drifts                   # J, kg m/s, kg m^2/s
        assert drifts[0][k] / drifts[1][k] > 10.0            # fourth order: ~16x
    # Sanity: the motion was not trivial (ROGUE rolls at several rad/s).
    assert np.max(np.abs(s[7:10] - s0[7:10])) > 0.1


def test_full_angular_momentum_conserved_with_the_mass_at_the_centre_of_buoyancy():
    """With the moving mass at the centre of buoyancy no force has a moment: all of the
    inertial angular momentum (5) is conserved, to RK4's fourth-order error."""
    vehicle = rogue()
    model = GliderModel3D(vehicle, hydrodynamics=False)
    s0 = _tumbling_state(vehicle, np.zeros(3))
    s0[0:3] = [3.0, -2.0, 10.0]
    p0, pi0 = model.inertial_momenta(s0)
    drift = []
    for dt in (0.02, 0.01):
        s = _rk4_locked(model, s0, dt, int(round(5.0 / dt)))
        p, pi = model.inertial_momenta(s)
        drift.append(max(np.max(np.abs(pi - pi0)), np.max(np.abs(p - p0)),
                         abs(model.energy(s) - model.energy(s0))))
    assert drift[1] < 1e-6 * np.linalg.norm(pi0) and drift[0] / drift[1] > 10.0


def test_paper_form_does_not_conserve_energy():
    """The printed (18) drifts by far more than the integrator error: the dropped term."""
    vehicle = rogue()
    exact = GliderModel3D(vehicle, hydrodynamics=False)
    paper = GliderModel3D(vehicle, hydrodynamics=False, form='paper')
    s0 = _tumbling_state(vehicle, np.array([0.05, 0.02, 0.04]))
    drift = {}
    for name, model in (('exact', exact), ('paper', paper)):
        s = _rk4_locked(model, s0, 0.02, 250)
        drift[name] = abs(model.energy(s) - model.energy(s0))
    assert drift['paper'] > 1e3 * drift['exact']


# -- the analytic Jacobian ----------------------------------------------------------------------
@pytest.mark.parametrize('name', SHIPPED_VEHICLES)
@pytest.mark.parametrize('form', ['exact', 'paper'])
def test_analytic_jacobian_matches_central_differences(vehicles, name, form):
    vehicle = vehicles[name]
    rng = np.random.default_rng(18)
    models = [GliderModel3D(vehicle, form=form),
              GliderModel3D(vehicle, form=form,
                            current=lambda z: (0.1 * math.sin(z / 10), 0.05, 0.001 * z),
                            displaced_mass=lambda z: vehicle.m * (1 + 1e-4 * math.tanh(z)))]
    for model in models:
        for _ in range(3):
            s = glide_state(vehicle, rng)
            u = np.array([0.3, -0.2, 0.1, 0.001,
                          0.1 if vehicle.three_d.rudder is not None else 0.0])
            A, B = model.jacobian(s, u)
            An = numerical_jacobian(lambda x: model.derivatives(x, u), s)
            Bn = numerical_jacobian(lambda w: model.derivatives(s, w), u)
            assert np.max(np.abs(A - An)) <= 1e-7 * np.max(np.abs(An))
            assert np.max(np.abs(B - Bn)) <= 1e-7 * np.max(np.abs(Bn))
            servo = model.servo(s[13] + 0.01)
            A, B = model.jacobian(s, u, servo)
            An = numerical_jacobian(lambda x: model.derivatives(x, u, servo), s)
            assert np.max(np.abs(A - An)) <= 1e-7 * np.max(np.abs(An))
            assert np.all(B[:, :3] == 0.0)


# -- mirror symmetry ----------------------------------------------------------------------------
def mirror(s):
    """Reflection through the vertical plane x-z (body: through e1-e3)."""
    m = np.array(s, dtype=float)
    for name in ('y', 'q1', 'q3', 'omega1', 'omega3', 'v2', 'rp2', 'pp2'):
        m[..., IX3[name]] *= -1.0
    return m


@pytest.mark.parametrize('name, turn', [('seawing', 'roll'), ('rogue', 'roll'),
                                        ('slocum', 'rudder')])
def test_left_and_right_turns_are_mirror_images(vehicles, name, turn):
    vehicle = vehicles[name]
    model = GliderModel3D(vehicle)
    lim = vehicle.actuators
    rp1 = 0.5 * (lim.rp1_min + lim.rp1_max)
    mb = vehicle.neutral_ballast + 0.6 * (lim.mb_max - vehicle.neutral_ballast)
    s0 = np.zeros(20)
    s0[3:7] = quaternion_from_euler(0.0, -0.5, 0.0)
    s0[10] = 0.3
    s0[13:16] = mass_position(vehicle, rp1)
    s0[16:19] = vehicle.m_bar * s0[10:13]
    s0[19] = mb
    runs = []
    for sign in (1.0, -1.0):
        if turn == 'roll':
            servo = model.servo(rp1, sign * 0.5)
            u = np.zeros(5)
        else:
            servo = model.servo(rp1)
            u = np.array([0.0, 0.0, 0.0, 0.0, sign * 0.3])
        runs.append(simulate3d(model, s0, 300.0, dt=0.1, u0=u, servo=servo))
    right, left = runs
    heading_change = right.euler()[-1, 2] - right.euler()[0, 2]
    assert abs(heading_change) > 0.5                     # it did turn
    assert np.max(np.abs(mirror(right.s) - left.s)) < 1e-9
    assert np.max(np.abs(right.euler()[:, 2] + left.euler()[:, 2])) < 1e-9


# -- vehicle files ------------------------------------------------------------------------------
def test_shipped_vehicles_load_and_round_trip(vehicles):
    for name, vehicle in vehicles.items():
        assert vehicle.three_d is not None, name
        assert Vehicle.from_mapping(vehicle.to_mapping(), name=name) == vehicle
    assert vehicles['rogue'].three_d.turning == ('roll_mass',)
    assert vehicles['rogue'].three_d.translate_e3 and vehicles['rogue'].three_d.K_q == 0.0
    assert vehicles['seawing'].three_d.turning == ('roll_mass',)
    assert vehicles['slocum'].three_d.turning == ('rudder',)
    assert vehicle_path('slocum').endswith('slocum.yaml')
    with pytest.raises(VehicleParameterError, match='no shipped vehicle'):
        vehicle_path('spray')


def test_planar_files_still_load_and_fly_2d_only():
    planar = Vehicle.from_yaml(TEST_VEHICLE)
    assert planar.three_d is None and 'three_d' not in planar.to_mapping()
    with pytest.raises(VehicleParameterError, match="no 'three_d' section") as err:
        GliderModel3D(planar)
    assert err.value.key == 'three_d'


def test_planar_model_refuses_a_hull_offset(vehicles):
    with pytest.raises(VehicleParameterError, match='planar model') as err:
        GliderModel(vehicles['seawing'])
    assert err.value.key == 'three_d.hull_cg'
    with pytest.raises(VehicleParameterError):
        steady_glide(vehicles['seawing'], math.radians(-30), speed=0.4)
    GliderModel(vehicles['slocum'])                  # no offset: the planar model flies it


def _three_d():
    return shipped_vehicle('slocum').to_mapping()


@pytest.mark.parametrize('mutate, key', [
    (lambda d: d['three_d'].update(K_foo=1.0), 'three_d.K_foo'),
    (lambda d: d['three_d'].pop('J1'), 'three_d.J1'),
    (lambda d: d['three_d'].update(J3=0.0), 'three_d.J3'),
    (lambda d: d['three_d'].update(m_f2=-1.0), 'three_d.m_f2'),
    (lambda d: d['three_d'].update(K_r=5.0), 'three_d.K_r'),
    (lambda d: d['three_d'].update(K_MY='big'), 'three_d.K_MY'),
    (lambda d: d['three_d'].update(hull_cg=[0.0, 0.0]), 'three_d.hull_cg'),
    (lambda d: d['three_d'].update(hull_cg=[0.0, math.nan, 0.0]), 'three_d.hull_cg[1]'),
    (lambda d: d['three_d'].update(D_f=[[0.0] * 3] * 2), 'three_d.D_f'),
    (lambda d: d['three_d'].update(translate_e3='yes'), 'three_d.translate_e3'),
    (lambda d: d['three_d']['rudder'].pop('K_SF_delta'), 'three_d.rudder.K_SF_delta'),
    (lambda d: d['three_d']['rudder'].update(angle_max=2.0), 'three_d.rudder.angle_max'),
    (lambda d: d['three_d']['rudder'].update(flap=1), 'three_d.rudder.flap'),
    (lambda d: d['three_d'].update(roll_mass={'angle_max': 0.5}), 'three_d.roll_mass.rate_max'),
    (lambda d: d['three_d'].update(roll_mass={'angle_max': -0.5, 'rate_max': 0.1}),
     'three_d.roll_mass.angle_max'),
    (lambda d: d.update(three_d=[1, 2]), 'three_d'),
    (lambda d: d['three_d'].update(servo_omega=math.inf), 'three_d.servo_omega'),  # NaN servo
    (lambda d: d['three_d'].update(servo_zeta=math.inf), 'three_d.servo_zeta'),
])
def test_bad_three_d_section_names_the_key(mutate, key):
    data = _three_d()
    mutate(data)
    with pytest.raises(VehicleParameterError) as err:
        Vehicle.from_mapping(data)
    assert err.value.key == key
    assert key.split('.')[-1].split('[')[0] in str(err.value)


# -- actuators, limits and hooks ----------------------------------------------------------------
def test_servo_moves_the_mass_as_commanded(vehicles):
    """The servo imposes d2r_p/dt2 = -w^2 (r_p - r*) - 2 z w dr_p/dt relative to the body,
    whatever the vehicle does: a critically damped approach to the setting."""
    vehicle = vehicles['seawing']
    model = GliderModel3D(vehicle)
    s0 = glide_state(vehicle, np.random.default_rng(3))
    s0[16:19] = vehicle.m_bar * (s0[10:13] + np.cross(s0[7:10], s0[13:16]))   # at rest
    servo = model.servo(0.42, -0.6)
    traj = simulate3d(model, s0, 20.0, dt=0.05, servo=servo)
    w = servo.omega
    e0 = s0[13:16] - np.array(servo.target)
    for k in (40, 100, 400):
        t = traj.t[k]
        expected = np.array(servo.target) + e0 * (1 + w * t) * math.exp(-w * t)
        assert np.allclose(traj.s[k, 13:16], expected, atol=1e-7)
    assert servo.target == pytest.approx((0.42, 0.014 * math.sin(-0.6), 0.014 * math.cos(-0.6)))
    with pytest.raises(VehicleParameterError, match='no roll mass'):
        mass_position(vehicles['slocum'], 0.0, 0.3)
    with pytest.raises(VehicleParameterError, match='translate_e3'):
        mass_position(vehicles['slocum'], 0.0, rp3=0.03)
    assert mass_position(vehicles['rogue'], 0.01, rp3=0.03)[2] == 0.03


def test_hard_stops_and_saturation(vehicles):
    vehicle = vehicles['rogue']
    lim = vehicle.actuators
    s = glide_state(vehicle, np.random.default_rng(1))
    s[13] = lim.rp1_max + 0.01
    s[13:16][1:] = 0.05 * np.array([math.sin(1.2), math.cos(1.2)])        # past 45 deg
    s[19] = lim.mb_max + 0.1
    out, hit = apply_limits3d(vehicle, s)
    assert set(hit) == {'rp1', 'roll', 'mb'}
    assert out[13] == lim.rp1_max and out[19] == lim.mb_max
    assert math.atan2(out[14], out[15]) == pytest.approx(vehicle.three_d.roll_mass.angle_max)
    rel = out[16:19] / vehicle.m_bar - out[10:13] - np.cross(out[7:10], out[13:16])
    assert rel[0] == pytest.approx(0.0, abs=1e-12)
    inside, hit = apply_limits3d(vehicle, glide_state(vehicle, np.random.default_rng(2)))
    assert hit == ()
    u = saturate3d(vehicles['slocum'], s, [99.0, -99.0, 0.0, 1.0, 1.0])
    assert list(u) == [20.0, -20.0, 0.0, 0.0, vehicles['slocum'].three_d.rudder.angle_max]
    assert saturate3d(vehicle, s, [0, 0, 0, 0, 0.3])[4] == 0.0            # no rudder
    assert rate_limit(0.0, 1.0, 0.1, 0.5) == pytest.approx(0.05)


def test_uniform_current_carries_the_vehicle_and_buoyancy_hook(vehicles):
    vehicle = vehicles['slocum']
    rng = np.random.default_rng(4)
    s0 = glide_state(vehicle, rng)
    still = GliderModel3D(vehicle).integrate(s0, np.zeros(5), 50.0, 0.05)
    c = (0.1, -0.2, 0.01)
    moved = GliderModel3D(vehicle, current=c).integrate(s0, np.zeros(5), 50.0, 0.05)
    assert np.allclose(moved[:3] - still[:3], 50.0 * np.array(c), atol=1e-9)
    assert np.allclose(moved[3:], still[3:], atol=1e-12)
    same = GliderModel3D(vehicle, displaced_mass=lambda z: vehicle.m).integrate(
        s0, np.zeros(5), 50.0, 0.05)
    assert np.array_equal(same, still)
    assert excess_mass(vehicle, 1.2, 10.0, lambda z: 50.0 + 0.001 * z) == pytest.approx(0.19)
    # A lighter displaced mass adds exactly its weight to F_bar: dv/dt changes by
    # K^-1 (0.1 g zeta, 0).
    base = GliderModel3D(vehicle)
    heavy = GliderModel3D(vehicle, displaced_mass=lambda z: vehicle.m - 0.1)
    diff = heavy.derivatives(s0, np.zeros(5)) - base.derivatives(s0, np.zeros(5))
    zeta = rotation_matrix(s0[3:7])[2]
    nu = np.linalg.solve(base.mass_matrix(s0[19]), np.concatenate([0.1 * vehicle.g * zeta,
                                                                   np.zeros(3)]))
    assert np.allclose(diff[10:13], nu[:3], rtol=1e-9) and np.allclose(diff[7:10], nu[3:])


def test_attitude_conversions_and_planar_embedding():
    rng = np.random.default_rng(5)
    for _ in range(20):
        angles = (rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3))
        q = quaternion_from_euler(*angles)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        assert euler_from_quaternion(q) == pytest.approx(angles, abs=1e-12)
        R = rotation_matrix(2.5 * q)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-14)
    eq = steady_glide(rogue(), math.radians(-30), speed=0.3)
    s2 = eq.state(x=5.0, z=7.0)
    s3 = embed_planar(s2)
    assert np.allclose(reduce_planar(s3), s2, atol=1e-15)
    assert roll_pitch_heading(s3) == pytest.approx((0.0, eq.theta, 0.0), abs=1e-15)
    east = embed_planar(s2, heading=math.pi / 2)
    assert east[1] == pytest.approx(5.0) and roll_pitch_heading(east)[2] == pytest.approx(
        math.pi / 2)
    # The planar model's derivatives are the 3-D paper form's, in the shared entries.
    d2 = GliderModel(rogue()).derivatives(s2, [0.3, -0.1, 0.01])
    d3 = GliderModel3D(rogue(), form='paper').derivatives(s3, [0.3, 0.0, -0.1, 0.01, 0.0])
    idx = [IX3[n] for n in ('x', 'z', 'omega2', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3', 'mb')]
    assert np.allclose(d3[idx], np.delete(d2, 2), rtol=1e-12, atol=1e-15)


def test_step_is_deterministic_and_integrate_splits_evenly(vehicles):
    vehicle = vehicles['seawing']
    model = GliderModel3D(vehicle)
    s0 = glide_state(vehicle, np.random.default_rng(6))
    servo = MassServo.for_settings(vehicle, 0.42, 0.3)
    a = model.integrate(s0, np.zeros(5), 1.0, 0.3, servo)
    b = s0
    for _ in range(4):
        b = model.step(b, np.zeros(5), 0.25, servo)
    assert np.array_equal(a, b)
    assert np.linalg.norm(a[3:7]) == pytest.approx(1.0, abs=1e-15)


def test_a_run_recorded_every_nth_step_ends_at_its_final_time(vehicles):
    """record_every kept the steps that are multiples of n only: a 2.1 s run recorded every
    10th 0.02 s step ended at 2.0 s, and a 0.2 s run recorded every 100th step returned its
    initial state alone (the steps were flown, their end was dropped)."""
    model = GliderModel3D(vehicles['rogue'])
    s0 = embed_planar(paper_glides(vehicles['rogue'])[-30].state())
    u = [0.01, 0.0, -0.01, 0.0, 0.0]
    for t_final, keep in ((2.1, 10), (0.2, 100), (2.0, 10)):
        every = simulate3d(model, s0, t_final, dt=0.02, u0=u)
        kept = simulate3d(model, s0, t_final, dt=0.02, u0=u, record_every=keep)
        assert kept.t[-1] == every.t[-1] == pytest.approx(t_final)
        assert np.array_equal(kept.s[-1], every.s[-1])
        assert np.array_equal(kept.s[:-1], every.s[:-1:keep][:len(kept.s) - 1])
        assert np.array_equal(kept.t[:-1], every.t[:-1:keep][:len(kept.t) - 1])
