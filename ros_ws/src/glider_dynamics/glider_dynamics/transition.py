"""Feedforward between steady glides (the paper's section IV remark on sawtooth switching).

A linear controller designed for a downward glide does not bring the glider to an upward
glide (and vice versa): the switch is outside its region of attraction, the more so with
a rate-limited ballast pump. :class:`GlideTransition` does what the paper proposes: it
drives the ballast and the moving mass from where they are to the new equilibrium along
smooth, rate-limited profiles (the pump at most ``rate_fraction`` of its limit), while the
vehicle's attitude and speed follow by themselves. The moving mass is held on its profile
by a servo (a critically damped second-order loop on r_p, through u = dP_p/dt); the pump
rate is the profile's slope with a small correction. Afterwards the LQR of the new glide
takes over (see :class:`~glider_control.core.ControllerCore`, which blends the two).

The profile is ``s(tau) = (1 - cos(pi tau / T)) / 2`` from 0 to 1 over ``T`` seconds, the
shortest that keeps the pump within ``rate_fraction`` of its limit (at least
``min_duration``).
"""

import math

import numpy as np

from .model import IX


class GlideTransition:
    """Rate-limited feedforward of ballast and moving mass to the glide ``end``.

    Parameters
    ----------
    vehicle : Vehicle
    start : array_like, shape (11,)
        State when the transition starts; its ``mb``, ``rp1``, ``rp3`` are the start
        points of the profiles.
    end : GlideEquilibrium
        The glide to go to.
    t0 : float
        Start time [s].
    rate_fraction : float
        Fraction of the pump-rate limit the profile may use, in (0, 1].
    min_duration : float
        Shortest transition [s].
    servo_frequency : float
        Natural frequency of the moving-mass servo [rad/s].
    ballast_gain : float
        Correction of the pump rate per kg of ballast error [1/s].
    """

    def __init__(self, vehicle, start, end, t0, rate_fraction=0.8, min_duration=10.0,
                 servo_frequency=4.0, ballast_gain=0.5):
        if not 0.0 < rate_fraction <= 1.0:
            raise ValueError(f'rate_fraction must be in (0, 1] (got {rate_fraction})')
        if not (servo_frequency > 0.0 and ballast_gain >= 0.0 and min_duration > 0.0):
            raise ValueError('servo_frequency and min_duration must be > 0, '
                             'ballast_gain >= 0')
        self.vehicle, self.end = vehicle, end
        self.t0 = float(t0)
        s = np.asarray(start, dtype=float)
        self._from = np.array([s[IX['mb']], s[IX['rp1']], s[IX['rp3']]])
        self._delta = np.array([end.mb, end.rp1, end.rp3]) - self._from
        self.wn, self.k_mb = float(servo_frequency), float(ballast_gain)
        peak = math.pi / 2.0            # peak slope of the profile, per unit change over T
        self.duration = max(abs(self._delta[0]) * peak
                            / (rate_fraction * vehicle.actuators.u4_max), min_duration)

    @property
    def t_end(self):
        """End time [s]."""
        return self.t0 + self.duration

    def profile(self, t):
        """``(s, ds/dt)`` of the 0-to-1 profile at time ``t`` [s]."""
        tau = t - self.t0
        if tau <= 0.0:
            return 0.0, 0.0
        if tau >= self.duration:
            return 1.0, 0.0
        w = math.pi / self.duration
        return 0.5 * (1.0 - math.cos(w * tau)), 0.5 * w * math.sin(w * tau)

    def reference(self, t):
        """``(mb, rp1, rp3)`` [kg, m, m] and their rates on the profile at time ``t``."""
        s, ds = self.profile(t)
        return self._from + s * self._delta, ds * self._delta

    def command(self, s, t):
        """Feedforward command ``(u1, u3, u4)`` [N, N, kg/s] for state ``s`` at time ``t``.

        Not saturated; the caller saturates to the vehicle limits.
        """
        (mb, r1_ref, r3_ref), (mb_dot, r1_dot, r3_dot) = self.reference(t)
        m = self.vehicle.m_bar
        w, v1, v3 = s[IX['omega2']], s[IX['v1']], s[IX['v3']]
        r1, r3 = s[IX['rp1']], s[IX['rp3']]
        rel1 = s[IX['pp1']] / m - v1 - r3 * w          # dr_p1/dt, (25)
        rel3 = s[IX['pp3']] / m - v3 + r1 * w          # dr_p3/dt, (26)
        k, c = self.wn ** 2, 2.0 * self.wn             # critically damped
        u1 = -m * (k * (r1 - r1_ref) + c * (rel1 - r1_dot))
        u3 = -m * (k * (r3 - r3_ref) + c * (rel3 - r3_dot))
        u4 = mb_dot - self.k_mb * (s[IX['mb']] - mb)
        return np.array([u1, u3, u4])

    def done(self, t):
        """True once the profiles have reached the new glide."""
        return t >= self.t_end
