"""Feedforward between steady glides (the paper's section IV remark on sawtooth switching).

A linear controller designed for a downward glide does not bring the glider to an upward
glide (and vice versa): the switch is outside its region of attraction, the more so with
a rate-limited ballast pump. :class:`GlideTransition` drives the ballast and the moving mass
from the old equilibrium to the new one along smooth, rate-limited profiles, and moves
the reference state with them, so that the LQR of the new glide only has to correct the
deviation from that reference:

    u = u_ff(t) - K (x - x_ref(t))

The profile is ``s(tau) = (1 - cos(pi tau / T)) / 2`` from 0 to 1 over ``T`` seconds;
``T`` is the shortest that keeps the pump rate and the moving-mass force within
``rate_fraction`` of their limits (and no shorter than ``min_duration``).
"""

import math

import numpy as np

from .model import IX

#: States interpolated between the two equilibria (x and z are not: they are not set).
_INTERPOLATED = ('theta', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3', 'mb')


class GlideTransition:
    """Rate-limited feedforward from glide ``start`` to glide ``end``.

    Parameters
    ----------
    vehicle : Vehicle
    start, end : GlideEquilibrium
    t0 : float
        Start time [s].
    rate_fraction : float
        Fraction of the pump-rate and force limits the feedforward may use, in (0, 1].
    min_duration : float
        Shortest transition [s].
    """

    def __init__(self, vehicle, start, end, t0, rate_fraction=0.8, min_duration=10.0):
        if not 0.0 < rate_fraction <= 1.0:
            raise ValueError(f'rate_fraction must be in (0, 1] (got {rate_fraction})')
        self.vehicle, self.start, self.end = vehicle, start, end
        self.t0 = float(t0)
        lim = vehicle.actuators
        x0, x1 = start.state(), end.state()
        self._x0, self._dx = x0, x1 - x0
        # Peak rate of the cosine profile is (pi / 2T) times the change.
        peak = math.pi / 2.0
        needed = [abs(self._dx[IX['mb']]) * peak / (rate_fraction * lim.u4_max),
                  abs(self._dx[IX['pp1']]) * peak / (rate_fraction * lim.u1_max),
                  abs(self._dx[IX['pp3']]) * peak / (rate_fraction * lim.u3_max),
                  float(min_duration)]
        self.duration = max(needed)

    @property
    def t_end(self):
        """End time [s]."""
        return self.t0 + self.duration

    def profile(self, t):
        """``(s, ds/dt, d2s/dt2)`` of the smooth 0-to-1 profile at time ``t`` [s]."""
        tau = min(max(t - self.t0, 0.0), self.duration)
        w = math.pi / self.duration
        if t - self.t0 >= self.duration or t < self.t0:
            return (1.0 if t >= self.t0 else 0.0), 0.0, 0.0
        return (0.5 * (1.0 - math.cos(w * tau)), 0.5 * w * math.sin(w * tau),
                0.5 * w * w * math.cos(w * tau))

    def reference(self, t):
        """Reference state and feedforward input at time ``t`` [s].

        Returns
        -------
        x_ref : numpy.ndarray, shape (11,)
            Interpolated state (x and z entries are 0: position is not referenced).
        u_ff : numpy.ndarray, shape (3,)
            ``(dP_p1/dt, dP_p3/dt, dm_b/dt)`` of the reference [N, N, kg/s].
        """
        s, ds, dds = self.profile(t)
        x = np.zeros(len(IX))
        for name in _INTERPOLATED:
            x[IX[name]] = self._x0[IX[name]] + s * self._dx[IX[name]]
        x[IX['omega2']] = ds * self._dx[IX['theta']]
        u = np.array([ds * self._dx[IX['pp1']], ds * self._dx[IX['pp3']],
                      ds * self._dx[IX['mb']]])
        return x, u

    def done(self, t):
        """True once the transition is over."""
        return t >= self.t_end
