"""Steady spirals of the 3-D model: the solver against the simulation, against Zhang et al.'s
equations and listed spiral, the inverse, feasibility, mirror symmetry and the linearization.
"""

import math

import numpy as np
import pytest

from glider_dynamics import InfeasibleGlideError, VehicleParameterError, linearize
from glider_dynamics import paper_glides, rogue
from glider_dynamics.exceptions import InfeasibleSpiralError
from glider_dynamics.linearization import ctrb_rank
from glider_dynamics.model3d import GliderModel3D, quaternion_from_euler
from glider_dynamics.simulate3d import simulate3d
from glider_dynamics.spiral import (
    LOCKED_STATE_NAMES, linearize_spiral, locked_linearization, spiral_for, spiral_modes,
    steady_spiral, straight_glide3d, sweep_spirals)
from glider_dynamics.vehicle import shipped_vehicle
from glider_dynamics import zhang2013

from test_dynamics_model import numerical_jacobian


@pytest.fixture(scope='module')
def models():
    return {name: GliderModel3D(shipped_vehicle(name))
            for name in ('rogue', 'seawing', 'slocum')}


#: name -> (rp1, mb, roll-mass angle, rudder, RK4 step, duration): one turn each.
CASES = {
    'seawing': (0.4216, 0.8, math.radians(-30.0), 0.0, 0.1, 400.0),
    'slocum': (0.01, 1.2, 0.0, math.radians(12.0), 0.1, 600.0),
    'rogue': (paper_glides(rogue())[-30].rp1, paper_glides(rogue())[-30].mb, 0.3, 0.0, 0.02,
              120.0),
}


def _circle_fit(x, y):
    """Least-squares circle (Kasa): centre and radius."""
    A = np.column_stack([x, y, np.ones_like(x)])
    c = np.linalg.lstsq(A, x * x + y * y, rcond=None)[0]
    cx, cy = c[0] / 2, c[1] / 2
    return cx, cy, math.sqrt(c[2] + cx * cx + cy * cy)


@pytest.mark.parametrize('name', list(CASES))
def test_simulation_with_fixed_actuators_converges_to_the_solved_spiral(models, name):
    """From the straight glide of the same rp1 and ballast, the mass servo moves the mass to
    its setting (or the rudder is set) and the actuators stay fixed: the simulated helix
    converges to the spiral the solver predicts. Measured from the trajectory over its last
    quarter: radius of the fitted circle and heading rate within 1e-5 (relative), glide
    angle (descent over horizontal distance) within 0.001 deg (measured: 1e-7, 1e-7 and
    3e-5 deg at worst, the Slocum's slow spiral mode)."""
    model = models[name]
    rp1, mb, gamma, rudder, dt, duration = CASES[name]
    eq = steady_spiral(model, rp1, mb, roll_angle=gamma, rudder=rudder)
    start = straight_glide3d(model, rp1, mb)
    traj = simulate3d(model, start.state(z=50.0), duration, dt=dt,
                      u0=[0.0, 0.0, 0.0, 0.0, rudder], servo=model.servo(rp1, gamma))
    k = traj.at(0.75 * duration)
    x, y, z = traj.s[k:, 0], traj.s[k:, 1], traj.s[k:, 2]
    _, _, radius = _circle_fit(x, y)
    heading = traj.euler()[k:, 2]
    rate = np.polyfit(traj.t[k:], heading, 1)[0]
    horizontal = np.sum(np.hypot(np.diff(x), np.diff(y)))
    glide = math.atan2(-(z[-1] - z[0]), horizontal)
    assert radius == pytest.approx(eq.radius, rel=1e-5)
    assert rate == pytest.approx(eq.turn_rate, rel=1e-5)
    assert math.degrees(glide) == pytest.approx(math.degrees(eq.glide_angle), abs=1e-3)
    # ... and the final state is the spiral's, up to the heading and position.
    final = traj.s[-1]
    assert np.allclose(final[7:19], eq.state()[7:19], atol=1e-6)
    # The spiral moved the vehicle: it turned at least a quarter of the way round.
    assert abs(heading[-1] - traj.euler()[0, 2]) > math.pi / 8


def test_a_spiral_is_a_relative_equilibrium(models):
    for name, model in models.items():
        rp1, mb, gamma, rudder, _, _ = CASES[name]
        eq = steady_spiral(model, rp1, mb, roll_angle=gamma, rudder=rudder)
        d = model.derivatives(eq.state(), [0.0, 0.0, 0.0, 0.0, rudder])
        assert np.max(np.abs(d[7:])) < 1e-10
        assert d[2] == pytest.approx(eq.descent_rate, rel=1e-12)
        assert math.hypot(d[0], d[1]) == pytest.approx(eq.speed * math.cos(eq.glide_angle))


def test_the_settings_of_a_spiral_hold_it_and_an_rp3_off_the_travel_is_a_violation(models):
    """ROGUE moves its mass along e3: a spiral's rp3 is the signed offset it was solved
    for (a mass above e1 was reported as below it), the servo of its settings holds it, and
    an rp3 outside [rp3_min, rp3_max] is listed like rp1 and mb."""
    model = models['rogue']
    lim = model.vehicle.actuators
    for rp1, rp3 in ((-0.01, -0.01), (0.01, 0.12), (0.01, 0.04)):
        eq = steady_spiral(model, rp1, 1.2, roll_angle=0.05, rp3=rp3)
        assert eq.rp3 == pytest.approx(rp3, rel=1e-15)
        servo = model.servo(eq.rp1, eq.roll_angle, eq.rp3)
        assert np.allclose(servo.target, eq.rp, rtol=0.0, atol=1e-17)
        d = model.derivatives(eq.state(), [0.0] * 5, servo)
        assert np.max(np.abs(d[7:19])) < 1e-10       # at rest, the servo's force zero
        outside = [v for v in eq.limit_violations(model.vehicle) if v.startswith('rp3=')]
        assert bool(outside) == (not lim.rp3_min <= rp3 <= lim.rp3_max)


def test_straight_glide_of_the_3d_model_is_the_planar_one():
    """ROGUE with the Table II settings glides at -30 deg and 0.30 m/s in 3-D too."""
    vehicle = rogue()
    eq2 = paper_glides(vehicle)[-30]
    eq3 = straight_glide3d(GliderModel3D(vehicle), eq2.rp1, eq2.mb, rp3=eq2.rp3)
    assert eq3.glide_angle == pytest.approx(eq2.xi, abs=1e-12)
    assert eq3.speed == pytest.approx(eq2.speed, rel=1e-12)
    assert eq3.pitch == pytest.approx(eq2.theta, abs=1e-12)
    assert eq3.radius == math.inf and eq3.turn_rate == 0.0


def test_mirror_symmetry_of_spirals(models):
    for name, model in models.items():
        rp1, mb, gamma, rudder, _, _ = CASES[name]
        right = steady_spiral(model, rp1, mb, roll_angle=gamma, rudder=rudder)
        left = steady_spiral(model, rp1, mb, roll_angle=-gamma, rudder=-rudder)
        for key in ('speed', 'alpha', 'pitch', 'glide_angle', 'radius'):
            assert getattr(left, key) == pytest.approx(getattr(right, key), rel=1e-9, abs=1e-12)
        for key in ('beta', 'roll', 'turn_rate'):
            assert getattr(left, key) == pytest.approx(-getattr(right, key), rel=1e-9,
                                                       abs=1e-12)


# -- Zhang et al. (2013), Seawing ---------------------------------------------------------------
def test_seawing_spiral_against_the_listed_spiral_of_zhang_et_al():
    """gamma = 45 deg, r_rx = 0.4216 m, m_b = 0.3 kg. The listed spiral (Ivarsak's transcript
    of the paper's recursive algorithm) against this model: speed within 2 mm/s, angle of
    attack and sideslip within 0.01 deg, roll within 0.05 deg, pitch within 0.15 deg (we
    differ by 0.10 deg; so does Zhang's own model re-implemented), turn rate within 3 %
    (listed to two figures)."""
    model = GliderModel3D(shipped_vehicle('seawing'))
    rp1, gamma, mb = zhang2013.settings(45.0)
    eq = steady_spiral(model, rp1, mb, roll_angle=gamma)
    diff = zhang2013.compare_listed(eq)
    assert abs(diff['speed']) < 0.002
    assert abs(diff['alpha']) < 0.01 and abs(diff['beta']) < 0.01
    assert abs(diff['roll']) < 0.05 and abs(diff['pitch']) < 0.15
    assert abs(diff['turn_rate']) < 0.03
    ref = zhang2013.reference_spiral(45.0)
    assert abs(math.degrees(ref[4]) - zhang2013.LISTED_SPIRAL['pitch']) > 0.05   # the same gap
    _, listed_radius = zhang2013.listed_glide_and_radius()
    assert eq.radius == pytest.approx(listed_radius, rel=0.03)


def test_seawing_sweep_against_zhangs_equations():
    """Along the rotation-angle sweep, this model (point mass, hull offset, added-mass
    coupling) and Zhang's own equations (momentum form, the block's rotating inertia, ballast
    without inertia) agree: radius within 0.5 %, glide angle within 0.02 deg. The printed
    (18) turns 2-3 % tighter."""
    res = zhang2013.sweep((10, 30, 45, 60, 90))
    for eq, paper, ref in zip(res['exact'], res['paper'], res['reference']):
        xi, radius = zhang2013.reference_glide_and_radius(ref)
        assert eq.radius == pytest.approx(radius, rel=5e-3)
        assert math.degrees(eq.glide_angle) == pytest.approx(math.degrees(xi), abs=0.02)
        assert 0.01 < 1 - paper.radius / eq.radius < 0.04
    radii = [eq.radius for eq in res['exact']]
    assert radii == sorted(radii, reverse=True)        # tighter with more rotation
    assert res['exact'][-1].glide_angle < res['exact'][0].glide_angle   # and steeper


# -- the inverse ---------------------------------------------------------------------------------
@pytest.mark.parametrize('name, turn', [('seawing', 'roll_mass'), ('slocum', 'rudder'),
                                        ('rogue', 'roll_mass')])
def test_inverse_gives_settings_that_fly_the_spiral(models, name, turn):
    model = models[name]
    rp1, mb, gamma, rudder, _, _ = CASES[name]
    eq = steady_spiral(model, rp1, mb, roll_angle=gamma, rudder=rudder)
    for direction in (1, -1):
        inv = spiral_for(model, eq.radius, eq.glide_angle, mb=mb, turn=turn,
                         direction=direction)
        assert inv.radius == pytest.approx(eq.radius, rel=1e-8)
        assert inv.glide_angle == pytest.approx(eq.glide_angle, abs=1e-10)
        assert math.copysign(1, inv.turn_rate) == direction
        again = steady_spiral(model, inv.rp1, inv.mb, roll_angle=inv.roll_angle,
                              rudder=inv.rudder)
        assert again.radius == pytest.approx(eq.radius, rel=1e-7)
    by_speed = spiral_for(model, 2 * eq.radius, eq.glide_angle, speed=eq.speed, turn=turn)
    assert by_speed.speed == pytest.approx(eq.speed, rel=1e-9)
    assert by_speed.radius == pytest.approx(2 * eq.radius, rel=1e-8)


def test_infeasible_requests_are_reported(models):
    seawing, slocum = models['seawing'], models['slocum']
    neutral = seawing.vehicle.neutral_ballast
    with pytest.raises(InfeasibleSpiralError, match='neutrally buoyant'):
        steady_spiral(seawing, 0.42, neutral, roll_angle=0.3)
    with pytest.raises(InfeasibleSpiralError, match='trims the pitch'):
        straight_glide3d(slocum, -0.05, 1.2)                   # heavy with the mass aft
    with pytest.raises(InfeasibleSpiralError, match='tightest reached'):
        spiral_for(seawing, 1.0, math.radians(-35), mb=0.8)    # a 1 m turn
    with pytest.raises(InfeasibleGlideError, match='condition'):
        spiral_for(seawing, 100.0, math.radians(-5), mb=0.8)   # shallower than (41)
    with pytest.raises(InfeasibleSpiralError, match='heavy'):
        spiral_for(seawing, 100.0, math.radians(-35), mb=0.2)  # light for a dive
    with pytest.raises(VehicleParameterError, match='no rudder'):
        steady_spiral(seawing, 0.42, 0.8, rudder=0.1)
    with pytest.raises(VehicleParameterError, match='no roll mass'):
        steady_spiral(slocum, 0.0, 1.2, roll_angle=0.1)
    assert issubclass(InfeasibleSpiralError, ValueError)
    # A NaN is named, not flown on: as a depth it made the spiral's state z = NaN.
    for kwargs in (dict(depth=math.nan), dict(rp3=math.nan), dict(mb=math.nan)):
        name = next(iter(kwargs))
        args = dict(dict(rp1=0.01, mb=1.2, rudder=0.1), **kwargs)
        with pytest.raises(InfeasibleSpiralError, match=f'{name} must be finite'):
            steady_spiral(slocum, **args)
        args = dict(dict(mb=1.2), **kwargs)
        with pytest.raises(InfeasibleSpiralError, match=f'{name} must be finite'):
            spiral_for(slocum, 30.0, math.radians(-30), **args)
    for bad in (dict(radius=math.inf, mb=1.2), dict(radius=30.0, speed=math.inf)):
        with pytest.raises(InfeasibleSpiralError, match='> 0 m.* and finite'):
            spiral_for(slocum, glide_angle=math.radians(-30), **bad)
    # Settings beyond the limits still solve, and say so.
    eq = steady_spiral(slocum, 0.01, 1.2, rudder=math.radians(30))
    assert any('rudder' in v for v in eq.limit_violations(slocum.vehicle))


def test_sweep_continues_through_the_range(models):
    eqs = sweep_spirals(models['slocum'], 0.01, 1.2, rudders=np.radians([0, 5, 10, 20]))
    assert eqs[0].radius == math.inf and all(e is not None for e in eqs)
    assert eqs[1].radius > eqs[2].radius > eqs[3].radius


# -- linearization ------------------------------------------------------------------------------
def test_spiral_linearization_matches_finite_differences(models):
    """The reduced coordinates (roll, pitch, Omega, v, r_p, P_p, m_b): the dynamics are
    invariant in heading, so the heading is set to 0 and dropped."""
    for name, model in models.items():
        rp1, mb, gamma, rudder, _, _ = CASES[name]
        eq = steady_spiral(model, rp1, mb, roll_angle=gamma, rudder=rudder)
        u = np.array([0.0, 0.0, 0.0, 0.0, rudder])

        def reduced(y, uu=u):
            s = np.zeros(20)
            s[3:7] = quaternion_from_euler(y[0], y[1], 0.0)
            s[7:] = y[2:]
            d = model.derivatives(s, uu)
            w1, w2, w3 = y[2:5]
            sf, cf = math.sin(y[0]), math.cos(y[0])
            return np.concatenate([[w1 + (w2 * sf + w3 * cf) * math.tan(y[1]),
                                    w2 * cf - w3 * sf], d[7:]])
        y0 = np.concatenate([[eq.roll, eq.pitch], eq.state()[7:]])
        A, B = linearize_spiral(model, eq)
        An = numerical_jacobian(reduced, y0)
        Bn = numerical_jacobian(lambda w: reduced(y0, w), u)
        assert np.max(np.abs(A - An)) < 1e-6 * np.max(np.abs(An))
        assert np.max(np.abs(B - Bn)) < 1e-6 * np.max(np.abs(Bn))
        assert ctrb_rank(A, B) == 15
        assert np.all(spiral_modes(model, eq).real < 0.0)


def test_locked_linearization_matches_finite_differences_of_the_locked_vehicle(models):
    """The mass locked at its settings (the constraint force of lock_input), the settings as
    inputs: the analytic A, B against central differences of that constrained vehicle."""
    for name, model in models.items():
        rp1, mb, gamma, rudder, _, _ = CASES[name]
        eq = steady_spiral(model, rp1, mb, roll_angle=gamma, rudder=rudder)
        rho = eq.rp3
        m_bar = model.vehicle.m_bar

        def locked(y, settings):
            r1, g, d, ballast = settings
            r = np.array([r1, rho * math.sin(g), rho * math.cos(g)])
            s = np.zeros(20)
            s[3:7] = quaternion_from_euler(y[0], y[1], 0.0)
            s[7:10], s[10:13], s[13:16] = y[2:5], y[5:8], r
            s[16:19] = m_bar * (s[10:13] + np.cross(s[7:10], r))
            s[19] = ballast
            dd = model.derivatives(s, model.lock_input(s, 0.0, d))
            w1, w2, w3 = y[2:5]
            sf, cf = math.sin(y[0]), math.cos(y[0])
            return np.concatenate([[w1 + (w2 * sf + w3 * cf) * math.tan(y[1]),
                                    w2 * cf - w3 * sf], dd[7:13]])
        y0 = np.concatenate([[eq.roll, eq.pitch], eq.omega, eq.v])
        p0 = np.array([eq.rp1, eq.roll_angle, eq.rudder, eq.mb])
        A, B = locked_linearization(model, eq)
        An = numerical_jacobian(lambda y: locked(y, p0), y0)
        Bn = numerical_jacobian(lambda p: locked(y0, p), p0)
        td = model.vehicle.three_d
        if td.roll_mass is None:
            Bn[:, 1] = 0.0
        if td.rudder is None:
            Bn[:, 2] = 0.0
        assert np.max(np.abs(A - An)) < 1e-6 * np.max(np.abs(An)), name
        assert np.max(np.abs(B - Bn)) < 1e-6 * np.max(np.abs(Bn)), name
        assert A.shape == (len(LOCKED_STATE_NAMES),) * 2
        A9, B9 = locked_linearization(model, eq, heading=True)
        assert ctrb_rank(A9, B9) == 9


def test_straight_glide_linearization_contains_the_planar_one():
    """About ROGUE's -30 deg glide the longitudinal block of the 15-state linearization (paper
    form) is the planar (48) without z': the same A, entry for entry."""
    vehicle = rogue()
    eq2 = paper_glides(vehicle)[-30]
    model = GliderModel3D(vehicle, form='paper')
    eq3 = straight_glide3d(model, eq2.rp1, eq2.mb, rp3=eq2.rp3)
    A, B = linearize_spiral(model, eq3)
    A2, B2 = linearize(vehicle, eq2)
    lon = [1, 3, 5, 7, 8, 10, 11, 13, 14]      # pitch, Omega2, v1, v3, rp1, rp3, pp1, pp3, mb
    assert np.allclose(A[np.ix_(lon, lon)], A2[1:, 1:], rtol=1e-10, atol=1e-12)
    assert np.allclose(B[np.ix_(lon, [0, 2, 3])], B2[1:], rtol=1e-10, atol=1e-12)
    lat = [0, 2, 4, 6, 9, 12]                   # roll, Omega1, Omega3, v2, rp2, pp2
    assert np.max(np.abs(A[np.ix_(lat, lon)])) < 1e-15
    assert np.max(np.abs(A[np.ix_(lon, lat)])) < 1e-15
