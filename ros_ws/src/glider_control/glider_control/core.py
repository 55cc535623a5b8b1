"""ROS-free core of the controller: LQR about the commanded glide path (section IV).

The gain is designed for the discrete control period (zero-order hold) with the paper's Q
and R by default, and recomputed whenever the glide path changes. The desired line of
objective GO2 passes through the vehicle's position when the path takes effect.
"""

import math

import numpy as np

from glider_dynamics import GlideController, InfeasibleGlideError, steady_glide

NS = 1_000_000_000


class ControllerCore:
    """State feedback ``u = -K (x - x_d)`` about the commanded glide path.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle the controller assumes.
    period : float
        Control period [s] for the discrete-time design.
    Q, R : array_like, optional
        LQR weights (default: the paper's).
    enable_time : float
        Commands are zero before this time [s] (the paper switches on at 5 s).
    """

    def __init__(self, vehicle, period, Q=None, R=None, enable_time=0.0):
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f'the control period must be > 0 s (got {period})')
        self.vehicle = vehicle
        self.period = float(period)
        self.Q, self.R = Q, R
        self.enable_ns = int(round(enable_time * NS))
        self.eq = None
        self.controller = None
        self._origin_pending = True

    def set_glide_path(self, xi_d, v_d, rp3_d):
        """Design for a new glide path; on error the previous path stays in force.

        Parameters
        ----------
        xi_d : float
            Glide angle [rad], negative downward.
        v_d : float
            Speed [m/s].
        rp3_d : float
            Vertical moving-mass position [m].

        Returns
        -------
        GlideEquilibrium

        Raises
        ------
        GliderError
            For an infeasible path (condition (41), a bad speed) or one outside the limits.
        """
        eq = steady_glide(self.vehicle, xi_d, speed=v_d, rp3=rp3_d)
        bad = eq.limit_violations(self.vehicle)
        if bad:
            raise InfeasibleGlideError('glide path outside the actuator limits: '
                                       + '; '.join(bad))
        controller = GlideController.design(self.vehicle, eq, self.Q, self.R, self.period)
        self.eq, self.controller = eq, controller
        self._origin_pending = True
        return eq

    @property
    def gain(self):
        """The current gain K (3 x 10), or None before a glide path is set."""
        return None if self.controller is None else self.controller.K

    def command(self, t_ns, s):
        """Command for the state ``s`` (11 entries) valid at ``t_ns``.

        Returns
        -------
        u : numpy.ndarray, shape (3,)
            Saturated ``(u1, u3, u4)`` [N, N, kg/s]; zero before the enable time or without
            a glide path.
        active : bool
            Whether the feedback law produced it.
        """
        s = np.asarray(s, dtype=float)
        if s.shape != (11,) or not np.all(np.isfinite(s)):
            raise ValueError('the state must be 11 finite numbers')
        if self.controller is None or t_ns < self.enable_ns:
            return np.zeros(3), False
        if self._origin_pending:
            self.controller.origin = (float(s[0]), float(s[1]))
            self._origin_pending = False
        return self.controller(s), True
