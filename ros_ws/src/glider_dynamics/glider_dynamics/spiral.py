"""Steady spirals (helical glides) of the 3-D model, their inverse and their linearization.

A steady spiral is a relative equilibrium of (18): the body velocity ``v``, angular velocity
``Omega``, roll and pitch are constant, the heading turns at the rate ``omega`` and the
vehicle descends (or climbs) along a helix about a vertical axis. With ``zeta = R^T k`` the
direction of gravity in the body, ``Omega = omega zeta``; the moving mass is at rest in the
body at its settings, so ``P_p = m_bar (v + Omega x r_p)`` and ``u_bar = dP_p/dt = 0``.
The unknowns ``(V, alpha, beta, roll, pitch, omega)`` solve the six equations
``dv/dt = 0``, ``dOmega/dt = 0`` of the model itself (:class:`GliderModel3D`, either form).

:func:`steady_spiral` solves them for the actuator settings (moving-mass position ``rp1``,
roll-mass angle or rudder angle, ballast), by continuation in the turning setting from the
straight glide of the same ``rp1`` and ballast. :func:`spiral_for` is the inverse: the
settings for a turning radius and glide angle at a given ballast or speed.
:func:`linearize_spiral` and :func:`locked_linearization` linearize about a spiral (the
heading and position are cyclic and dropped); :func:`spiral_modes` are the eigenvalues of
the vehicle with its actuators fixed.

Conventions: ``omega > 0`` turns to starboard (clockwise seen from above); the glide angle
is negative downward; the radius is the horizontal speed through the water over
``|omega|`` (a uniform current only carries the helix). The displaced mass is taken at the
depth given (a spiral with a depth-dependent displaced mass is not steady).
"""

import dataclasses
import math
from typing import Optional

import numpy as np

from . import buoyancy
from .equilibrium import _force_coefficient, angle_of_attack, feasible_glide_angles
from .exceptions import InfeasibleGlideError, InfeasibleSpiralError, VehicleParameterError
from .model3d import GliderModel3D, mass_position, quaternion_from_euler

#: The unknowns of a spiral, in the order of :attr:`SpiralEquilibrium.unknowns`.
SPIRAL_UNKNOWNS = ('speed', 'alpha', 'beta', 'roll', 'pitch', 'turn_rate')
#: State of :func:`linearize_spiral`: roll, pitch and the 3-D state without position,
#: attitude quaternion and heading.
SPIRAL_STATE_NAMES = ('roll', 'pitch', 'omega1', 'omega2', 'omega3', 'v1', 'v2', 'v3',
                      'rp1', 'rp2', 'rp3', 'pp1', 'pp2', 'pp3', 'mb')
#: State of :func:`locked_linearization` (the mass locked at its settings, ballast fixed).
LOCKED_STATE_NAMES = ('roll', 'pitch', 'omega1', 'omega2', 'omega3', 'v1', 'v2', 'v3')
#: Inputs of :func:`locked_linearization`: the actuator settings.
SETTING_NAMES = ('rp1', 'roll_angle', 'rudder', 'mb')

_TOL = 1e-10          # residual [m/s^2, rad/s^2] accepted as an equilibrium
_STEP = math.radians(3.0)


@dataclasses.dataclass(frozen=True)
class SpiralEquilibrium:
    """A steady spiral of the 3-D model.

    Attributes
    ----------
    vehicle, form : str
        The vehicle's name and the model's form.
    rp1, roll_angle, rudder, mb, rp3 : float
        Settings: moving-mass position along e1 [m], roll-mass angle [rad], rudder angle
        [rad], ballast [kg] and the mass's offset below the e1 axis [m].
    speed, alpha, beta : float
        Speed through the water [m/s], angle of attack and sideslip [rad].
    roll, pitch : float
        Attitude [rad] (the heading turns).
    turn_rate : float
        Heading rate ``omega`` [rad/s], positive to starboard.
    glide_angle : float
        Angle of the velocity below the horizontal [rad], negative downward.
    radius : float
        Turning radius [m] (``inf`` for a straight glide).
    m0 : float
        Excess mass [kg].
    v, omega, rp, pp : tuple of 3 float
        Body velocity [m/s], angular velocity [rad/s], moving-mass position [m] and
        momentum [kg m/s].
    depth : float
        Depth [m] at which the displaced mass was taken.
    """

    vehicle: str
    form: str
    rp1: float
    roll_angle: float
    rudder: float
    mb: float
    rp3: float
    speed: float
    alpha: float
    beta: float
    roll: float
    pitch: float
    turn_rate: float
    glide_angle: float
    radius: float
    m0: float
    v: tuple
    omega: tuple
    rp: tuple
    pp: tuple
    depth: float = 0.0

    @property
    def unknowns(self):
        """``(speed, alpha, beta, roll, pitch, turn_rate)``."""
        return tuple(getattr(self, n) for n in SPIRAL_UNKNOWNS)

    @property
    def descent_rate(self):
        """Vertical speed through the water [m/s], positive down."""
        return -self.speed * math.sin(self.glide_angle)

    @property
    def period(self):
        """Time of one turn [s] (``inf`` for a straight glide)."""
        return 2 * math.pi / abs(self.turn_rate) if self.turn_rate else math.inf

    def state(self, x=0.0, y=0.0, z=None, heading=0.0) -> np.ndarray:
        """The 20-entry 3-D state on this spiral, at position (x, y, z) [m] and heading
        [rad] (default depth: the spiral's)."""
        s = np.zeros(20)
        s[0], s[1], s[2] = x, y, self.depth if z is None else z
        s[3:7] = quaternion_from_euler(self.roll, self.pitch, heading)
        s[7:10], s[10:13], s[13:16], s[16:19] = self.omega, self.v, self.rp, self.pp
        s[19] = self.mb
        return s

    def settings(self):
        """``{'rp1', 'roll_angle', 'rudder', 'mb'}`` of this spiral."""
        return {n: getattr(self, n) for n in SETTING_NAMES}

    def center(self, x=0.0, y=0.0, heading=0.0):
        """Horizontal position [m] of the helix axis for the vehicle at (x, y) with this
        heading [rad] (None for a straight glide)."""
        if not self.turn_rate:
            return None
        vel = self._inertial_velocity(heading)
        course = math.atan2(vel[1], vel[0])
        side = 1.0 if self.turn_rate > 0 else -1.0
        return (x - side * self.radius * math.sin(course),
                y + side * self.radius * math.cos(course))

    def _inertial_velocity(self, heading=0.0):
        from .model3d import rotation_matrix
        return rotation_matrix(quaternion_from_euler(self.roll, self.pitch, heading)) \
            @ np.array(self.v)

    def as_dict(self):
        """Plain mapping of the fields (tuples as lists, infinity as None)."""
        out = {}
        for key, value in dataclasses.asdict(self).items():
            if isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, float) and not math.isfinite(value):
                value = None
            out[key] = value
        return out

    def limit_violations(self, vehicle):
        """Actuator limits the spiral's settings violate (empty when it is flyable)."""
        lim, td = vehicle.actuators, vehicle.require_3d()
        out = []
        if not lim.mb_min <= self.mb <= lim.mb_max:
            out.append(f'mb={self.mb:.4g} kg outside [{lim.mb_min}, {lim.mb_max}]')
        if not lim.rp1_min <= self.rp1 <= lim.rp1_max:
            out.append(f'rp1={self.rp1:.4g} m outside [{lim.rp1_min}, {lim.rp1_max}]')
        if not lim.rp3_min <= self.rp3 <= lim.rp3_max:
            out.append(f'rp3={self.rp3:.4g} m outside [{lim.rp3_min}, {lim.rp3_max}]')
        if td.roll_mass is not None and abs(self.roll_angle) > td.roll_mass.angle_max:
            out.append(f'roll-mass angle {math.degrees(self.roll_angle):.4g} deg beyond '
                       f'{math.degrees(td.roll_mass.angle_max):.4g} deg')
        if td.rudder is not None and abs(self.rudder) > td.rudder.angle_max:
            out.append(f'rudder {math.degrees(self.rudder):.4g} deg beyond '
                       f'{math.degrees(td.rudder.angle_max):.4g} deg')
        return out


# -- the equations ------------------------------------------------------------------------------
def _state(model, x, rp, mb, depth):
    V, a, b, phi, th, w = x
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    v = np.array([V * ca * cb, V * sb, V * sa * cb])
    zeta = np.array([-math.sin(th), math.sin(phi) * math.cos(th),
                     math.cos(phi) * math.cos(th)])
    W = w * zeta
    s = np.zeros(20)
    s[2] = depth
    s[3:7] = quaternion_from_euler(phi, th, 0.0)
    s[7:10], s[10:13], s[13:16] = W, v, rp
    s[16:19] = model.vehicle.m_bar * (v + np.cross(W, rp))
    s[19] = mb
    return s


def _residual(model, x, rp, mb, rudder, depth):
    d = model.derivatives(_state(model, x, rp, mb, depth), (0.0, 0.0, 0.0, 0.0, rudder))
    return d[7:13]


def _glide_angle_of(x):
    V, a, b, phi, th, _ = x
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    # vertical component of R v (down): zeta . v
    vz = V * (-math.sin(th) * ca * cb + math.sin(phi) * math.cos(th) * sb
              + math.cos(phi) * math.cos(th) * sa * cb)
    return -math.asin(max(-1.0, min(1.0, vz / V)))


def _jac(fun, x, h=1e-7):
    x = np.asarray(x, dtype=float)
    cols = []
    for k in range(len(x)):
        step = h * max(1.0, abs(x[k]))
        e = np.zeros_like(x)
        e[k] = step
        cols.append((fun(x + e) - fun(x - e)) / (2 * step))
    return np.column_stack(cols)


def _newton(fun, x0):
    """Solve ``fun(x) = 0`` (scipy hybr with a central-difference Jacobian); the root or
    None."""
    try:
        from scipy.optimize import root     # imported here: the nodes never need it
        sol = root(fun, x0, jac=lambda x: _jac(fun, x), method='hybr',
                   options={'xtol': 1e-13, 'maxfev': 400})
    except (ValueError, ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError):
        return None
    if not np.all(np.isfinite(sol.x)) or np.max(np.abs(fun(sol.x))) > _TOL:
        return None
    return sol.x


def _check_finite(**values):
    # NaN passes every comparison's else branch: it would fly on as a setting or depth
    for name, value in values.items():
        if value is not None and not math.isfinite(value):
            raise InfeasibleSpiralError(f'{name} must be finite (got {value})')


def _check_model(model):
    if not isinstance(model, GliderModel3D):
        raise TypeError('steady spirals need a GliderModel3D (glider_dynamics.model3d)')


def straight_glide3d(model, rp1, mb, rp3=None, depth=0.0):
    """The straight glide of the 3-D model with the mass at ``(rp1, 0, rp3)`` and ballast
    ``mb``: a :class:`SpiralEquilibrium` with zero turn rate.

    The force balance gives speed and angle of attack for each glide angle (39)-(43); the
    glide angle is the root of the pitch moment, searched over the feasible angles of the
    sign of ``m_0``.

    Raises
    ------
    InfeasibleSpiralError
        At neutral buoyancy, or when no glide angle trims the pitch moment.
    """
    from scipy.optimize import brentq
    _check_model(model)
    p = model.vehicle
    rp = mass_position(p, rp1, 0.0, rp3)
    m0 = buoyancy.excess_mass(p, mb, depth, model.displaced_mass)
    if abs(m0) < 1e-9:
        raise InfeasibleSpiralError(
            f'ballast {mb:.6g} kg makes {p.name} neutrally buoyant: it does not glide')
    down, up = feasible_glide_angles(p)
    eps = 1e-4
    lo, hi = (-math.pi / 2 + eps, down - eps) if m0 > 0 else (up + eps, math.pi / 2 - eps)

    def unknowns(xi):
        alpha = angle_of_attack(p, xi)
        coeff = _force_coefficient(p, xi, alpha)
        V = math.sqrt(p.g * m0 / coeff)
        return np.array([V, alpha, 0.0, 0.0, xi + alpha, 0.0])

    def pitch(xi):
        return _residual(model, unknowns(xi), rp, mb, 0.0, depth)[1]

    grid = np.linspace(lo, hi, 241)
    values = [pitch(x) for x in grid]
    roots = []
    for k in range(len(grid) - 1):
        if values[k] == 0.0:
            roots.append(grid[k])
        elif values[k] * values[k + 1] < 0.0:
            roots.append(brentq(pitch, grid[k], grid[k + 1], xtol=1e-15, rtol=1e-15))
    if not roots:
        raise InfeasibleSpiralError(
            f'no straight glide of {p.name} with rp1 = {rp1:.6g} m and mb = {mb:.6g} kg: no '
            f'{"downward" if m0 > 0 else "upward"} glide angle trims the pitch moment')
    xi = min(roots, key=lambda r: abs(unknowns(r)[1]))
    x = unknowns(xi)
    x = _newton(lambda y: _residual(model, y, rp, mb, 0.0, depth), x)
    if x is None:
        raise InfeasibleSpiralError(f'the straight glide of {p.name} did not converge')
    return _equilibrium(model, x, rp1, 0.0, 0.0, mb, rp, depth)


def _equilibrium(model, x, rp1, roll_angle, rudder, mb, rp, depth):
    p = model.vehicle
    s = _state(model, x, rp, mb, depth)
    V, a, b, phi, th, w = (float(c) for c in x)
    xi = _glide_angle_of(x)
    radius = V * math.cos(xi) / abs(w) if abs(w) > 1e-15 else math.inf
    return SpiralEquilibrium(
        vehicle=p.name, form=model.form, rp1=float(rp1), roll_angle=float(roll_angle),
        rudder=float(rudder), mb=float(mb),
        # the signed offset below e1 of mass_position (a radius would lose a negative one)
        rp3=float(rp[1] * math.sin(roll_angle) + rp[2] * math.cos(roll_angle)), speed=V,
        alpha=a, beta=b, roll=phi, pitch=th, turn_rate=w, glide_angle=xi, radius=radius,
        m0=buoyancy.excess_mass(p, mb, depth, model.displaced_mass),
        v=tuple(float(c) for c in s[10:13]), omega=tuple(float(c) for c in s[7:10]),
        rp=tuple(float(c) for c in rp), pp=tuple(float(c) for c in s[16:19]),
        depth=float(depth))


def steady_spiral(model, rp1: float, mb: float, roll_angle: float = 0.0, rudder: float = 0.0,
                  rp3: Optional[float] = None, depth: float = 0.0,
                  initial: Optional[SpiralEquilibrium] = None) -> SpiralEquilibrium:
    """The steady spiral for the actuator settings.

    Parameters
    ----------
    model : GliderModel3D
    rp1 : float
        Moving-mass position along e1 [m].
    mb : float
        Ballast [kg].
    roll_angle : float
        Roll-mass angle [rad] (positive: mass to starboard); needs ``three_d.roll_mass``.
    rudder : float
        Rudder angle [rad] (positive turns to starboard); needs ``three_d.rudder``.
    rp3 : float, optional
        Offset of the mass below e1 [m] (default ``rp3_nominal``).
    depth : float
        Depth [m] of the displaced mass.
    initial : SpiralEquilibrium, optional
        A spiral of the same ``rp1``, ``mb`` and ``rp3`` to continue from (sweeps); default
        the straight glide.

    Returns
    -------
    SpiralEquilibrium

    Raises
    ------
    InfeasibleSpiralError
        For a setting, ``rp3`` or ``depth`` that is not finite, when there is no straight
        glide to start from, or when the continuation in the turning setting loses the
        spiral (the message gives the last setting reached).
    VehicleParameterError
        When the vehicle lacks the actuator a setting needs.
    """
    _check_model(model)
    p = model.vehicle
    td = p.require_3d()
    _check_finite(roll_angle=roll_angle, rudder=rudder, rp1=rp1, mb=mb, rp3=rp3, depth=depth)
    if rudder != 0.0 and td.rudder is None:
        raise VehicleParameterError(f'vehicle {p.name} has no rudder (three_d.rudder)',
                                    'three_d.rudder')
    mass_position(p, rp1, roll_angle, rp3)              # checks the actuators
    if initial is None:
        start = straight_glide3d(model, rp1, mb, rp3, depth)
        g0, d0 = 0.0, 0.0
    else:
        start, g0, d0 = initial, initial.roll_angle, initial.rudder
    x = np.array(start.unknowns)
    if roll_angle == g0 and rudder == d0:
        if initial is None:
            return start
    frac, step = 0.0, None
    span = max(abs(roll_angle - g0), abs(rudder - d0))
    step = min(1.0, _STEP / span) if span > 0 else 1.0
    while frac < 1.0:
        trial = min(1.0, frac + step)
        g = g0 + trial * (roll_angle - g0)
        d = d0 + trial * (rudder - d0)
        rp = mass_position(p, rp1, g, rp3)
        y = _newton(lambda z: _residual(model, z, rp, mb, d, depth), x)
        if y is None or not _plausible(y):
            step *= 0.5
            if step * span < 1e-5:
                reached = g0 + frac * (roll_angle - g0), d0 + frac * (rudder - d0)
                what = (f'roll-mass angle {math.degrees(roll_angle):.4g} deg'
                        if roll_angle != g0 else f'rudder {math.degrees(rudder):.4g} deg')
                last = (f'{math.degrees(reached[0]):.4g} deg' if roll_angle != g0
                        else f'{math.degrees(reached[1]):.4g} deg')
                raise InfeasibleSpiralError(
                    f'no steady spiral of {p.name} at {what} (rp1 {rp1:.6g} m, mb '
                    f'{mb:.6g} kg): the spirals end at {last}')
            continue
        x, frac = y, trial
        step = min(1.0, 2 * step)
    rp = mass_position(p, rp1, roll_angle, rp3)
    return _equilibrium(model, x, rp1, roll_angle, rudder, mb, rp, depth)


def _plausible(x):
    V, a, b, phi, th, _ = x
    return V > 1e-3 and abs(a) < 1.0 and abs(b) < 1.0 and abs(th) < math.pi / 2 - 1e-3 \
        and abs(phi) < math.pi / 2


def sweep_spirals(model, rp1, mb, roll_angles=None, rudders=None, rp3=None, depth=0.0):
    """Spirals along a sequence of roll-mass angles (or rudder angles), each continued from
    the one before. Returns a list with None where no spiral exists (the sweep goes on from
    the last spiral found)."""
    if (roll_angles is None) == (rudders is None):
        raise ValueError('give exactly one of roll_angles and rudders')
    values = roll_angles if roll_angles is not None else rudders
    out, last = [], None
    for value in values:
        kwargs = {'roll_angle': value} if roll_angles is not None else {'rudder': value}
        try:
            eq = steady_spiral(model, rp1, mb, rp3=rp3, depth=depth, initial=last, **kwargs)
        except InfeasibleGlideError:
            eq = None
        out.append(eq)
        last = eq if eq is not None else last
    return out


# -- the inverse --------------------------------------------------------------------------------
def spiral_for(model, radius: float, glide_angle: float, mb: Optional[float] = None,
               speed: Optional[float] = None, turn: Optional[str] = None,
               direction: int = 1, rp3: Optional[float] = None,
               depth: float = 0.0) -> SpiralEquilibrium:
    """The settings of a spiral with the given turning radius and glide angle.

    Parameters
    ----------
    model : GliderModel3D
    radius : float
        Turning radius [m], > 0.
    glide_angle : float
        Glide angle [rad], negative downward (its sign must match the buoyancy).
    mb, speed : float
        Give exactly one: the ballast [kg], or the speed [m/s] (the ballast follows).
    turn : str, optional
        ``'roll_mass'`` or ``'rudder'``; default the vehicle's first turning actuator.
    direction : int
        +1 turns to starboard, -1 to port.
    rp3 : float, optional
        Offset of the mass below e1 [m] (default ``rp3_nominal``).

    Returns
    -------
    SpiralEquilibrium
        Its settings (``rp1``, ``roll_angle`` or ``rudder``, ``mb``) fly the spiral; check
        :meth:`SpiralEquilibrium.limit_violations`.

    Raises
    ------
    InfeasibleSpiralError
        For a bad radius or glide angle, a ballast, speed, ``rp3`` or ``depth`` that is not
        finite, or when no spiral of that radius exists at that
        glide angle (the message gives the tightest radius reached).
    """
    _check_model(model)
    p = model.vehicle
    td = p.require_3d()
    if (mb is None) == (speed is None):
        raise InfeasibleSpiralError('give exactly one of mb and speed')
    if not (math.isfinite(radius) and radius > 0.0):
        raise InfeasibleSpiralError(f'the radius must be > 0 m and finite (got {radius})')
    _check_finite(glide_angle=glide_angle, mb=mb, rp3=rp3, depth=depth)
    if direction not in (1, -1):
        raise ValueError(f'direction must be +1 or -1 (got {direction})')
    turn = turn or (td.turning[0] if td.turning else None)
    if turn not in td.turning:
        raise VehicleParameterError(
            f'vehicle {p.name} has no {turn or "turning actuator"} (three_d.roll_mass or '
            'three_d.rudder)', f'three_d.{turn or "roll_mass"}')
    xi = float(glide_angle)
    alpha = angle_of_attack(p, xi)                       # raises InfeasibleGlideError
    coeff = _force_coefficient(p, xi, alpha)
    base = p.m_h + p.m_bar - buoyancy.displaced_mass(p, depth, model.displaced_mass)
    if speed is not None:
        if not (math.isfinite(speed) and speed > 0.0):
            raise InfeasibleSpiralError(f'speed must be > 0 m/s and finite (got {speed})')
        mb = coeff * speed ** 2 / p.g - base
    m0 = base + mb
    V2 = p.g * m0 / coeff if coeff != 0.0 else -1.0
    if not V2 > 0.0:
        raise InfeasibleSpiralError(
            f'ballast {mb:.4g} kg cannot fly a {math.degrees(xi):.4g} deg glide: it needs '
            f'the vehicle {"heavy" if coeff > 0 else "light"}')
    V = math.sqrt(V2)
    # The straight glide at this angle: rp1 from the pitch moment (affine in rp1).
    x0 = np.array([V, alpha, 0.0, 0.0, xi + alpha, 0.0])

    def pitch(r1):
        return _residual(model, x0, mass_position(p, r1, 0.0, rp3), mb, 0.0, depth)[1]
    a0, a1 = pitch(0.0), pitch(0.1)
    rp1 = -a0 * 0.1 / (a1 - a0)
    fix_speed = speed is not None

    def unpack(y):
        if fix_speed:
            x = np.concatenate([[speed], y[:5]])
            return x, y[5], y[6], y[7]
        return y[:6], y[6], y[7], mb

    def residual(y, kappa):
        x, setting, r1, ballast = unpack(y)
        g, d = (setting, 0.0) if turn == 'roll_mass' else (0.0, setting)
        rp = mass_position(p, r1, g, rp3)
        res = _residual(model, x, rp, ballast, d, depth)
        xi_y = _glide_angle_of(x)
        return np.concatenate([res, [xi_y - xi,
                                     x[5] - direction * kappa * x[0] * math.cos(xi_y)]])

    y = (np.concatenate([x0[1:], [0.0, rp1, mb]]) if fix_speed
         else np.concatenate([x0, [0.0, rp1]]))
    kappa_d = 1.0 / radius
    frac, step = 0.0, 0.1
    while frac < 1.0:
        trial = min(1.0, frac + step)
        z = _newton(lambda w: residual(w, trial * kappa_d), y)
        if z is None or not _plausible(unpack(z)[0]):
            step *= 0.5
            if step < 1e-4:
                tight = math.inf if frac == 0 else radius / frac
                raise InfeasibleSpiralError(
                    f'no steady spiral of {p.name} with radius {radius:.4g} m at '
                    f'{math.degrees(xi):.4g} deg: the tightest reached is {tight:.4g} m')
            continue
        y, frac = z, trial
        step = min(0.5, 2 * step)
    x, setting, r1, ballast = unpack(y)
    g, d = (setting, 0.0) if turn == 'roll_mass' else (0.0, setting)
    return _equilibrium(model, x, r1, g, d, ballast, mass_position(p, r1, g, rp3), depth)


# -- linearization ------------------------------------------------------------------------------
def _attitude_jacobian(phi, th):
    """d q / d(roll, pitch) at zero heading (4 x 2)."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(th / 2), math.sin(th / 2)
    d_phi = 0.5 * np.array([-sf * ct, cf * ct, -sf * st, -cf * st])
    d_th = 0.5 * np.array([-cf * st, -sf * st, cf * ct, -sf * ct])
    return np.column_stack([d_phi, d_th])


def _euler_rows(phi, th, w):
    """Rows of d(roll', pitch')/d(roll, pitch, Omega) of the z-y-x Euler kinematics."""
    w1, w2, w3 = w
    sf, cf, tt, ct = math.sin(phi), math.cos(phi), math.tan(th), math.cos(th)
    roll = np.array([(w2 * cf - w3 * sf) * tt, (w2 * sf + w3 * cf) / ct ** 2,
                     1.0, sf * tt, cf * tt])
    pitch = np.array([-w2 * sf - w3 * cf, 0.0, 0.0, cf, -sf])
    return roll, pitch


def linearize_spiral(model, eq: SpiralEquilibrium, servo: bool = False):
    """Linearization about a spiral in :data:`SPIRAL_STATE_NAMES` (the heading and the
    position are cyclic and dropped), input ``(u1, u2, u3, u4, delta)``.

    Parameters
    ----------
    model : GliderModel3D
    eq : SpiralEquilibrium
    servo : bool
        Include the mass servo holding the settings (the servo's axes then have zero input
        columns).

    Returns
    -------
    A : numpy.ndarray, shape (15, 15)
    B : numpy.ndarray, shape (15, 5)
    """
    _check_model(model)
    s = eq.state()
    u = np.array([0.0, 0.0, 0.0, 0.0, eq.rudder])
    A_full, B_full = model.jacobian(s, u, model.servo(eq.rp1, eq.roll_angle,
                                                      eq.rp3 if model.three_d.translate_e3
                                                      else None) if servo else None)
    keep = list(range(7, 20))                       # Omega, v, r_p, P_p, m_b
    Q = _attitude_jacobian(eq.roll, eq.pitch)
    A = np.zeros((15, 15))
    B = np.zeros((15, 5))
    A[2:, :2] = A_full[np.ix_(keep, range(3, 7))] @ Q
    A[2:, 2:] = A_full[np.ix_(keep, keep)]
    B[2:] = B_full[keep]
    roll, pitch = _euler_rows(eq.roll, eq.pitch, eq.omega)
    A[0, [0, 1, 2, 3, 4]] = roll
    A[1, [0, 1, 2, 3, 4]] = pitch
    return A, B


def locked_linearization(model, eq: SpiralEquilibrium, heading: bool = False):
    """Linearization about a spiral with the moving mass locked at its settings and the
    ballast fixed: the vehicle's own dynamics, with the settings as (quasi-static) inputs.

    The mass is held by the servo (:class:`~glider_dynamics.model3d.MassServo`) on the
    manifold ``r_p = r_p*``, ``P_p = m_bar (v + Omega x r_p)``, where its force is the lock's.

    Returns
    -------
    A : numpy.ndarray, shape (8, 8), or (9, 9) with ``heading``
        In :data:`LOCKED_STATE_NAMES` (plus the heading deviation last).
    B : numpy.ndarray, shape (8, 4) or (9, 4)
        Columns :data:`SETTING_NAMES`: moving mass along e1 [m], roll-mass angle [rad],
        rudder [rad], ballast [kg] (a column is zero for an actuator the vehicle lacks).
    """
    _check_model(model)
    p = model.vehicle
    td = p.require_3d()
    m_bar = p.m_bar
    s = eq.state()
    u = np.array([0.0, 0.0, 0.0, 0.0, eq.rudder])
    servo = model.servo(eq.rp1, eq.roll_angle, eq.rp3 if td.translate_e3 else None)
    A_s, B_s, C_s = model.jacobian(s, u, servo, with_target=True)
    rows = list(range(7, 13))                       # Omega, v
    r, w = np.array(eq.rp), np.array(eq.omega)
    PP = slice(16, 19)
    A = np.zeros((8, 8))
    A[2:, :2] = A_s[rows, 3:7] @ _attitude_jacobian(eq.roll, eq.pitch)
    A[2:, 2:5] = A_s[rows, 7:10] + A_s[rows, PP] @ (-m_bar * _skew(r))
    A[2:, 5:8] = A_s[rows, 10:13] + A_s[rows, PP] * m_bar
    roll, pitch = _euler_rows(eq.roll, eq.pitch, eq.omega)
    A[0, :5], A[1, :5] = roll, pitch

    def mass_column(dr):
        # the lock moves by dr: r_p, the target and P_p = m_bar (v + Omega x r_p) together
        return (A_s[rows, 13:16] + C_s[rows]) @ dr + A_s[rows, PP] @ (m_bar * np.cross(w, dr))
    B = np.zeros((8, 4))
    B[2:, 0] = mass_column(np.array([1.0, 0.0, 0.0]))
    if td.roll_mass is not None:
        g, rho = eq.roll_angle, eq.rp3
        B[2:, 1] = mass_column(np.array([0.0, rho * math.cos(g), -rho * math.sin(g)]))
    if td.rudder is not None:
        B[2:, 2] = B_s[rows, 4]
    B[2:, 3] = A_s[rows, 19]
    if not heading:
        return A, B
    A9 = np.zeros((9, 9))
    B9 = np.zeros((9, 4))
    A9[:8, :8], B9[:8] = A, B
    sf, cf = math.sin(eq.roll), math.cos(eq.roll)
    ct, tt = math.cos(eq.pitch), math.tan(eq.pitch)
    w2, w3 = eq.omega[1], eq.omega[2]
    # heading' = (Omega2 sin(roll) + Omega3 cos(roll)) / cos(pitch)
    A9[8, 0] = (w2 * cf - w3 * sf) / ct
    A9[8, 1] = (w2 * sf + w3 * cf) * tt / ct
    A9[8, 3], A9[8, 4] = sf / ct, cf / ct
    return A9, B9


def _skew(x):
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def spiral_modes(model, eq: SpiralEquilibrium) -> np.ndarray:
    """Eigenvalues [1/s] of the vehicle about the spiral with its actuators fixed (the
    locked linearization), sorted by real part."""
    A, _ = locked_linearization(model, eq)
    ev = np.linalg.eigvals(A)
    return ev[np.lexsort((ev.imag, ev.real))]
