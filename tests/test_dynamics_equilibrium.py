"""Steady glide paths (33)-(47) and Table II."""

import math

import numpy as np
import pytest

from glider_dynamics import (
    GliderModel, InfeasibleGlideError, Vehicle, angle_of_attack, feasible_glide_angles,
    paper_glides, rogue, steady_glide)
from glider_dynamics.paper import TABLE_II, table2

from test_dynamics_vehicle import TEST_VEHICLE

# One unit of the last digit Table II prints, per row. The printed table is not consistent
# to half a unit: v1 = V cos(alpha) = 0.298 m/s is printed 0.29, and the 45 deg alpha of
# 3.44 deg (which alone fixes theta = xi + alpha) is printed 3.5 next to theta = -41.5.
LAST_DIGIT = dict(xi=1, theta=0.1, alpha=0.1, V=0.01, v1=0.01, v3=0.01, rp1=0.01, rp3=0.1,
                  pp1=0.01, pp3=0.01, mb=0.01, m0=0.01)


@pytest.mark.parametrize('glide', sorted(TABLE_II))
@pytest.mark.parametrize('var', sorted(LAST_DIGIT))
def test_table_ii_reproduced(glide, var):
    computed = table2(rogue())[glide][var]
    assert abs(computed - TABLE_II[glide][var]) <= LAST_DIGIT[var] * (1 + 1e-9), computed


def test_table_ii_mostly_within_half_a_digit():
    """Most entries round exactly to the printed value; list the ones that do not."""
    computed = table2(rogue())
    off = sorted((g, var) for g in TABLE_II for var in LAST_DIGIT
                 if abs(computed[g][var] - TABLE_II[g][var]) > LAST_DIGIT[var] / 2 + 1e-9)
    # theta and alpha at +-45 deg; v1 at +-30 deg; mb and m0 (1.354 printed 1.36).
    assert off == sorted([(g, v) for g in (-45, 45) for v in ('theta', 'alpha')]
                         + [(g, 'v1') for g in (-30, 30)]
                         + [(g, v) for g in TABLE_II for v in ('mb', 'm0')])


def test_feasible_range_condition_41():
    v = rogue()
    down, up = feasible_glide_angles(v)
    # K_L0 = 0: |xi| > atan(2 (K_D / K_L) sqrt(K_D0 / K_D)).
    bound = math.atan(2 * v.K_D / v.K_L * math.sqrt(v.K_D0 / v.K_D))
    assert up == pytest.approx(bound) and down == pytest.approx(-bound)
    steady_glide(v, down - 1e-6, speed=0.3)
    with pytest.raises(InfeasibleGlideError, match=r'feasible glide angles are \[-90, -16.15\]'):
        steady_glide(v, down + 1e-3, speed=0.3)
    with pytest.raises(InfeasibleGlideError, match='outside'):
        steady_glide(v, math.radians(95), speed=0.3)


def test_alpha_solves_quadratic_40_smaller_root():
    for v in (rogue(), Vehicle.from_yaml(TEST_VEHICLE)):
        for deg in (-80, -45, -30, -20, 20, 30, 45, 80):
            xi = math.radians(deg)
            a = angle_of_attack(v, xi)
            t = math.tan(xi)
            assert a ** 2 + v.K_L / v.K_D * t * a + (v.K_D0 + v.K_L0 * t) / v.K_D == \
                pytest.approx(0.0, abs=1e-12)
            other = -v.K_L / v.K_D * t - a
            assert abs(a) <= abs(other)
            if v.K_L0 == 0:     # (42), the paper's closed form
                cot = 1 / t
                closed = 0.5 * v.K_L / v.K_D * t * (
                    -1 + math.sqrt(1 - 4 * v.K_D / v.K_L ** 2 * cot * (v.K_D0 * cot)))
                assert a == pytest.approx(closed, rel=1e-12)


def test_vertical_glide_43_and_47():
    v = rogue()
    eq = steady_glide(v, -math.pi / 2, speed=0.4, rp1=0.01)
    assert eq.alpha == 0.0 and eq.theta == pytest.approx(-math.pi / 2)
    assert eq.rp3 == pytest.approx(0.0, abs=1e-12)     # symmetric vehicle: (47) gives 0
    assert eq.rp1 == 0.01
    with pytest.raises(InfeasibleGlideError, match=r'needs rp3'):
        steady_glide(v, -math.pi / 2, speed=0.4, rp3=0.04)
    # a NaN is no r_p3 that satisfies (47), and no free r_p1 either
    for kwargs in (dict(rp3=math.nan), dict(rp1=math.nan), dict(rp1=math.inf)):
        name = next(iter(kwargs))
        with pytest.raises(InfeasibleGlideError, match=f'{name} must be finite'):
            steady_glide(v, -math.pi / 2, speed=0.4, **kwargs)
    cambered = Vehicle.from_yaml(TEST_VEHICLE)
    eq = steady_glide(cambered, math.pi / 2, speed=0.3, rp3=0.02)
    assert eq.alpha == pytest.approx(-cambered.K_L0 / cambered.K_L)
    ds = GliderModel(cambered).derivatives(eq.state(), np.zeros(3))
    assert np.max(np.abs(ds[2:])) < 1e-12


def test_speed_ballast_and_gamma_parametrisations_agree():
    v = Vehicle.from_yaml(TEST_VEHICLE)
    xi = math.radians(-35)
    by_speed = steady_glide(v, xi, speed=0.33, rp3=0.025)
    by_ballast = steady_glide(v, xi, ballast=by_speed.mb, rp3=0.025)
    assert by_ballast.speed == pytest.approx(0.33)
    gamma = by_speed.rp3 * math.cos(by_speed.theta) - by_speed.rp1 * math.sin(by_speed.theta)
    by_gamma = steady_glide(v, xi, speed=0.33, gamma=gamma)
    assert by_gamma.rp1 == pytest.approx(by_speed.rp1) and by_gamma.rp3 == pytest.approx(0.025)


@pytest.mark.parametrize('kwargs, match', [
    (dict(speed=0.0), 'speed must be > 0'),
    (dict(speed=-0.1), 'speed must be > 0'),
    (dict(speed=math.nan), 'speed must be > 0'),
    (dict(speed=math.inf), 'speed must be > 0 m/s and finite'),
    (dict(ballast=0.9), 'needs the vehicle heavy'),     # light vehicle cannot glide down
    (dict(), 'exactly one of speed and ballast'),
    (dict(speed=0.3, ballast=1.3), 'exactly one of speed and ballast'),
    (dict(speed=0.3, gamma=math.inf), 'gamma must be finite'),
    (dict(speed=0.3, gamma=math.nan), 'gamma must be finite'),
    (dict(speed=0.3, rp3=math.nan), 'rp3 must be finite'),
])
def test_bad_glide_requests(kwargs, match):
    with pytest.raises(InfeasibleGlideError, match=match):
        steady_glide(rogue(), math.radians(-30), **kwargs)


def test_paper_glides_keep_ballast_and_buoyancy():
    g = paper_glides(rogue())
    assert g[-45].mb == g[-30].mb
    assert g[30].m0 == pytest.approx(-g[-30].m0) and g[45].mb == g[30].mb
    assert all(eq.limit_violations(rogue()) == [] for eq in g.values())
