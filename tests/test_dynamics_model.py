"""Equations of motion (19)-(29), the 1-DOF variant (32) and the RK4 integrator."""

import math

import numpy as np
import pytest

from glider_dynamics import (
    IX, DimensionError, GliderModel, GliderModel1DOF, Vehicle, apply_limits, paper_glides,
    rogue, steady_glide)
from glider_dynamics.model import apply_limits_list

from test_dynamics_vehicle import TEST_VEHICLE


def numerical_jacobian(f, x, h=1e-6):
    """Central differences, column by column."""
    x = np.asarray(x, dtype=float)
    cols = []
    for k in range(len(x)):
        step = np.zeros_like(x)
        step[k] = h * max(1.0, abs(x[k]))
        cols.append((f(x + step) - f(x - step)) / (2 * step[k]))
    return np.column_stack(cols)


def assert_close_relative(analytic, numeric, rel=1e-6):
    scale = max(np.max(np.abs(numeric)), 1e-12)
    assert np.max(np.abs(analytic - numeric)) <= rel * scale, np.max(np.abs(analytic - numeric))


@pytest.fixture(params=['rogue', 'testglider'])
def vehicle(request):
    return rogue() if request.param == 'rogue' else Vehicle.from_yaml(TEST_VEHICLE)


def random_state(rng, vehicle):
    eq = steady_glide(vehicle, math.radians(-30), speed=0.3)
    s = eq.state(x=rng.normal() * 10, z=abs(rng.normal()) * 10)
    return s + rng.normal(size=11) * np.array([0, 0, 0.2, 0.3, 0.05, 0.05, 0.01, 0.01,
                                               0.05, 0.05, 0.1])


def test_analytic_jacobian_matches_numerical(vehicle):
    rng = np.random.default_rng(20011)
    model = GliderModel(vehicle)
    for _ in range(20):
        s = random_state(rng, vehicle)
        u = rng.normal(size=3) * np.array([0.5, 0.5, 0.02])
        A, B = model.jacobian(s, u)
        assert_close_relative(A, numerical_jacobian(lambda x: model.derivatives(x, u), s))
        assert_close_relative(B, numerical_jacobian(lambda w: model.derivatives(s, w), u))


def test_equilibrium_is_a_fixed_point(vehicle):
    model = GliderModel(vehicle)
    for deg in (-30, -45, 30, 45):
        eq = steady_glide(vehicle, math.radians(deg), speed=0.3)
        ds = model.derivatives(eq.state(), np.zeros(3))
        assert np.max(np.abs(ds[2:])) < 1e-12
        # Inertial velocity along the glide angle: dx/dt = V cos xi, dz/dt = -V sin xi.
        assert ds[IX['x']] == pytest.approx(0.3 * math.cos(eq.xi))
        assert ds[IX['z']] == pytest.approx(-0.3 * math.sin(eq.xi))


def test_rhs_matches_equations_by_hand():
    """A spot check of (22)-(24) written out independently."""
    v = rogue()
    s = np.array([0, 0, -0.3, 0.1, 0.3, 0.04, 0.01, 0.03, 0.6, 0.05, 1.2])
    u = np.array([0.2, -0.1, 0.01])
    _, _, th, w, v1, v3, r1, r3, p1, p3, mb = s
    m1, m3, m0 = v.m_h + mb + v.m_f1, v.m_h + mb + v.m_f3, v.m_h + mb + v.m_bar - v.m
    a = math.atan(v3 / v1)
    V2 = v1 ** 2 + v3 ** 2
    D, L, M = (v.K_D0 + v.K_D * a ** 2) * V2, v.K_L * a * V2, v.K_M * a * V2
    d = GliderModel(v).derivatives(s, u)
    assert d[IX['omega2']] == pytest.approx(
        ((m3 - m1) * v1 * v3 - v.m_bar * v.g * (r1 * math.cos(th) + r3 * math.sin(th)) + M
         - r3 * u[0] + r1 * u[1]) / v.J2)
    assert d[IX['v1']] == pytest.approx(
        (-m3 * v3 * w - p3 * w - m0 * v.g * math.sin(th) + L * math.sin(a) - D * math.cos(a)
         - u[0]) / m1)
    assert d[IX['v3']] == pytest.approx(
        (m1 * v1 * w + p1 * w + m0 * v.g * math.cos(th) - L * math.cos(a) - D * math.sin(a)
         - u[1]) / m3)
    assert d[IX['pp1']] == u[0] and d[IX['mb']] == u[2]


def test_water_current_moves_the_vehicle_only():
    v = rogue()
    eq = steady_glide(v, math.radians(-30), speed=0.3)
    still = GliderModel(v).derivatives(eq.state(), np.zeros(3))
    moving = GliderModel(v, current=(0.0, -0.05)).derivatives(eq.state(), np.zeros(3))
    assert moving[IX['z']] == pytest.approx(still[IX['z']] - 0.05)
    assert np.array_equal(moving[2:], still[2:])


def _paper_z_form(vehicle, s_full, u1):
    """(Omega2', v3') from the Z-matrix equation of section II, with the signs of the
    dr_p1/dt terms as they follow from differentiating (32)."""
    p = vehicle
    _, _, th, w, v1, v3, r1, r3, p1, _, mb = s_full
    m1, m3, m0 = p.m_h + mb + p.m_f1, p.m_h + mb + p.m_f3, p.m_h + mb + p.m_bar - p.m
    a = math.atan2(v3, v1)
    V2 = v1 * v1 + v3 * v3
    D, L, M = ((p.K_D0 + p.K_D * a * a) * V2, (p.K_L0 + p.K_L * a) * V2,
               (p.K_M0 + p.K_M * a) * V2)
    f1 = ((m3 - m1) * v1 * v3 - p.m_bar * p.g * (r1 * math.cos(th) + r3 * math.sin(th)) + M
          - r3 * u1)
    f2 = m1 * v1 * w + p1 * w + m0 * p.g * math.cos(th) - L * math.cos(a) - D * math.sin(a)
    r1dot = p1 / p.m_bar - v1 - r3 * w
    Z = np.array([[1 + p.m_bar * r1 ** 2 / p.J2, -p.m_bar * r1 / p.J2],
                  [-p.m_bar * r1 / m3, 1 + p.m_bar / m3]])
    rhs = np.array([(f1 - r1 * p.m_bar * w * r1dot) / p.J2, (f2 + p.m_bar * w * r1dot) / m3])
    return np.linalg.solve(Z, rhs)


def test_one_dof_model_matches_z_matrix_form_and_constraint(vehicle):
    rng = np.random.default_rng(32)
    for _ in range(10):
        full = random_state(rng, vehicle)
        model = GliderModel1DOF(vehicle, rp3=full[IX['rp3']])
        s = model.reduce(full)
        u = np.array([rng.normal() * 0.3, rng.normal() * 0.01])
        d = model.derivatives(s, u)
        names = ('x', 'z', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'pp1', 'mb')
        wdot, v3dot = d[names.index('omega2')], d[names.index('v3')]
        expected = _paper_z_form(vehicle, model.embed(s), u[0])
        assert wdot == pytest.approx(expected[0], rel=1e-10, abs=1e-12)
        assert v3dot == pytest.approx(expected[1], rel=1e-10, abs=1e-12)
        # The constraint force really holds r_p3 still in the full model.
        u3 = model.constraint_input(s, u)
        dfull = GliderModel(vehicle).derivatives(model.embed(s), (u[0], u3, u[1]))
        assert abs(dfull[IX['rp3']]) < 1e-12
        # and equals d/dt of (32): P_p3 = m_bar (v3 - r_p1 Omega2).
        r1dot = d[names.index('rp1')]
        assert u3 == pytest.approx(vehicle.m_bar * (v3dot - r1dot * s[3] - s[6] * wdot))


def test_one_dof_jacobian_matches_numerical(vehicle):
    rng = np.random.default_rng(8)
    for _ in range(10):
        full = random_state(rng, vehicle)
        model = GliderModel1DOF(vehicle, rp3=full[IX['rp3']])
        s = model.reduce(full)
        u = np.array([rng.normal() * 0.3, rng.normal() * 0.01])
        A, B = model.jacobian(s, u)
        assert_close_relative(A, numerical_jacobian(lambda x: model.derivatives(x, u), s))
        assert_close_relative(B, numerical_jacobian(lambda w: model.derivatives(s, w), u))


def test_rk4_is_deterministic_and_fourth_order():
    v = rogue()
    model = GliderModel(v)
    s0 = paper_glides(v)[-45].state()
    u = np.array([0.3, -0.1, 0.01])
    a = model.integrate(s0, u, 2.0, 0.01)
    b = model.integrate(s0, u, 2.0, 0.01)
    assert np.array_equal(a, b)
    ref = model.integrate(s0, u, 2.0, 0.0025)
    e1 = np.max(np.abs(model.integrate(s0, u, 2.0, 0.08) - ref))
    e2 = np.max(np.abs(model.integrate(s0, u, 2.0, 0.04) - ref))
    assert 10 < e1 / e2 < 22     # 2^4 = 16 for a fourth-order method
    assert np.allclose(model.step(s0, u, 0.01), model.integrate(s0, u, 0.01, 0.01))


def test_fast_rk4_gives_the_bits_of_rk4_over_the_right_hand_side(vehicle):
    """The simulator's RK4 (inlined, on floats) is bitwise RK4 written over ``_rhs``."""
    rng = np.random.default_rng(11)
    for current in ((0.0, 0.0), (0.05, -0.02)):
        model = GliderModel(vehicle, current)
        for _ in range(200):
            s = random_state(rng, vehicle).tolist()
            u = (rng.normal() * 0.5, rng.normal() * 0.5, rng.normal() * 0.01)
            h, n = float(rng.choice([0.02, 0.01, 0.1 / 3])), int(rng.integers(1, 6))
            ref = s
            for _ in range(n):
                ref = model._rk4_reference(ref, *u, h)
            assert model._rk4(s, *u, h, n) == ref
        assert np.array_equal(model.integrate(np.array(s), u, 5 * h, h),
                              np.array(model._rk4(s, *u, h, 5)))


def test_rk4_with_the_limits_is_the_substeps_with_apply_limits(vehicle):
    """The simulator's kernel call (limits at every step) gives the bits of single RK4 steps
    with the pump cut at the tank's ends and apply_limits_list after each, and the same
    limited states in the order they first occur."""
    rng = np.random.default_rng(13)
    lim = vehicle.actuators
    model = GliderModel(vehicle)
    limited = set()
    for _ in range(300):
        s = random_state(rng, vehicle)
        # Start near or beyond the stops and drive into them hard.
        s[IX['rp1']] = rng.choice([lim.rp1_min, lim.rp1_max, s[IX['rp1']]]) \
            + rng.normal() * 2e-3
        s[IX['rp3']] = rng.choice([lim.rp3_min, lim.rp3_max, s[IX['rp3']]]) \
            + rng.normal() * 2e-3
        s[IX['mb']] = rng.choice([lim.mb_min, lim.mb_max, s[IX['mb']]]) + rng.normal() * 1e-3
        s = s.tolist()
        u = (rng.normal() * 2.0, rng.normal() * 2.0, rng.normal() * 0.05)
        h, n = 0.02, int(rng.integers(1, 6))
        ref, ref_hits = s, []
        for _ in range(n):
            u4 = u[2]
            mb = ref[IX['mb']]
            if (mb >= lim.mb_max and u4 > 0.0) or (mb <= lim.mb_min and u4 < 0.0):
                u4 = 0.0
                ref_hits += [] if 'mb' in ref_hits else ['mb']
            ref, stops = apply_limits_list(vehicle, model._rk4(ref, u[0], u[1], u4, h))
            ref_hits += [name for name in stops if name not in ref_hits]
        hits = []
        assert model._rk4(s, *u, h, n, hits) == ref and hits == ref_hits
        limited.update(hits)
    assert limited == {'rp1', 'rp3', 'mb'}


def test_limits_on_arrays_and_on_lists_agree(vehicle):
    rng = np.random.default_rng(12)
    for _ in range(300):
        s = random_state(rng, vehicle) * rng.choice([1.0, 4.0, -4.0], size=11)
        limited, hit = apply_limits(vehicle, s)
        as_list, hit_list = apply_limits_list(vehicle, s.tolist())
        assert hit == hit_list and limited.tolist() == as_list


def test_shape_errors():
    model = GliderModel(rogue())
    with pytest.raises(DimensionError):
        model.derivatives(np.zeros(10), np.zeros(3))
    with pytest.raises(DimensionError):
        model.step(np.zeros(11), np.zeros(2), 0.1)
    with pytest.raises(ValueError):
        model.integrate(np.zeros(11), np.zeros(3), 1.0, 0.0)


def test_apply_limits_hard_stops():
    v = rogue()
    lim = v.actuators
    s = paper_glides(v)[-30].state()
    s[IX['rp1']] = lim.rp1_max + 0.01
    s[IX['mb']] = lim.mb_max + 0.1
    out, hit = apply_limits(v, s)
    assert set(hit) == {'rp1', 'mb'}
    assert out[IX['rp1']] == lim.rp1_max and out[IX['mb']] == lim.mb_max
    # No relative velocity into the stop afterwards, from (25).
    d = GliderModel(v).derivatives(out, np.zeros(3))
    assert d[IX['rp1']] == pytest.approx(0.0, abs=1e-12)
    inside, hit = apply_limits(v, paper_glides(v)[-30].state())
    assert hit == ()


@pytest.mark.parametrize('rp1', [0.01, -0.02, 0.05])
def test_a_floating_glider_with_the_mass_off_centre_is_at_rest(rp1):
    """floating_state is 'the glider at rest at the surface'. With the waterplane
    hydrostatics (the default) and the mass off centre it balanced the mass against gravity
    alone (pitch atan2(-rp1, rp3): -45 deg for the Slocum's rp3 of 1 cm and rp1 = 1 cm) and
    left out the buoyancy's own moment, so the state was not at rest (dOmega2/dt = 8
    rad/s^2). The model's right-hand side at the state it returns is zero."""
    from glider_dynamics.surface import HullSurface, SurfaceGliderModel, floating_state
    from glider_dynamics.vehicle import slocum_shallow
    vehicle = slocum_shallow()
    surface = HullSurface(0.107)
    s = floating_state(vehicle, surface, rp1=rp1)
    assert s[IX['rp1']] == rp1 and s[IX['mb']] == vehicle.actuators.mb_min
    d = SurfaceGliderModel(vehicle, surface).derivatives(s, np.zeros(3))
    assert np.max(np.abs(d)) < 1e-10
    assert math.copysign(1.0, -s[IX['theta']]) == math.copysign(1.0, rp1)   # nose down
    level = floating_state(vehicle, HullSurface(0.107, waterplane=False), rp1=rp1)
    assert level[IX['theta']] == math.atan2(-rp1, vehicle.actuators.rp3_nominal)
