"""The sea surface: a hull that breaks it loses buoyancy with its submerged volume.

Leonard and Graver (2001) model a fully submerged vehicle. Near ``z = 0`` a real hull
breaks the surface: the displaced volume, and so the buoyancy, falls with the submerged
part of the hull. :class:`HullSurface` models the hull as a horizontal cylinder of radius
``r`` centred on the centre of buoyancy (depth ``z``, positive down): the submerged
fraction of its cross-section is

    f(z) = (acos(-z / r) r^2 + z sqrt(r^2 - z^2)) / (pi r^2)      for |z| < r,

1 below ``z = r`` and 0 above ``z = -r``, and the displaced mass is ``m f(z)``. It is the
displaced-mass hook of :mod:`~glider_dynamics.buoyancy` (``law(z)``), so the 3-D model takes
it as it is; :class:`SurfaceGliderModel` is the planar model (19)-(29) with that hook and
a current that depends on depth and time.

The water's forces of the model are quadratic in speed: at rest they vanish, and a
floating glider's pitch and roll would swing undamped for ever. At the surface a hull is
damped by the waves it makes; :class:`HullSurface` adds linear damping of the body velocity
and rates with the time constant ``damping_time``, weighted by
``w(z) = 1 - f(z - r)`` (1 once the hull touches the surface, 0 below one diameter).

A glider lighter than the water it displaces rises until ``m f(z) = m_h + m_bar + m_b``
and floats there (:meth:`HullSurface.floating_depth`); above that the hull is heavier
than what it displaces, so the centre of buoyancy cannot rise above ``z = -r``: the
freeboard is ``r``. Stated approximations: the cross-section does not depend on pitch or
roll (the hull is long and floats nearly level), and the water's forces on the hull keep
their fully submerged values (a floating glider is nearly still in the water; a
lightly buoyant one floats almost entirely submerged: the Slocum at its most buoyant
0.5 % out of the water).
"""

import dataclasses
import math
from typing import Callable, Optional, Tuple

import numpy as np

from .model import IX, GliderModel, as_input, as_state


#: Density of sea water [kg/m^3] that sizes the hull: its length is ``m / (rho pi r^2)``.
SEA_WATER_DENSITY = 1025.0
#: Below this change of the slice parameter ``c`` along the hull the hull counts as level
#: (the closed form's first moment would lose digits to cancellation; the level formulas'
#: error is of the order of its square).
_LEVEL = 1e-4

#: Hydrostatics of a hull: ``(z, zeta1, zeta2, zeta3)`` -> (displaced mass [kg], its first
#: moment about the CB in body coordinates [kg m], 3 floats).
Hydrostatics = Callable[[float, float, float, float], Tuple[float, float, float, float]]


def _g0(p):
    # int A dc, c = -cos(p), A = r^2 (p - sin p cos p): the antiderivative / r^2
    sp = math.sin(p)
    return sp - p * math.cos(p) - sp * sp * sp / 3.0


def _g1(p):
    # int c A dc / r^2
    return (p * math.cos(2.0 * p) / 4.0 - math.sin(2.0 * p) / 8.0 + p / 8.0
            - math.sin(4.0 * p) / 32.0)


def _g2(p):
    # int S dc / r^3, S = (2/3) r^3 (1 - c^2)^(3/2) the first moment of the submerged segment
    return (2.0 / 3.0) * (3.0 * p / 8.0 - math.sin(2.0 * p) / 4.0 + math.sin(4.0 * p) / 32.0)


@dataclasses.dataclass(frozen=True)
class HullSurface:
    """A hull of radius ``hull_radius`` [m] at the sea surface ``z = 0``; ``density``
    [kg/m^3] of the water sizes its length (:meth:`hull_length`). ``waterplane``: the models
    take the buoyancy at the centre of the submerged part (:meth:`hydrostatics`); False: at
    the CB, from the depth only (``m f(z)``, no moment)."""

    hull_radius: float = 0.1
    damping_time: float = 5.0
    density: float = SEA_WATER_DENSITY
    waterplane: bool = True

    def __post_init__(self):
        for name in ('hull_radius', 'damping_time', 'density'):
            r = getattr(self, name)
            if not (isinstance(r, (int, float)) and math.isfinite(r) and r > 0.0):
                raise ValueError(f'{name} must be a finite number > 0 (got {r!r})')
        if not isinstance(self.waterplane, bool):
            raise ValueError(f'waterplane must be true or false (got {self.waterplane!r})')

    def damping_weight(self, z: float) -> float:
        """Weight ``w(z)`` of the surface damping (module docstring)."""
        return 1.0 - self.submerged_fraction(z - self.hull_radius)

    def damping_rate(self, z: float) -> float:
        """``w(z) / damping_time`` [1/s]: the decay rate of the body velocity and rates."""
        return self.damping_weight(z) / self.damping_time

    @property
    def freeboard(self) -> float:
        """Highest the centre of buoyancy can rise above the surface [m] (``-z``)."""
        return self.hull_radius

    def submerged_fraction(self, z: float) -> float:
        """Submerged fraction of the hull's cross-section at depth ``z`` [m]."""
        r = self.hull_radius
        if z >= r:
            return 1.0
        if z <= -r:
            return 0.0
        c = z / r
        return (math.acos(-c) + c * math.sqrt(1.0 - c * c)) / math.pi

    def fraction_slope(self, z: float) -> float:
        """``df/dz`` [1/m]: ``2 sqrt(r^2 - z^2) / (pi r^2)`` inside the band, else 0."""
        r = self.hull_radius
        if abs(z) >= r:
            return 0.0
        return 2.0 * math.sqrt(r * r - z * z) / (math.pi * r * r)

    def law(self, vehicle) -> Callable[[float], float]:
        """The displaced-mass hook ``m(z)`` [kg] of ``vehicle`` (for GliderModel3D and
        :func:`~glider_dynamics.buoyancy.excess_mass`)."""
        m = vehicle.m
        fraction = self.submerged_fraction

        def displaced(z):
            return m * fraction(z)
        return displaced

    def hull_length(self, vehicle) -> float:
        """Length [m] of the cylinder of radius ``r`` that displaces ``vehicle.m``:
        ``m / (rho pi r^2)`` (the Slocum's 50 kg at r = 0.107 m: 1.356 m)."""
        r = self.hull_radius
        return vehicle.m / (self.density * math.pi * r * r)

    def hydrostatics(self, vehicle) -> Hydrostatics:
        """The hull's hydrostatics ``h(z, zeta1, zeta2, zeta3)`` for ``vehicle``: the
        displaced mass [kg] and its first moment ``m_disp r_B`` [kg m] about the CB (the body
        origin, the hull's centre) in body coordinates, for the CB at depth ``z`` [m] and
        gravity's direction ``zeta`` in the body (a unit vector).

        The hull is the cylinder of radius ``r`` and length :meth:`hull_length` along e1,
        centred on the CB. A slice at ``xi`` along the axis has its centre at depth ``z + xi
        zeta1``; in its plane the water line is at the distance ``c r`` above the centre,
        ``c = (z + xi zeta1) / (r cos(t))``, ``cos(t) = sqrt(zeta2^2 + zeta3^2)``; the
        submerged segment has the area ``A(c) = r^2 (acos(-c) + c sqrt(1 - c^2))`` and its
        centroid lies ``(2/3) r^3 (1 - c^2)^(3/2) / A`` below the centre along the slice's
        downward direction ``(0, zeta2, zeta3) / cos(t)``. The integrals over the slices are
        in closed form (``c = -cos(p)``; docs/navigation.md). Fully submerged: ``(m, 0, 0,
        0)``; the buoyancy ``-g m_disp zeta`` acts at ``r_B``, its moment is ``-g h x zeta``.
        """
        r = self.hull_radius
        m = float(vehicle.m)
        length = self.hull_length(vehicle)
        half = 0.5 * length
        area = math.pi * r * r
        per_volume = m / (area * length)                 # = density
        sqrt, acos = math.sqrt, math.acos

        def seg(c):
            # area / r^2 and the segment's first moment / r^3 at slice parameter c
            if c >= 1.0:
                return math.pi, 0.0
            if c <= -1.0:
                return 0.0, 0.0
            q = sqrt(1.0 - c * c)
            return acos(-c) + c * q, (2.0 / 3.0) * q * q * q

        def hydro(z, z1, z2, z3):
            ct = sqrt(z2 * z2 + z3 * z3)
            k = r * ct
            reach = half * abs(z1)
            if z - reach >= k:                           # every slice under water
                return m, 0.0, 0.0, 0.0
            if z + reach <= -k:                          # every slice dry
                return 0.0, 0.0, 0.0, 0.0
            if k <= 1e-12 * r:                           # upright: slices are dry or wet
                a = max(-half, min(half, -z / z1)) if z1 != 0.0 else -half
                lo, hi = (a, half) if z1 > 0.0 else (-half, a)
                vol = area * (hi - lo)
                return per_volume * vol, per_volume * area * 0.5 * (hi * hi - lo * lo), 0.0, 0.0
            if 2.0 * reach < _LEVEL * k:                 # level: c nearly constant
                c0 = z / k
                a0, s0 = seg(c0)
                slope = 2.0 * sqrt(max(0.0, 1.0 - c0 * c0)) if abs(c0) < 1.0 else 0.0
                vol = r * r * a0 * length
                first = r * r * slope * (z1 / k) * length ** 3 / 12.0
                side = r ** 3 * s0 * length
            else:
                cuts = sorted(x for x in ((-k - z) / z1, (k - z) / z1) if -half < x < half)
                edges = [-half] + cuts + [half]
                vol = first = side = 0.0
                for lo, hi in zip(edges[:-1], edges[1:]):
                    cm = (z + 0.5 * (lo + hi) * z1) / k
                    if cm >= 1.0:                        # the whole piece under water
                        vol += area * (hi - lo)
                        first += area * 0.5 * (hi * hi - lo * lo)
                    elif cm > -1.0:
                        ca = max(-1.0, min(1.0, (z + lo * z1) / k))
                        cb = max(-1.0, min(1.0, (z + hi * z1) / k))
                        pa, pb = acos(-ca), acos(-cb)
                        d0 = _g0(pb) - _g0(pa)
                        vol += r * r * k / z1 * d0
                        first += r * r * k / (z1 * z1) * (k * (_g1(pb) - _g1(pa)) - z * d0)
                        side += r ** 3 * k / z1 * (_g2(pb) - _g2(pa))
            f = per_volume
            return f * vol, f * first, f * side * z2 / ct, f * side * z3 / ct
        return hydro

    def floating_depth(self, vehicle, mb: float) -> float:
        """Depth [m] where the glider with ballast ``mb`` [kg] floats, still in the water;
        ``r`` (just submerged) when it is not lighter than the water it displaces."""
        target = (vehicle.m_h + vehicle.m_bar + mb) / vehicle.m
        if target >= 1.0:
            return self.hull_radius
        lo, hi = -self.hull_radius, self.hull_radius
        for _ in range(80):                  # f is increasing: bisection
            mid = 0.5 * (lo + hi)
            if self.submerged_fraction(mid) < target:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)


#: Step [m, rad] of the central differences of the hydrostatics in the planar Jacobian.
_HYDRO_STEP = 1e-6

#: A horizontal current of the planar model: ``c(z, t)`` -> (horizontal, vertical) [m/s].
PlanarCurrent = Callable[[float, float], Tuple[float, float]]


class SurfaceGliderModel(GliderModel):
    """The planar model (19)-(29) with a sea surface and a current that varies with depth
    and time.

    Parameters
    ----------
    vehicle : Vehicle
    surface : HullSurface, optional
        None: the constant displaced mass ``m`` (no surface).
    current : tuple or callable, optional
        ``(horizontal, vertical)`` [m/s], or ``c(z, t)`` returning them; the time is
        :attr:`time` [s], which the caller sets (the current is held over a step).

    min_step : float
        Smallest step [s] of :meth:`integrate`.

    The integrator is RK4 over :meth:`_rhs` (the definition the planar kernel reproduces):
    with ``surface=None`` and a constant current the steps are bitwise the planar model's.
    """

    def __init__(self, vehicle, surface: Optional[HullSurface] = None, current=(0.0, 0.0),
                 min_step: float = 0.0):
        self.min_step = float(min_step)
        self._current_fn = current if callable(current) else None
        super().__init__(vehicle, (0.0, 0.0) if callable(current) else current)
        self.surface = surface
        self._hull = None
        if surface is not None:
            if surface.waterplane:
                self._hull = surface.hydrostatics(vehicle)
            else:
                m, fraction = vehicle.m, surface.submerged_fraction

                def level(z, z1, z2, z3):
                    return m * fraction(z), 0.0, 0.0, 0.0
                self._hull = level
        # Deeper than this the surface changes nothing (the hull wholly under water, no
        # surface damping): the right-hand side skips its hooks, with the same values.
        self._deep = -math.inf
        if surface is not None:
            r = surface.hull_radius
            self._deep = max(2.0 * r, 0.5 * surface.hull_length(vehicle) + r) \
                if surface.waterplane else 2.0 * r
        self.time = 0.0

    def _water(self, z, th=0.0):
        c = self.current if self._current_fn is None else self._current_fn(z, self.time)
        if self._hull is None:
            return self.vehicle.m, c
        return self._hull(z, -math.sin(th), 0.0, math.cos(th))[0], c

    def buoyancy_moment(self, z: float, th: float) -> Tuple[float, float]:
        """The displaced mass [kg] and the pitch moment [N m] of the buoyancy about the CB
        at depth ``z`` [m] and pitch ``th`` [rad]: ``g (h1 cos(th) + h3 sin(th))``, h the
        displaced mass's first moment (:meth:`HullSurface.hydrostatics`); (m, 0) without a
        surface."""
        if self._hull is None:
            return self.vehicle.m, 0.0
        st, ct = math.sin(th), math.cos(th)
        m, h1, _, h3 = self._hull(z, -st, 0.0, ct)
        return m, self.vehicle.g * (h1 * ct + h3 * st)

    def _rhs(self, s, u1, u3, u4):
        p = self.vehicle
        _, z, th, w, v1, v3, r1, r3, p1, p3, mb = s
        c1, c3 = self.current if self._current_fn is None else self._current_fn(z, self.time)
        if z >= self._deep:
            m_disp, t_b, k = p.m, 0.0, 0.0
        else:
            m_disp, t_b = self.buoyancy_moment(z, th)
            k = self.surface.damping_rate(z) if self.surface is not None else 0.0
        m1 = p.m_h + mb + p.m_f1
        m3 = p.m_h + mb + p.m_f3
        m0 = p.m_h + mb + p.m_bar - m_disp
        alpha = math.atan2(v3, v1)
        V2 = v1 * v1 + v3 * v3
        D = (p.K_D0 + p.K_D * alpha * alpha) * V2
        L = (p.K_L0 + p.K_L * alpha) * V2
        M = (p.K_M0 + p.K_M * alpha) * V2
        sa, ca = math.sin(alpha), math.cos(alpha)
        st, ct = math.sin(th), math.cos(th)
        g = p.g
        return (
            v1 * ct + v3 * st + c1,
            -v1 * st + v3 * ct + c3,
            w,
            ((m3 - m1) * v1 * v3 - p.m_bar * g * (r1 * ct + r3 * st) + M
             - r3 * u1 + r1 * u3 + t_b) / p.J2 - k * w,
            (-m3 * v3 * w - p3 * w - m0 * g * st + L * sa - D * ca - u1) / m1 - k * v1,
            (m1 * v1 * w + p1 * w + m0 * g * ct - L * ca - D * sa - u3) / m3 - k * v3,
            p1 / p.m_bar - v1 - r3 * w,
            p3 / p.m_bar - v3 + r1 * w,
            u1,
            u3,
            u4,
        )

    def integrate(self, s, u, duration, dt):
        """:meth:`GliderModel.integrate` with the step raised to ``min_step`` [s] (the
        extended observer's predictions of a slow vehicle)."""
        return super().integrate(s, u, duration, max(dt, self.min_step))

    def _rk4(self, s, u1, u3, u4, h, n=1, hits=None):
        """``n`` RK4 steps of :meth:`_rhs`, one by one (the fused kernel of the planar model
        does not know the surface)."""
        return self._rk4_stepwise(s, u1, u3, u4, h, n, hits)

    def jacobian(self, s, u):
        """The planar Jacobian at the displaced mass of depth z, with the derivative of the
        buoyancy with depth (``d m_0 / dz = -m f'(z)``) in the v1 and v3 rows; the current
        is taken as locally uniform."""
        s = as_state(s).copy()
        as_input(u)
        if s[IX['v1']] == 0.0 and s[IX['v3']] == 0.0:
            s[IX['v1']] = 1e-12          # at rest: the water's forces and slopes vanish
        z, th = float(s[IX['z']]), float(s[IX['theta']])
        m_disp, _ = self.buoyancy_moment(z, th)
        p = self.vehicle
        A, B = GliderModel(p).jacobian(s, u)
        dm = p.m - m_disp                    # the excess mass m_0 is larger by this
        if dm:
            th, mb = s[IX['theta']], s[IX['mb']]
            m1, m3 = p.m_h + mb + p.m_f1, p.m_h + mb + p.m_f3
            st, ct = math.sin(th), math.cos(th)
            A[IX['v1'], IX['theta']] -= dm * p.g * ct / m1
            A[IX['v3'], IX['theta']] -= dm * p.g * st / m3
            A[IX['v1'], IX['mb']] += dm * p.g * st / m1 ** 2
            A[IX['v3'], IX['mb']] -= dm * p.g * ct / m3 ** 2
        if self.surface is not None:
            k = self.surface.damping_rate(z)
            dk = self.surface.fraction_slope(z - self.surface.hull_radius) \
                / self.surface.damping_time                  # -dk/dz
            for name in ('omega2', 'v1', 'v3'):
                A[IX[name], IX[name]] -= k
                A[IX[name], IX['z']] += dk * s[IX[name]]
            mb = s[IX['mb']]
            if not self.surface.waterplane:              # m f(z): its slope in closed form
                dm0 = -p.m * self.surface.fraction_slope(z)
                if dm0:
                    A[IX['v1'], IX['z']] -= dm0 * p.g * math.sin(th) / (p.m_h + mb + p.m_f1)
                    A[IX['v3'], IX['z']] += dm0 * p.g * math.cos(th) / (p.m_h + mb + p.m_f3)
                return A, B
            # the displaced mass and the buoyancy's moment vary with depth and pitch:
            # central differences of the closed form (HullSurface.hydrostatics)
            h = _HYDRO_STEP
            for j, (dz, dth) in ((IX['z'], (h, 0.0)), (IX['theta'], (0.0, h))):
                mp, tp = self.buoyancy_moment(z + dz, th + dth)
                mn, tn = self.buoyancy_moment(z - dz, th - dth)
                dm, dt = (mp - mn) / (2 * h), (tp - tn) / (2 * h)
                A[IX['v1'], j] += dm * p.g * math.sin(th) / (p.m_h + mb + p.m_f1)
                A[IX['v3'], j] -= dm * p.g * math.cos(th) / (p.m_h + mb + p.m_f3)
                A[IX['omega2'], j] += dt / p.J2
        return A, B


#: Relative step of the held model's central-difference Jacobian (per state, scaled by
#: ``max(1, |s_j|)``).
_HOLD_STEP = 1e-6


@dataclasses.dataclass(frozen=True)
class MassHold:
    """The vehicle's own position servo holding the moving mass at ``(rp1, rp3)`` [m] in
    the planar model (a lead screw's position command: the floating glider's, whose pitch a
    force-driven mass sampled at the control period cannot hold; docs/navigation.md).

    The servo's forces ``(u1, u3)`` replace the command's at every evaluation of the
    right-hand side (a continuous loop, not a sampled one), chosen so that the mass's
    position relative to the body obeys ``d^2 r/dt^2 = -omega^2 (r - target) - 2 zeta
    omega dr/dt`` on e1 and e3: with (22)-(29), ``d^2 r_p1/dt^2 = u1 / m_bar - dv1/dt -
    (dr_p3/dt) omega2 - r_p3 domega2/dt`` and ``d^2 r_p3/dt^2 = u3 / m_bar - dv3/dt +
    (dr_p1/dt) omega2 + r_p1 domega2/dt`` are affine in ``(u1, u3)`` (the 2 x 2 system of
    :meth:`forces`), as the 3-D model's :class:`~glider_dynamics.model3d.MassServo`. It
    works on any planar model with the right-hand side ``_rhs(s, u1, u3, u4)`` of (19)-(29)
    (:class:`~glider_dynamics.model.GliderModel`, :class:`SurfaceGliderModel`).

    Attributes
    ----------
    rp1, rp3 : float
        The held position [m].
    omega : float
        Natural frequency [rad/s] (the vehicle's ``three_d.servo_omega``).
    zeta : float
        Damping ratio (``three_d.servo_zeta``).
    """

    rp1: float
    rp3: float
    omega: float = 1.0
    zeta: float = 1.0

    def __post_init__(self):
        for name in ('rp1', 'rp3', 'omega', 'zeta'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f'mass hold: {name} must be a finite number (got {v!r})')
        if not (self.omega > 0.0 and self.zeta > 0.0):
            raise ValueError(f'mass hold: omega and zeta must be > 0 (got {self.omega}, '
                             f'{self.zeta})')

    @classmethod
    def of(cls, vehicle, rp1: float, rp3: float) -> 'MassHold':
        """The hold at ``(rp1, rp3)`` [m] with the vehicle's servo gains (its ``three_d``
        section's; a planar vehicle: that section's defaults, 1 rad/s and 1)."""
        td = getattr(vehicle, 'three_d', None)
        if td is None:
            return cls(float(rp1), float(rp3))
        return cls(float(rp1), float(rp3), float(td.servo_omega), float(td.servo_zeta))

    def forces(self, model, s, u4: float) -> Tuple[float, float]:
        """The servo's ``(u1, u3)`` [N] at the state list ``s`` (pump rate ``u4``)."""
        return self._solve(model.vehicle, s, model._rhs(s, 0.0, 0.0, u4))

    def _solve(self, p, s, f):
        """``(u1, u3)`` from ``f``, the derivatives without the servo's forces."""
        w, r1, r3, mb = s[3], s[6], s[7], s[10]
        dr1, dr3 = f[6], f[7]                         # (25), (26): no input in them
        m1, m3, mbar, J2 = p.m_h + mb + p.m_f1, p.m_h + mb + p.m_f3, p.m_bar, p.J2
        kp, kd = self.omega * self.omega, 2.0 * self.zeta * self.omega
        # the relative accelerations: [a, -b; -b, c] (u1, u3) + (c1, c3)
        a = 1.0 / mbar + 1.0 / m1 + r3 * r3 / J2
        c = 1.0 / mbar + 1.0 / m3 + r1 * r1 / J2
        b = r1 * r3 / J2
        c1 = -f[4] - dr3 * w - r3 * f[3]
        c3 = -f[5] + dr1 * w + r1 * f[3]
        e1 = -kp * (r1 - self.rp1) - kd * dr1 - c1
        e3 = -kp * (r3 - self.rp3) - kd * dr3 - c3
        det = a * c - b * b
        return (c * e1 + b * e3) / det, (b * e1 + a * e3) / det

    def rhs(self, model, s, u4: float):
        """``ds/dt`` (a list) of ``model`` at the state list ``s`` with the mass held: the
        derivatives without the forces, plus the forces' terms of (22)-(24), (27), (28)
        (the inputs enter affinely)."""
        p = model.vehicle
        f = list(model._rhs(s, 0.0, 0.0, u4))
        u1, u3 = self._solve(p, s, f)
        mb = s[10]
        f[3] += (-s[7] * u1 + s[6] * u3) / p.J2
        f[4] -= u1 / (p.m_h + mb + p.m_f1)
        f[5] -= u3 / (p.m_h + mb + p.m_f3)
        f[8], f[9] = u1, u3
        return f

    def derivatives(self, model, s, u4: float) -> np.ndarray:
        """:meth:`rhs` on an array [SI per second]."""
        return np.array(self.rhs(model, as_state(s).tolist(), float(u4)))

    def rk4(self, model, s, u4: float, h: float, n: int = 1, hits=None):
        """``n`` RK4 steps of ``h`` [s] of the held model from the state list ``s`` (the
        servo's forces at every stage); with ``hits`` (a list) the pump is cut at the
        tank's ends and the hard stops applied at every step:
        :meth:`~glider_dynamics.model.GliderModel._rk4_stepwise` over :meth:`rhs`."""
        return model._rk4_stepwise(s, 0.0, 0.0, u4, h, n, hits,
                                   rhs=lambda x, _u1, _u3, v4: self.rhs(model, x, v4))

    def jacobian(self, model, s, u):
        """``(A, B)`` of the held model at ``s`` with the pump rate ``u[2]``: A by central
        differences of :meth:`rhs` (the servo's feedback included), B the model's with the
        u1 and u3 columns zero (the servo overrides them)."""
        s = as_state(s)
        u = as_input(u)
        u4 = float(u[2])
        x = s.tolist()
        A = np.empty((11, 11))
        for j in range(11):
            d = _HOLD_STEP * max(1.0, abs(x[j]))
            hi, lo = list(x), list(x)
            hi[j] += d
            lo[j] -= d
            A[:, j] = (np.array(self.rhs(model, hi, u4)) - np.array(self.rhs(model, lo, u4))) \
                / (2.0 * d)
        B = np.zeros((11, 3))
        B[IX['mb'], 2] = 1.0
        return A, B


def floating_state(vehicle, surface: HullSurface, mb: Optional[float] = None,
                   rp1: float = 0.0, x: float = 0.0) -> np.ndarray:
    """The planar state of the glider at rest at the surface: ballast ``mb`` (default the
    most buoyant), the moving mass at ``rp1`` [m] and the vehicle's nominal ``rp3``, the
    pitch that balances it (``rp1 cos(theta) + rp3 sin(theta) = 0``), at its floating
    depth. With ``surface.waterplane`` and the mass off centre (``rp1 != 0``), the depth
    and pitch at which the displaced mass equals the vehicle's and the buoyancy's moment
    (:meth:`SurfaceGliderModel.buoyancy_moment`) balances the mass's: a tilted hull also
    shifts its centre of buoyancy. A glider not lighter than the water it displaces sinks:
    its state is the one just submerged."""
    lim = vehicle.actuators
    mb = lim.mb_min if mb is None else float(mb)
    rp3 = lim.rp3_nominal
    theta = math.atan2(-rp1, rp3)
    z = surface.floating_depth(vehicle, mb)
    mass = vehicle.m_h + vehicle.m_bar + mb
    if surface.waterplane and rp1 != 0.0 and mass < vehicle.m:
        z, theta = _floating_attitude(vehicle, surface, mass, rp1, rp3, z)
    s = np.zeros(11)
    s[IX['x']], s[IX['z']], s[IX['theta']] = x, z, theta
    s[IX['rp1']], s[IX['rp3']], s[IX['mb']] = rp1, rp3, mb
    return s


def _floating_attitude(vehicle, surface, mass, rp1, rp3, z0):
    """Depth [m] and pitch [rad] of the floating hull with the mass at (rp1, rp3): the
    displaced mass is ``mass`` and ``g (h1 cos + h3 sin) = m_bar g (rp1 cos + rp3 sin)``
    (the right-hand side (22)-(24) at rest); Newton's method from the level hull."""
    model = SurfaceGliderModel(vehicle, surface)
    mg = vehicle.m_bar * vehicle.g

    def residual(y):
        m, moment = model.buoyancy_moment(y[0], y[1])
        return np.array([(m - mass) / vehicle.m,
                         (moment - mg * (rp1 * math.cos(y[1]) + rp3 * math.sin(y[1]))) / mg])
    from scipy.optimize import root         # here: only an off-centre float needs it
    sol = root(residual, [z0, 0.0], method='hybr', options={'xtol': 1e-13})
    # the residual decides (hybr may stop short of its xtol right at the root)
    if not (np.all(np.isfinite(sol.x)) and np.max(np.abs(residual(sol.x))) < 1e-9):
        raise ValueError(f'no floating attitude of {vehicle.name} with the moving mass at '
                         f'rp1 = {rp1} m, rp3 = {rp3} m')
    return float(sol.x[0]), float(sol.x[1])
