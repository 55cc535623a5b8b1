"""Horizontal navigation of the observer, ROS-free: dead reckoning, GPS fixes and the
depth-averaged current (DAC).

:class:`Navigator` runs beside the planar Kalman filter (:mod:`glider_estimator.core`),
which estimates the glide in its vertical plane. Per step it

- filters the compass heading (a two-state Kalman filter of heading and heading rate, white
  heading acceleration of spectral density ``heading_accel**2``) and keeps the last roll;
- dead-reckons the position in map_ned: the body velocity ``(v1, v3)`` and pitch of the
  filter's estimate, rotated by the measured roll and the filtered heading, integrated by
  the trapezoidal rule, plus the DAC estimate once there is one (``use_current``). The
  through-water displacement ``D`` is kept apart from it.

At a GPS fix (``fix``) it estimates the current from the fix against the dead reckoning and
resets its position to the fix:

- after a dive (deeper than ``dive_depth`` since the last fix, for ``min_dive_time`` or
  longer): the measured DAC is ``c = ((p_fix - p_anchor) - (D - D_anchor)) / T`` over the
  time T since the last fix before the dive (the *anchor*), with the covariance
  ``(R_fix + R_anchor) / T^2 + speed_std^2`` per axis (the fixes' noise and an error of the
  through-water speed); it updates a random-walk Kalman filter of the current (process
  noise ``current_drift`` [m/s/sqrt(s)]: a slow drift);
- at the surface, before any dive estimate: the least-squares drift of the fixes against
  the dead reckoning over at least ``surface_min_time`` seconds (the surface current, which
  equals the depth average in a uniform current) gives the first estimate.

A fix that is not finite, has no variance, is stamped before the last fix applied (out of
order: it would move the anchor of the current estimate back in time), or comes while the
estimated depth is below ``fix_max_depth`` (from a bad driver: GPS does not work under
water) raises :class:`NavigationError` and changes nothing. Times are integer nanoseconds.
"""

import dataclasses
import math
from typing import Optional

import numpy as np

from glider_dynamics.model import IX

NS = 1_000_000_000
TWO_PI = 2.0 * math.pi


class NavigationError(ValueError):
    """A fix or a heading that the navigator refuses (the message says why)."""


class LateFixError(NavigationError):
    """A fix stamped before the last fix applied (out of order)."""


@dataclasses.dataclass(frozen=True)
class NavigationConfig:
    """The navigator's settings (the observer's ``navigation.*`` parameters)."""

    enabled: bool = False
    heading_accel: float = 0.005
    fix_max_depth: float = 1.0
    surface_depth: float = 0.5
    dive_depth: float = 2.0
    min_dive_time: float = 120.0
    speed_std: float = 0.005
    current_drift: float = 1e-4
    surface_min_time: float = 60.0
    use_current: bool = True
    x0: float = 0.0
    y0: float = 0.0
    position_std: float = 10.0

    def build(self) -> 'Navigator':
        """The navigator."""
        return Navigator(self)


class Navigator:
    """Dead reckoning, fixes and the DAC (module docstring)."""

    def __init__(self, config: NavigationConfig):
        self.config = c = config
        self.t_ns: Optional[int] = None
        self._start_ns: Optional[int] = None       # the first step: the initial position's
        self.position = np.array([c.x0, c.y0], dtype=float)
        self.position_var = c.position_std ** 2
        self.displacement = np.zeros(2)            # through the water, since the start
        self._velocity = None                      # (vn, ve) through the water at t_ns
        self.z = 0.0
        self.speed = 0.0
        # heading filter
        self.heading: Optional[float] = None
        self.heading_rate = 0.0
        self._Ph = [1.0, 0.0, 0.0, 0.01]           # heading filter covariance, row-major
        self._th_ns: Optional[int] = None
        self.roll = 0.0
        self.roll_variance = 1.0                   # [rad^2] (none measured yet: as _Ph's)
        # current
        self.current = np.zeros(2)
        self.current_P = np.eye(2) * 1.0
        self.current_valid = False
        self.current_kind = ''                     # 'surface' or 'dive'
        self._tc_ns: Optional[int] = None
        self.current_updates = 0
        # fixes
        self.fixes = 0
        self.last_fix_ns: Optional[int] = None
        self._anchor = None                        # (t_ns, p_fix, D, var)
        self._deepest = 0.0                        # since the anchor
        self._surface_fixes = []                   # (t [s], x - Dx, y - Dy) of this surfacing
        self.estimates = []                        # (t [s], kind, c (2,), P (2, 2), T [s])

    # -- attitude -----------------------------------------------------------------------------
    def measure_heading(self, t_ns: int, heading: float, variance: float):
        """Fuse a compass heading [rad] with its variance [rad^2]."""
        if not (math.isfinite(heading) and math.isfinite(variance) and variance > 0.0):
            raise NavigationError('a heading needs a finite value and a variance > 0')
        if self.heading is None:
            self.heading, self._th_ns = math.remainder(heading, TWO_PI), int(t_ns)
            self._Ph = [variance, 0.0, 0.0, 0.01]
            return
        self._predict_heading(t_ns)
        p00, p01, p10, p11 = self._Ph
        y = math.remainder(heading - self.heading, TWO_PI)
        S = p00 + variance
        K0, K1 = p00 / S, p10 / S
        self.heading = math.remainder(self.heading + K0 * y, TWO_PI)
        self.heading_rate += K1 * y
        self._Ph = [(1 - K0) * p00, (1 - K0) * p01, p10 - K1 * p00, p11 - K1 * p01]

    def _predict_heading(self, t_ns):
        dt = (int(t_ns) - self._th_ns) / NS
        if dt <= 0.0:
            return
        q = self.config.heading_accel ** 2
        p00, p01, p10, p11 = self._Ph
        # F P F' + Q with F = [[1, dt], [0, 1]], white heading acceleration
        a00 = p00 + dt * (p10 + p01) + dt * dt * p11 + q * dt ** 3 / 3.0
        a01 = p01 + dt * p11 + q * dt * dt / 2.0
        a10 = p10 + dt * p11 + q * dt * dt / 2.0
        self._Ph = [a00, a01, a10, p11 + q * dt]
        self.heading = math.remainder(self.heading + self.heading_rate * dt, TWO_PI)
        self._th_ns = int(t_ns)

    def measure_roll(self, t_ns: int, roll: float, variance: float):
        """Keep the measured roll [rad] and its variance [rad^2]."""
        if not (math.isfinite(roll) and math.isfinite(variance) and variance > 0.0):
            raise NavigationError('a roll needs a finite value and a variance > 0')
        self.roll, self.roll_variance = float(roll), float(variance)

    @property
    def heading_variance(self) -> float:
        """Variance of the filtered heading [rad^2]."""
        return float(self._Ph[0])

    def pose(self) -> tuple:
        """``(north, east, variance, heading, heading_variance, roll, roll_variance)`` [m,
        m^2, rad, rad^2] of the dead reckoning now (the odometry's pose,
        :meth:`glider_ros.odometry.OdometryMessage.fill`; before any heading, the heading 0
        it dead-reckons with, with the heading filter's initial variance)."""
        heading = self.heading if self.heading is not None else 0.0
        return (float(self.position[0]), float(self.position[1]), float(self.position_var),
                heading, self.heading_variance, self.roll, self.roll_variance)

    # -- dead reckoning -----------------------------------------------------------------------
    def _through_water(self, s):
        th, v1, v3 = float(s[IX['theta']]), float(s[IX['v1']]), float(s[IX['v3']])
        psi = self.heading if self.heading is not None else 0.0
        cr, sr = math.cos(self.roll), math.sin(self.roll)
        a = math.cos(th) * v1 + math.sin(th) * cr * v3
        b = -sr * v3
        self.speed = a
        cp, sp = math.cos(psi), math.sin(psi)
        return (cp * a - sp * b, sp * a + cp * b)

    def step(self, t_ns: int, estimate) -> np.ndarray:
        """Dead-reckon to ``t_ns`` with the planar filter's ``estimate`` (11 entries) of that
        time; returns the position (north, east) [m]."""
        t_ns = int(t_ns)
        if self.heading is not None and self._th_ns is not None and t_ns > self._th_ns:
            self._predict_heading(t_ns)
        vel = self._through_water(estimate)
        self.z = float(estimate[IX['z']])
        if self.t_ns is not None and t_ns > self.t_ns:
            dt = (t_ns - self.t_ns) / NS
            dn = 0.5 * (self._velocity[0] + vel[0]) * dt
            de = 0.5 * (self._velocity[1] + vel[1]) * dt
            D, p = self.displacement, self.position
            D[0] += dn
            D[1] += de
            if self.current_valid and self.config.use_current:
                dn += self.current[0] * dt
                de += self.current[1] * dt
            p[0] += dn
            p[1] += de
            growth = self.config.speed_std ** 2 + (
                0.5 * (self.current_P[0, 0] + self.current_P[1, 1]) if self.current_valid
                else 0.0)
            # The time since the position was known: the last fix, else the start (not the
            # clock's origin: on wall time that is the epoch). (>= 0: after a fix stamped
            # ahead of the dead reckoning the variance must not shrink, nor go negative)
            known = self.last_fix_ns if self.last_fix_ns is not None else self._start_ns
            T = max(0.0, (t_ns - known) / NS)
            self.position_var += growth * 2.0 * T * dt
        if self._start_ns is None:
            self._start_ns = t_ns
        self.t_ns = t_ns
        self._velocity = vel
        if self.z > self._deepest:
            self._deepest = self.z
        return self.position.copy()

    @property
    def at_surface(self) -> bool:
        """The estimated depth is within ``surface_depth`` of the surface."""
        return self.z <= self.config.surface_depth

    # -- fixes and the current ----------------------------------------------------------------
    def fix(self, t_ns: int, x: float, y: float, variance: float) -> str:
        """Apply a GPS fix (north ``x``, east ``y`` [m], variance [m^2]) taken at ``t_ns``.

        Returns
        -------
        str
            What it did: ``'reset'``, ``'current from the dive'`` or ``'current from the
            surface drift'``.

        Raises
        ------
        NavigationError
            For a non-finite fix or variance, a fix older than the last one, or a fix while
            the glider is submerged.
        """
        c = self.config
        if not all(math.isfinite(v) for v in (x, y, variance)) or not variance > 0.0:
            raise NavigationError(f'fix x={x}, y={y}, variance={variance}: needs finite values '
                                  'and a variance > 0')
        if self.z > c.fix_max_depth:
            raise NavigationError(f'fix at {t_ns / NS:.1f} s while the glider is at '
                                  f'{self.z:.1f} m (deeper than {c.fix_max_depth:g} m): GPS '
                                  'does not work under water')
        t_ns = int(t_ns)
        if self.last_fix_ns is not None and t_ns < self.last_fix_ns:
            raise LateFixError(f'fix at {t_ns / NS:.3f} s is older than the last fix applied '
                               f'({self.last_fix_ns / NS:.3f} s): out of order')
        p = np.array([float(x), float(y)])
        D = self.displacement.copy()
        what = 'reset'
        anchor = self._anchor
        if anchor is not None and self._deepest > c.dive_depth \
                and (t_ns - anchor[0]) / NS >= c.min_dive_time:
            T = (t_ns - anchor[0]) / NS
            meas = ((p - anchor[1]) - (D - anchor[2])) / T
            R = (variance + anchor[3]) / T ** 2 + c.speed_std ** 2
            self._update_current(t_ns, meas, R, 'dive', T)
            self._surface_fixes = []
            what = 'current from the dive'
        self._surface_fixes.append((t_ns / NS, p[0] - D[0], p[1] - D[1]))
        if self.current_kind != 'dive':
            estimate = self._surface_drift(variance)
            if estimate is not None:
                meas, R, T = estimate
                self.current, self.current_P = meas, np.eye(2) * R
                self.current_valid, self.current_kind, self._tc_ns = True, 'surface', t_ns
                self.current_updates += 1
                self.estimates.append((t_ns / NS, 'surface', meas.copy(),
                                       self.current_P.copy(), T))
                what = 'current from the surface drift'
        self.position = p.copy()
        self.position_var = float(variance)
        self._anchor = (t_ns, p.copy(), D, float(variance))
        self._deepest = self.z
        self.fixes += 1
        self.last_fix_ns = t_ns
        return what

    def _surface_drift(self, variance):
        pts = np.array(self._surface_fixes)
        if len(pts) < 3 or pts[-1, 0] - pts[0, 0] < self.config.surface_min_time:
            return None
        t = pts[:, 0] - pts[:, 0].mean()
        sxx = float(t @ t)
        slope = np.array([t @ (pts[:, 1] - pts[:, 1].mean()),
                          t @ (pts[:, 2] - pts[:, 2].mean())]) / sxx
        return slope, variance / sxx + self.config.speed_std ** 2, pts[-1, 0] - pts[0, 0]

    def _update_current(self, t_ns, meas, R, kind, T):
        if not self.current_valid or self.current_kind != 'dive':
            self.current, self.current_P = meas.copy(), np.eye(2) * R
        else:
            dt = (t_ns - self._tc_ns) / NS
            P = self.current_P + np.eye(2) * self.config.current_drift ** 2 * dt
            K = P @ np.linalg.inv(P + np.eye(2) * R)
            self.current = self.current + K @ (meas - self.current)
            self.current_P = (np.eye(2) - K) @ P
        self.current_valid, self.current_kind, self._tc_ns = True, kind, int(t_ns)
        self.current_updates += 1
        self.estimates.append((t_ns / NS, kind, self.current.copy(), self.current_P.copy(), T))
