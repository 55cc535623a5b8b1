"""ROS-free core of the controller: LQR about the commanded glide path (section IV), with
feedforward transitions between glides that the LQR alone cannot reach.

The gain is designed for the discrete control period (zero-order hold) with the paper's Q
and R by default, and recomputed whenever the glide path changes. The desired line of
objective GO2 passes through the vehicle's position when the path takes effect.

A change of glide path that crosses between downward and upward glides, or turns the
glide by more than ``transition_threshold``, or comes while a transition is under way, is
flown as a :class:`~glider_dynamics.transition.GlideTransition` (ballast and moving mass
driven along rate-limited profiles to the new equilibrium), then the command is blended
linearly from the feedforward to the new LQR over ``blend`` seconds.

With ``integral`` weights the LQR also integrates the speed error and the r_p3 error
(:func:`~glider_dynamics.control.design_integral_lqr`), so that a vehicle that differs
from the vehicle file still settles on the commanded glide (as the observer sees it)
instead of on the file's equilibrium. The integrals start from zero on every new glide
path and are held (anti-windup) during transitions and blends, while the command is
saturated and while the node holds the safe command (:meth:`ControllerCore.skip`).

``set_float()`` holds the glider at the surface (mode ``float``): the ballast is driven to
its most buoyant along the transition's profile, then held there, and the moving mass is
held at its float setting ``(float_rp1, the glide path's rp3)`` by the vehicle's own
position servo (:attr:`ControllerCore.hold`, which the command carries as its mass hold:
the command's u1 and u3 are then 0 and ignored). A force-driven mass sampled at the control
period cannot hold a floating hull (docs/navigation.md); ``float_hold=False`` keeps that
sampled servo (the transition's, at ``float_servo_frequency``). The next glide path starts
with a transition.

A position fix (GPS at the surface) makes the estimated x jump. The desired line is moved
with it, so that z' stays continuous: z' is there for the glide angle (it is the integral
of the glide-angle error), and a better estimate of where the vehicle is does not change
the glide it flies.
"""

import math

import numpy as np

from glider_dynamics import (
    IX, GlideController, InfeasibleGlideError, design_integral_lqr, integral_outputs, saturate,
    steady_glide)
from glider_dynamics.transition import GlideTransition

NS = 1_000_000_000
#: A change of the estimated x between stamps this much larger than the kinematics explain
#: [m] is a position fix (the observer's x is otherwise dead-reckoned, smoothly).
POSITION_JUMP = 0.5
_X, _THETA, _V1, _V3 = IX['x'], IX['theta'], IX['v1'], IX['v3']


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
    feedforward : bool
        Fly large glide changes as transitions (False: switch the LQR at once).
    transition_threshold : float
        Glide-angle change [rad] above which a change is a transition (a change of sign
        always is).
    rate_fraction : float
        Fraction of the pump limit a transition may use.
    blend : float
        Time [s] over which the command passes from the feedforward to the LQR.
    integral : sequence of float, optional
        Weights of the integrals of the speed error and of the r_p3 error, both > 0
        [1/m^2, 1/(m s)^2]; None (default) for the paper's LQR without integral action.
    servo_frequency : float
        Natural frequency [rad/s] of the transitions' moving-mass servo (well below the
        control rate: at most about 1 / period).
    float_rp1 : float
        Moving-mass position along e1 while floating [m].
    float_servo_frequency : float
        Natural frequency [rad/s] of the sampled moving-mass servo while floating without
        the hold; 0 (default): ``servo_frequency``. The floating hull's pitch is in this loop
        (docs/navigation.md).
    float_hold : bool
        While floating, the vehicle's own servo holds the moving mass (module docstring;
        default); False: the controller's sampled servo does, through u1 and u3.

    Attributes
    ----------
    hold : tuple of float or None
        The mass hold ``(rp1, rp3)`` [m] of the last command (floating with ``float_hold``),
        else None: the command's u1 and u3 drive the mass.
    """

    def __init__(self, vehicle, period, Q=None, R=None, enable_time=0.0, feedforward=True,
                 transition_threshold=math.radians(15.0), rate_fraction=0.8, blend=10.0,
                 integral=None, servo_frequency=4.0, float_rp1=0.0, float_servo_frequency=0.0,
                 float_hold=True):
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f'the control period must be > 0 s (got {period})')
        self.vehicle = vehicle
        self.period = float(period)
        self.Q, self.R = Q, R
        self.enable_ns = int(round(enable_time * NS))
        self.feedforward = bool(feedforward)
        self.threshold = float(transition_threshold)
        self.rate_fraction = float(rate_fraction)
        self.blend = float(blend)
        if integral is not None:
            integral = np.asarray(integral, dtype=float)
            if integral.shape != (2,) or not np.all(np.isfinite(integral)) \
                    or not np.all(integral > 0.0):
                raise ValueError(f'integral weights must be 2 finite numbers > 0 (got '
                                 f'{integral.tolist()})')
        self.integral = integral
        self._Kq = None
        self.q = np.zeros(2)
        self._q_last = None             # (t [s], outputs) of the last feedback stamp
        self.eq = None
        self.controller = None
        self.transition = None
        self.transitions = 0
        self._pending = False
        self._origin_pending = True
        self._origin_stamp = None
        self._x_last = None             # (t [s], x [m], dx/dt [m/s]) at the last stamp
        self._last_ns = None            # the stamp of the last command [ns]
        self.position_jumps = 0
        self.servo_frequency = float(servo_frequency)
        self.float_rp1 = float(float_rp1)
        if not (math.isfinite(float_servo_frequency) and float_servo_frequency >= 0.0):
            raise ValueError(f'float_servo_frequency must be >= 0 (got {float_servo_frequency})')
        self.float_servo_frequency = float(float_servo_frequency) or self.servo_frequency
        self.float_hold = bool(float_hold)
        self.hold = None
        self.floating = False
        self._float_profile = None

    def set_glide_path(self, xi_d, v_d, rp3_d):
        """Design for a new glide path; on error the previous path stays in force. The path
        already in force is a no-op (the line's origin and the integrals are kept).

        Parameters
        ----------
        xi_d : float
            Glide angle [rad], negative downward.
        v_d : float
            Speed [m/s].
        rp3_d : float or None
            Vertical moving-mass position [m] (None: the vehicle's nominal).

        Returns
        -------
        GlideEquilibrium

        Raises
        ------
        GliderError
            For an infeasible path (condition (41), a bad speed) or one outside the limits.
        """
        eq = steady_glide(self.vehicle, xi_d, speed=v_d, rp3=rp3_d)
        if eq == self.eq and not self.floating:
            # The path in force (a latched path heard again, or a mission's first leg equal
            # to the configured path): nothing changes, whenever it arrives.
            return self.eq
        bad = eq.limit_violations(self.vehicle)
        if bad:
            raise InfeasibleGlideError('glide path outside the actuator limits: '
                                       + '; '.join(bad))
        if self.integral is None:
            controller = GlideController.design(self.vehicle, eq, self.Q, self.R, self.period)
            Kq = None
        else:
            K, _, _ = design_integral_lqr(self.vehicle, eq, self.Q, self.R, self.integral,
                                          self.period)
            controller = GlideController(self.vehicle, eq, K[:, :10])
            Kq = K[:, 10:]
        old = self.eq
        # A transition still under way: the vehicle is between two glides, as far from the
        # new path's LQR as from the old one's, however close the two paths are.
        moving = self._pending or (self._last_ns is not None
                                   and self.mode(self._last_ns) == 'transition')
        self.eq, self.controller, self._Kq = eq, controller, Kq
        self.q = np.zeros(2)
        self._q_last = None
        self._origin_pending = True
        big = old is not None and (math.copysign(1.0, old.xi) != math.copysign(1.0, eq.xi)
                                   or abs(eq.xi - old.xi) > self.threshold) \
            or self.floating or moving
        self.floating, self._float_profile = False, None
        self._pending = self.feedforward and big
        if not self._pending:
            self.transition = None
        return eq

    def set_float(self):
        """Hold the glider at the surface (module docstring) until the next glide path."""
        if not self.floating:
            self.floating, self._float_profile = True, None
            self.transition = None
            self._pending = False

    @property
    def gain(self):
        """The current gain K (3 x 10) on the paper's state, or None before a glide path
        is set."""
        return None if self.controller is None else self.controller.K

    @property
    def integral_gain(self):
        """The gain (3 x 2) on the integrals, or None without integral action."""
        return self._Kq

    def mode(self, t_ns):
        """``'off'``, ``'transition'``, ``'blend'`` or ``'feedback'`` at time ``t_ns``."""
        if self.controller is None or t_ns < self.enable_ns:
            return 'off'
        if self.floating:
            return 'float'
        if self._pending:
            return 'transition'
        tr = self.transition
        if tr is not None:
            t = t_ns / NS
            if t < tr.t_end:
                return 'transition'
            if t < tr.t_end + self.blend:
                return 'blend'
        return 'feedback'

    def command(self, t_ns, s):
        """Command for the state ``s`` (11 entries) valid at ``t_ns``.

        Returns
        -------
        u : numpy.ndarray, shape (3,)
            Saturated ``(u1, u3, u4)`` [N, N, kg/s]; zero before the enable time or without
            a glide path.
        mode : str
            As :meth:`mode`.
        """
        s = np.asarray(s, dtype=float)
        values = s.tolist() if s.shape == (11,) else None
        if values is None or not all(map(math.isfinite, values)):
            raise ValueError('the state must be 11 finite numbers')
        mode = self.mode(t_ns)
        self._last_ns = t_ns
        self.hold = None
        if mode == 'off':
            return np.zeros(3), mode
        t = t_ns / NS
        if mode == 'float':
            if self._float_profile is None:
                lim = self.vehicle.actuators
                rp3 = self.eq.rp3 if self.float_hold else s[IX['rp3']]
                target = _Setting(lim.mb_min, self.float_rp1, rp3)
                self._float_profile = GlideTransition(
                    self.vehicle, s, target, t, rate_fraction=self.rate_fraction,
                    servo_frequency=self.float_servo_frequency)
            self._position_jump(t, s)
            u = self._float_profile.command(s, t)
            if self.float_hold:         # the vehicle's servo holds the mass: the pump only
                self.hold = (self.float_rp1, self._float_profile.end.rp3)
                u = np.array([0.0, 0.0, u[2]])
            return saturate(self.vehicle, s, u), mode
        if self._pending:
            self.transition = GlideTransition(self.vehicle, s, self.eq, t,
                                              rate_fraction=self.rate_fraction,
                                              servo_frequency=self.servo_frequency)
            self.transitions += 1
            self._pending = False
        jump = self._position_jump(t, values)
        if mode == 'transition':
            return saturate(self.vehicle, s, self.transition.command(s, t)), mode
        if self._origin_pending or t_ns == self._origin_stamp:
            # The line passes through the position when the path takes effect: the last
            # estimate of that stamp (the one that has fused all of its measurements).
            self.controller.origin = (values[0], values[1])
            self._origin_pending = False
            self._origin_stamp = t_ns
        elif jump:
            x0, z0 = self.controller.origin
            self.controller.origin = (x0 + jump, z0)
        u = self.controller.command(s)
        if self._Kq is not None:
            u = u - self._Kq @ self._integrate(t, s, mode)
        if mode == 'blend':
            beta = (t - self.transition.t_end) / self.blend
            u = (1.0 - beta) * self.transition.command(s, t) + beta * u
        out = saturate(self.vehicle, values, u)
        if self._q_last is not None and out.tolist() != u.tolist():
            self._q_last = (self._q_last[0], None)      # saturated: this stamp adds nothing
        return out, mode

    def skip(self, t_ns):
        """The state of stamp ``t_ns`` was not flown on (the node answered it with the safe
        command): the integrals take the last outputs up to ``t_ns`` and then hold until
        the next state flown on, as over a saturated stamp (they integrated the last
        outputs over the whole spell: 0.004 to 0.4 over 20 s of refused states, and the
        command after it saturated)."""
        last = self._q_last
        if last is None:
            return
        t = t_ns / NS
        if last[1] is not None and t > last[0]:
            self.q = self.q + last[1] * (t - last[0])
        self._q_last = (max(t, last[0]), None)

    def _position_jump(self, t, s):
        """The jump [m] of the estimated x at the first state of a new stamp beyond what
        dx/dt (trapezoidal, from the last state of the previous stamp) explains, when it
        exceeds :data:`POSITION_JUMP`; else 0 (``s``: the state as a list of floats)."""
        last = self._x_last
        th = s[_THETA]
        rate = s[_V1] * math.cos(th) + s[_V3] * math.sin(th)
        jump = 0.0
        if last is not None and t > last[0]:
            jump = s[_X] - (last[1] + 0.5 * (last[2] + rate) * (t - last[0]))
            if abs(jump) > POSITION_JUMP:
                self.position_jumps += 1
            else:
                jump = 0.0
        self._x_last = (t, s[_X], rate)
        return jump

    def _integrate(self, t, s, mode):
        """The integrals at time ``t`` [s]: forward Euler over whole stamps, each stamp's
        outputs taken from its last state (so the number of calls per stamp does not
        matter); held outside the ``feedback`` mode and over saturated stamps."""
        last = self._q_last
        if last is not None and t > last[0] and last[1] is not None:
            self.q = self.q + last[1] * (t - last[0])
        if mode == 'feedback':
            self._q_last = (t, integral_outputs(s, self.eq))
        else:
            self._q_last = None
        return self.q


class _Setting:
    """The actuator settings a transition drives to (the float's: no glide)."""

    def __init__(self, mb, rp1, rp3):
        self.mb, self.rp1, self.rp3 = float(mb), float(rp1), float(rp3)
