"""Steady glide paths, eqs. (33)-(47) of Leonard and Graver (2001)."""

import dataclasses
import math

import numpy as np

from .exceptions import InfeasibleGlideError
from .model import IX, N_STATE

_VERTICAL_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class GlideEquilibrium:
    """A steady glide path (the subscript-d values of section III-A).

    Attributes
    ----------
    xi : float
        Glide path angle [rad], ``xi = theta - alpha``; negative is downward.
    theta, alpha : float
        Pitch and angle of attack [rad].
    speed : float
        Speed through the water V [m/s].
    v1, v3 : float
        Body velocity [m/s].
    rp1, rp3 : float
        Moving-mass position [m].
    pp1, pp3 : float
        Moving-mass momentum [kg m/s].
    mb : float
        Ballast mass [kg].
    m0 : float
        Excess mass ``m_0 = m_v - m`` [kg]; positive means heavy.
    """

    xi: float
    theta: float
    alpha: float
    speed: float
    v1: float
    v3: float
    rp1: float
    rp3: float
    pp1: float
    pp3: float
    mb: float
    m0: float

    def state(self, x=0.0, z=0.0):
        """The full 11-entry model state on this glide, at position (x, z) [m]."""
        s = np.zeros(N_STATE)
        s[IX['x']], s[IX['z']] = x, z
        for name in ('theta', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3', 'mb'):
            s[IX[name]] = getattr(self, name)
        return s

    def as_dict(self):
        """Plain-float mapping of the fields."""
        return dataclasses.asdict(self)

    def limit_violations(self, vehicle):
        """Names of the actuator limits this glide violates (empty when it is flyable)."""
        lim = vehicle.actuators
        out = []
        if not lim.mb_min <= self.mb <= lim.mb_max:
            out.append(f'mb={self.mb:.4g} kg outside [{lim.mb_min}, {lim.mb_max}]')
        if not lim.rp1_min <= self.rp1 <= lim.rp1_max:
            out.append(f'rp1={self.rp1:.4g} m outside [{lim.rp1_min}, {lim.rp1_max}]')
        if not lim.rp3_min <= self.rp3 <= lim.rp3_max:
            out.append(f'rp3={self.rp3:.4g} m outside [{lim.rp3_min}, {lim.rp3_max}]')
        return out


def feasible_glide_angles(vehicle):
    """Bounds of the feasible glide angles, condition (41).

    Returns
    -------
    down_max, up_min : float
        Steady glides exist for ``xi`` in ``[-pi/2, down_max]`` and ``[up_min, pi/2]`` [rad].
    """
    p = vehicle
    k = p.K_L0 / p.K_L
    root = math.sqrt(k * k + p.K_D0 / p.K_D)
    lo = 2.0 * p.K_D / p.K_L * (k - root)
    hi = 2.0 * p.K_D / p.K_L * (k + root)
    return math.atan(lo), math.atan(hi)


def _range_text(vehicle):
    down, up = feasible_glide_angles(vehicle)
    return (f'feasible glide angles are [-90, {math.degrees(down):.2f}] deg (down) and '
            f'[{math.degrees(up):.2f}, 90] deg (up)')


def angle_of_attack(vehicle, xi):
    """Equilibrium angle of attack for glide angle ``xi``, eqs. (40)-(43).

    Takes the root of (40) with the smaller magnitude, as the paper does (the drag model is
    valid only at small angles of attack).

    Parameters
    ----------
    vehicle : Vehicle
    xi : float
        Glide path angle [rad] in [-pi/2, pi/2].

    Returns
    -------
    float
        alpha_d [rad].

    Raises
    ------
    InfeasibleGlideError
        When condition (41) fails; the message gives the feasible range.
    """
    p = vehicle
    if not math.isfinite(xi) or abs(xi) > math.pi / 2 + _VERTICAL_TOL:
        raise InfeasibleGlideError(
            f'glide angle {math.degrees(xi):.6g} deg is outside [-90, 90] deg')
    if abs(abs(xi) - math.pi / 2) <= _VERTICAL_TOL:
        return -p.K_L0 / p.K_L                                                   # (43)
    t = math.tan(xi)
    b = p.K_L / p.K_D * t
    c = (p.K_D0 + p.K_L0 * t) / p.K_D
    disc = b * b - 4.0 * c                                                       # (41)
    if disc < 0.0:
        raise InfeasibleGlideError(
            f'no steady glide at {math.degrees(xi):.4g} deg: condition (41) fails; '
            + _range_text(vehicle))
    if b == 0.0:
        return 0.0                                   # level flight with K_D0 = 0: disc = 0
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    return c / q                                             # smaller-magnitude root of (40)


def _force_coefficient(vehicle, xi, alpha):
    # Second row of (39) divided by V^2: m0 g = (-sin xi D~ + cos xi L~) V^2.
    p = vehicle
    return (-math.sin(xi) * (p.K_D0 + p.K_D * alpha ** 2)
            + math.cos(xi) * (p.K_L0 + p.K_L * alpha))


def steady_glide(vehicle, xi, speed=None, ballast=None, rp3=None, gamma=None, rp1=None):
    """Compute a steady glide path from its glide angle and either its speed or its ballast.

    Parameters
    ----------
    vehicle : Vehicle
    xi : float
        Glide path angle [rad], negative for a downward glide.
    speed : float, optional
        Desired speed V_d [m/s] (> 0); the ballast follows from (44).
    ballast : float, optional
        Ballast mass m_b [kg]; the speed follows from (39). Give exactly one of speed, ballast.
    rp3 : float, optional
        Vertical moving-mass position [m]; r_p1 follows from (46). Default: the vehicle's
        ``actuators.rp3_nominal``.
    gamma : float, optional
        Bottom-heaviness of (45) [m], instead of ``rp3``.
    rp1 : float, optional
        Only for ``theta = +-pi/2``, where (47) fixes r_p3 and r_p1 is free (default 0).

    Returns
    -------
    GlideEquilibrium

    Raises
    ------
    InfeasibleGlideError
        For an infeasible angle (41), a non-positive or non-finite speed, a ballast that
        cannot produce the glide, a non-finite ``rp3``, ``gamma`` or ``rp1``, or a
        vertical glide whose r_p3 violates (47).
    VehicleParameterError
        For a vehicle the planar model cannot represent (``three_d.hull_cg`` or
        ``three_d.D_f`` nonzero): use :func:`~glider_dynamics.spiral.straight_glide3d`.
    """
    p = vehicle
    p.require_planar()
    if (speed is None) == (ballast is None):
        raise InfeasibleGlideError('give exactly one of speed and ballast')
    if rp3 is not None and gamma is not None:
        raise InfeasibleGlideError('give at most one of rp3 and gamma')
    for name, value in (('rp3', rp3), ('gamma', gamma), ('rp1', rp1)):
        if value is not None and not math.isfinite(value):
            raise InfeasibleGlideError(f'{name} must be finite (got {value})')
    xi = float(xi)
    alpha = angle_of_attack(p, xi)
    theta = xi + alpha
    coeff = _force_coefficient(p, xi, alpha)
    neutral = p.neutral_ballast
    if speed is not None:
        speed = float(speed)
        if not math.isfinite(speed) or speed <= 0.0:
            raise InfeasibleGlideError(f'glide speed must be > 0 m/s and finite (got {speed})')
        mb = neutral + coeff * speed ** 2 / p.g                                   # (44)
    else:
        mb = float(ballast)
        if not math.isfinite(mb):
            raise InfeasibleGlideError(f'ballast must be finite (got {mb})')
        m0 = mb - neutral
        v2 = p.g * m0 / coeff if coeff != 0.0 else -1.0
        if not v2 > 0.0:
            need = 'heavy (mb > ' if coeff > 0.0 else 'light (mb < '
            raise InfeasibleGlideError(
                f'ballast {mb:.4g} kg cannot fly a {math.degrees(xi):.4g} deg glide: '
                f'it needs the vehicle {need}{neutral:.4g} kg)')
        speed = math.sqrt(v2)
    v1, v3 = speed * math.cos(alpha), speed * math.sin(alpha)
    c = ((p.m_f3 - p.m_f1) * v1 * v3 + (p.K_M0 + p.K_M * alpha) * speed ** 2) / (p.m_bar * p.g)
    st, ct = math.sin(theta), math.cos(theta)
    if abs(ct) <= _VERTICAL_TOL:
        needed = c / st                                                          # (47)
        if gamma is not None:
            raise InfeasibleGlideError('gamma does not parametrise a glide at theta = +-90 deg')
        rp3 = needed if rp3 is None else float(rp3)
        if abs(rp3 - needed) > 1e-9:
            raise InfeasibleGlideError(
                f'a glide with theta = {math.degrees(theta):.4g} deg needs rp3 = {needed:.6g} m '
                f'by (47) (got {rp3})')
        rp1 = 0.0 if rp1 is None else float(rp1)
    elif gamma is not None:
        rp1 = c * ct - gamma * st                                                # (45)
        rp3 = c * st + gamma * ct
    else:
        rp3 = p.actuators.rp3_nominal if rp3 is None else float(rp3)
        rp1 = -rp3 * math.tan(theta) + c / ct                                   # (46)
    return GlideEquilibrium(
        xi=xi, theta=theta, alpha=alpha, speed=speed, v1=v1, v3=v3, rp1=rp1, rp3=rp3,
        pp1=p.m_bar * v1, pp3=p.m_bar * v3, mb=mb, m0=mb - neutral)


def paper_glides(vehicle, rp3=None, speed=0.30):
    """The four glides of Table II, computed the way the paper does.

    The -30 deg glide is designed for ``speed`` and ``rp3``; the -45 deg glide keeps its
    ballast; the upward glides keep ``rp3`` and the magnitude of ``m_0``.

    Returns
    -------
    dict
        ``{-30: eq, -45: eq, 30: eq, 45: eq}`` keyed by glide angle in degrees.
    """
    down30 = steady_glide(vehicle, math.radians(-30.0), speed=speed, rp3=rp3)
    up_mb = vehicle.neutral_ballast - down30.m0
    return {
        -30: down30,
        -45: steady_glide(vehicle, math.radians(-45.0), ballast=down30.mb, rp3=down30.rp3),
        30: steady_glide(vehicle, math.radians(30.0), ballast=up_mb, rp3=down30.rp3),
        45: steady_glide(vehicle, math.radians(45.0), ballast=up_mb, rp3=down30.rp3),
    }
