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


@dataclasses.dataclass(frozen=True)
class HullSurface:
    """A hull of radius ``hull_radius`` [m] at the sea surface ``z = 0``."""

    hull_radius: float = 0.1
    damping_time: float = 5.0

    def __post_init__(self):
        for name in ('hull_radius', 'damping_time'):
            r = getattr(self, name)
            if not (isinstance(r, (int, float)) and math.isfinite(r) and r > 0.0):
                raise ValueError(f'{name} must be a finite number > 0 (got {r!r})')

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
        self._fraction = surface.submerged_fraction if surface is not None else None
        self.time = 0.0

    def _water(self, z):
        c = self.current if self._current_fn is None else self._current_fn(z, self.time)
        m = self.vehicle.m if self._fraction is None else self.vehicle.m * self._fraction(z)
        return m, c

    def _rhs(self, s, u1, u3, u4):
        p = self.vehicle
        _, z, th, w, v1, v3, r1, r3, p1, p3, mb = s
        m_disp, (c1, c3) = self._water(z)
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
             - r3 * u1 + r1 * u3) / p.J2 - k * w,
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
        z = float(s[IX['z']])
        m_disp, _ = self._water(z)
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
            dm0 = -p.m * self.surface.fraction_slope(z)
            if dm0:
                th, mb = s[IX['theta']], s[IX['mb']]
                A[IX['v1'], IX['z']] -= dm0 * p.g * math.sin(th) / (p.m_h + mb + p.m_f1)
                A[IX['v3'], IX['z']] += dm0 * p.g * math.cos(th) / (p.m_h + mb + p.m_f3)
        return A, B


def floating_state(vehicle, surface: HullSurface, mb: Optional[float] = None,
                   rp1: float = 0.0, x: float = 0.0) -> np.ndarray:
    """The planar state of the glider at rest at the surface: ballast ``mb`` (default the
    most buoyant), the moving mass at ``rp1`` [m] and the vehicle's nominal ``rp3``, the
    pitch that balances it (``rp1 cos(theta) + rp3 sin(theta) = 0``), at its floating
    depth."""
    lim = vehicle.actuators
    mb = lim.mb_min if mb is None else float(mb)
    rp3 = lim.rp3_nominal
    theta = math.atan2(-rp1, rp3)
    s = np.zeros(11)
    s[IX['x']], s[IX['z']], s[IX['theta']] = x, surface.floating_depth(vehicle, mb), theta
    s[IX['rp1']], s[IX['rp3']], s[IX['mb']] = rp1, rp3, mb
    return s
