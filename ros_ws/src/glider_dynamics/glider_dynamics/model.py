"""Planar equations of motion of the glider, eqs. (19)-(29) of Leonard and Graver (2001).

State vector (11 entries, the order of ``glider_msgs/GliderState``)::

    s = (x, z, theta, omega2, v1, v3, rp1, rp3, pp1, pp3, mb)

with inertial position x, z [m] (z positive down), pitch theta [rad] (positive nose-up),
pitch rate omega2 [rad/s], body velocity v1, v3 [m/s] (e1 forward, e3 down), moving-mass
position rp1, rp3 [m], moving-mass momentum pp1, pp3 [kg m/s] and ballast mass mb [kg].

Input vector ``u = (u1, u3, u4)``: ``u1 = dP_p1/dt``, ``u3 = dP_p3/dt`` [N], the force on the
moving mass in the sense of eq. (11), and ``u4 = dm_b/dt`` [kg/s].

The right-hand side is written with scalar floats: it is the simulator's inner loop and runs
several times faster than the same expressions on small numpy arrays. The RK4 integrator
(:func:`rk4_kernel`) inlines the same expressions, evaluated in the same order, over local
variables: it gives the very bits of RK4 over :meth:`GliderModel._rhs`, about twice as fast.
"""

import math

import numpy as np

from .exceptions import DimensionError

STATE_NAMES = ('x', 'z', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3', 'mb')
INPUT_NAMES = ('u1', 'u3', 'u4')
#: Index of each state name in the state vector.
IX = {name: i for i, name in enumerate(STATE_NAMES)}
N_STATE = len(STATE_NAMES)
N_INPUT = len(INPUT_NAMES)


def as_state(s):
    """Return ``s`` as a float array of shape (11,), or raise :class:`DimensionError`."""
    arr = np.asarray(s, dtype=float)
    if arr.shape != (N_STATE,):
        raise DimensionError(f'state must have shape ({N_STATE},), got {arr.shape}')
    return arr


def as_input(u):
    """Return ``u`` as a float array of shape (3,), or raise :class:`DimensionError`."""
    arr = np.asarray(u, dtype=float)
    if arr.shape != (N_INPUT,):
        raise DimensionError(f'input must have shape ({N_INPUT},), got {arr.shape}')
    return arr


def hydrodynamics(vehicle, v1, v3):
    """Angle of attack, speed, drag, lift and viscous moment for a body velocity.

    Parameters
    ----------
    vehicle : Vehicle
    v1, v3 : float
        Body velocity components [m/s].

    Returns
    -------
    alpha : float
        Angle of attack [rad], ``tan(alpha) = v3 / v1``.
    V2 : float
        Squared speed [m^2/s^2].
    D, L, M : float
        Drag [N], lift [N] and viscous pitch moment [N m].
    """
    alpha = math.atan2(v3, v1)
    V2 = v1 * v1 + v3 * v3
    D = (vehicle.K_D0 + vehicle.K_D * alpha * alpha) * V2
    L = (vehicle.K_L0 + vehicle.K_L * alpha) * V2
    M = (vehicle.K_M0 + vehicle.K_M * alpha) * V2
    return alpha, V2, D, L, M


class GliderModel:
    """The planar glider model (19)-(29) for one vehicle, with a fixed-step integrator.

    Parameters
    ----------
    vehicle : Vehicle
        Vehicle parameters.
    current : tuple of float, optional
        Water current (horizontal, vertical) in inertial coordinates [m/s]; it moves the
        vehicle with the water and does not change the body velocity relative to it.
    environment : Environment, optional
        The water (:mod:`~glider_dynamics.environment`): the displaced mass ``m`` becomes
        the in-situ density times the compressed hull volume at the depth z, and the lift,
        drag and moment scale with ``rho(z) / rho0``. None (default): the paper's constant
        ``m`` and coefficients, and the fast RK4 kernel.

    Raises
    ------
    VehicleParameterError
        For a vehicle with a hull centre of mass off the centre of buoyancy or an added-mass
        cross term (``three_d``), which (19)-(29) do not represent.
    """

    def __init__(self, vehicle, current=(0.0, 0.0), environment=None):
        vehicle.require_planar()
        self.vehicle = vehicle
        self.current = (float(current[0]), float(current[1]))
        self.environment = environment
        self._kernel_cache = None

    def _water(self, z):
        """Displaced mass [kg] and force scale at depth z (the vehicle's without water)."""
        env = self.environment
        if env is None:
            return self.vehicle.m, 1.0
        return env.displaced_mass(self.vehicle, z), env.force_scale(self.vehicle, z)

    # -- right-hand side ---------------------------------------------------------------------
    def _rhs(self, s, u1, u3, u4):
        p = self.vehicle
        _, z, th, w, v1, v3, r1, r3, p1, p3, mb = s
        m1 = p.m_h + mb + p.m_f1
        m3 = p.m_h + mb + p.m_f3
        if self.environment is None:
            m0 = p.m_h + mb + p.m_bar - p.m
            k = 1.0
        else:
            m_disp, k = self._water(z)
            m0 = p.m_h + mb + p.m_bar - m_disp
        alpha = math.atan2(v3, v1)
        V2 = v1 * v1 + v3 * v3
        D = (p.K_D0 + p.K_D * alpha * alpha) * V2
        L = (p.K_L0 + p.K_L * alpha) * V2
        M = (p.K_M0 + p.K_M * alpha) * V2
        if k != 1.0:
            D, L, M = k * D, k * L, k * M
        sa, ca = math.sin(alpha), math.cos(alpha)
        st, ct = math.sin(th), math.cos(th)
        g = p.g
        return (
            v1 * ct + v3 * st + self.current[0],                                   # (19)
            -v1 * st + v3 * ct + self.current[1],                                  # (20)
            w,                                                                     # (21)
            ((m3 - m1) * v1 * v3 - p.m_bar * g * (r1 * ct + r3 * st) + M
             - r3 * u1 + r1 * u3) / p.J2,                                          # (22)
            (-m3 * v3 * w - p3 * w - m0 * g * st + L * sa - D * ca - u1) / m1,     # (23)
            (m1 * v1 * w + p1 * w + m0 * g * ct - L * ca - D * sa - u3) / m3,      # (24)
            p1 / p.m_bar - v1 - r3 * w,                                            # (25)
            p3 / p.m_bar - v3 + r1 * w,                                            # (26)
            u1,                                                                    # (27)
            u3,                                                                    # (28)
            u4,                                                                    # (29)
        )

    def derivatives(self, s, u):
        """Time derivative of the state, eqs. (19)-(29).

        Parameters
        ----------
        s : array_like, shape (11,)
            State (see the module docstring) [SI, rad].
        u : array_like, shape (3,)
            Input ``(u1, u3, u4)`` [N, N, kg/s].

        Returns
        -------
        numpy.ndarray, shape (11,)
            ``ds/dt`` [SI per second].
        """
        s = as_state(s)
        u = as_input(u)
        return np.array(self._rhs(s.tolist(), float(u[0]), float(u[1]), float(u[2])))

    def jacobian(self, s, u):
        """Analytic Jacobians of :meth:`derivatives` with respect to the state and input.

        Parameters
        ----------
        s : array_like, shape (11,)
            State [SI, rad]; the speed must be nonzero.
        u : array_like, shape (3,)
            Input [N, N, kg/s].

        Returns
        -------
        A : numpy.ndarray, shape (11, 11)
            ``d(ds/dt)/ds``.
        B : numpy.ndarray, shape (11, 3)
            ``d(ds/dt)/du``.
        """
        s = as_state(s)
        u1, u3, _ = as_input(u).tolist()
        p = self.vehicle
        if self.environment is not None:
            # The water at the current depth; its change with z is not differentiated.
            m_disp, k = self._water(s[IX['z']])
            p = p.replace(m=m_disp, K_D0=k * p.K_D0, K_D=k * p.K_D, K_L0=k * p.K_L0,
                          K_L=k * p.K_L, K_M0=k * p.K_M0, K_M=k * p.K_M)
        _, _, th, w, v1, v3, r1, r3, p1, p3, mb = s.tolist()
        m1 = p.m_h + mb + p.m_f1
        m3 = p.m_h + mb + p.m_f3
        m0 = p.m_h + mb + p.m_bar - p.m
        alpha, V2, D, L, M = hydrodynamics(p, v1, v3)
        if V2 <= 0.0:
            raise ValueError('the Jacobian is undefined at zero speed')
        sa, ca = math.sin(alpha), math.cos(alpha)
        st, ct = math.sin(th), math.cos(th)
        g = p.g
        a_v1, a_v3 = -v3 / V2, v1 / V2
        cd, cl, cm = p.K_D0 + p.K_D * alpha ** 2, p.K_L0 + p.K_L * alpha, p.K_M0 + p.K_M * alpha
        D_v1 = cd * 2 * v1 + 2 * p.K_D * alpha * a_v1 * V2
        D_v3 = cd * 2 * v3 + 2 * p.K_D * alpha * a_v3 * V2
        L_v1 = cl * 2 * v1 + p.K_L * a_v1 * V2
        L_v3 = cl * 2 * v3 + p.K_L * a_v3 * V2
        M_v1 = cm * 2 * v1 + p.K_M * a_v1 * V2
        M_v3 = cm * 2 * v3 + p.K_M * a_v3 * V2
        # F1 = L sin(a) - D cos(a), F3 = -L cos(a) - D sin(a): lift and drag in body axes.
        F1_v1 = L_v1 * sa + L * ca * a_v1 - D_v1 * ca + D * sa * a_v1
        F1_v3 = L_v3 * sa + L * ca * a_v3 - D_v3 * ca + D * sa * a_v3
        F3_v1 = -L_v1 * ca + L * sa * a_v1 - D_v1 * sa - D * ca * a_v1
        F3_v3 = -L_v3 * ca + L * sa * a_v3 - D_v3 * sa - D * ca * a_v3
        num1 = -m3 * v3 * w - p3 * w - m0 * g * st + L * sa - D * ca - u1
        num3 = m1 * v1 * w + p1 * w + m0 * g * ct - L * ca - D * sa - u3
        J2, m_bar = p.J2, p.m_bar

        # Rows of A in the state order (x, z, theta, omega2, v1, v3, rp1, rp3, pp1, pp3, mb).
        A = np.array([
            [0.0, 0.0, -v1 * st + v3 * ct, 0.0, ct, st, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, -v1 * ct - v3 * st, 0.0, -st, ct, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, m_bar * g * (r1 * st - r3 * ct) / J2, 0.0, ((m3 - m1) * v3 + M_v1) / J2,
             ((m3 - m1) * v1 + M_v3) / J2, (-m_bar * g * ct + u3) / J2,
             (-m_bar * g * st - u1) / J2, 0.0, 0.0, 0.0],
            [0.0, 0.0, -m0 * g * ct / m1, (-m3 * v3 - p3) / m1, F1_v1 / m1,
             (-m3 * w + F1_v3) / m1, 0.0, 0.0, 0.0, -w / m1,
             (-v3 * w - g * st) / m1 - num1 / m1 ** 2],
            [0.0, 0.0, -m0 * g * st / m3, (m1 * v1 + p1) / m3, (m1 * w + F3_v1) / m3,
             F3_v3 / m3, 0.0, 0.0, w / m3, 0.0, (v1 * w + g * ct) / m3 - num3 / m3 ** 2],
            [0.0, 0.0, 0.0, -r3, -1.0, 0.0, 0.0, -w, 1.0 / m_bar, 0.0, 0.0],
            [0.0, 0.0, 0.0, r1, 0.0, -1.0, w, 0.0, 0.0, 1.0 / m_bar, 0.0],
            [0.0] * N_STATE,
            [0.0] * N_STATE,
            [0.0] * N_STATE,
        ])
        B = np.array([
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [-r3 / J2, r1 / J2, 0.0],
            [-1.0 / m1, 0.0, 0.0],
            [0.0, -1.0 / m3, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ])
        return A, B

    # -- integration -------------------------------------------------------------------------
    def step(self, s, u, dt):
        """Advance the state by one classical Runge-Kutta (RK4) step, input held constant.

        Parameters
        ----------
        s : array_like, shape (11,)
            State at time t.
        u : array_like, shape (3,)
            Input held over [t, t + dt].
        dt : float
            Step [s], > 0.

        Returns
        -------
        numpy.ndarray, shape (11,)
            State at t + dt. The step is deterministic: the same arguments give the same bits.
        """
        s = as_state(s)
        u = as_input(u)
        return np.array(self._rk4(s.tolist(), float(u[0]), float(u[1]), float(u[2]), dt))

    def integrate(self, s, u, duration, dt):
        """Integrate over ``duration`` seconds with the input held, in steps of at most ``dt``.

        Returns
        -------
        numpy.ndarray, shape (11,)
            The state after ``duration`` [s]. The step count is ``ceil(duration / dt)``.
        """
        s = as_state(s)
        u = as_input(u)
        if not dt > 0.0 or not duration >= 0.0:
            raise ValueError(f'need dt > 0 and duration >= 0 (got dt={dt}, duration={duration})')
        n = max(1, math.ceil(duration / dt - 1e-9)) if duration > 0.0 else 0
        h = duration / n if n else 0.0
        return np.array(self._rk4(s.tolist(), float(u[0]), float(u[1]), float(u[2]), h, n))

    def _rk4_stepwise(self, s, u1, u3, u4, h, n=1, hits=None, rhs=None):
        """``n`` RK4 steps of :meth:`_rk4_reference` one by one (with ``hits``: the pump cut
        at the tank's ends and the hard stops at every step): the path of a model whose
        right-hand side the fused kernel does not cover (an environment, a surface, or
        ``rhs(s, u1, u3, u4)`` in place of :meth:`_rhs`: a held moving mass)."""
        lim = self.vehicle.actuators
        for _ in range(n):
            v4 = u4
            if hits is not None:
                mb = s[IX['mb']]
                if (mb >= lim.mb_max and u4 > 0.0) or (mb <= lim.mb_min and u4 < 0.0):
                    v4 = 0.0
                    hits.extend(() if 'mb' in hits else ('mb',))
            s = self._rk4_reference(s, u1, u3, v4, h, rhs)
            if hits is not None:
                s, stops = apply_limits_list(self.vehicle, s)
                hits.extend(name for name in stops if name not in hits)
        return s

    def _rk4(self, s, u1, u3, u4, h, n=1, hits=None):
        """``n`` RK4 steps of ``h`` from the state list ``s``; returns a list (with ``hits``,
        the plant's limits at every step: see :func:`rk4_kernel`)."""
        if self.environment is not None:
            return self._rk4_stepwise(s, u1, u3, u4, h, n, hits)
        cache = self._kernel_cache
        if cache is None or cache[0] is not self.vehicle or cache[1] != self.current:
            cache = self._kernel_cache = (self.vehicle, self.current,
                                          rk4_kernel(self.vehicle, self.current))
        return cache[2](s, u1, u3, u4, h, n, hits)

    def _rk4_reference(self, s, u1, u3, u4, h, rhs=None):
        """One RK4 step written over :meth:`_rhs` (the definition :meth:`_rk4` reproduces
        bit for bit; kept for the tests and the benchmarks), or over ``rhs``."""
        f = self._rhs if rhs is None else rhs
        k1 = f(s, u1, u3, u4)
        k2 = f([a + 0.5 * h * b for a, b in zip(s, k1)], u1, u3, u4)
        k3 = f([a + 0.5 * h * b for a, b in zip(s, k2)], u1, u3, u4)
        k4 = f([a + h * b for a, b in zip(s, k3)], u1, u3, u4)
        h6 = h / 6.0
        return [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]


def rk4_kernel(vehicle, current=(0.0, 0.0)):
    """RK4 of eqs. (19)-(29) for one vehicle and current, as a fast closure.

    Returns ``rk4(s, u1, u3, u4, h, n, hits=None)``: ``n`` steps of ``h`` [s] from the
    state ``s`` (a sequence of 11 floats) with the input held; a list of 11 floats. Every
    operation is the one of :meth:`GliderModel._rhs` and the classical RK4 stages, in the
    same order, written inline (only the constants ``0.5 h``, ``h / 6`` and ``m_bar g`` are
    computed once per call, and the masses of (23)-(24) once per value of the ballast:
    the two middle stages share it), so the result is bitwise that of
    :meth:`GliderModel._rk4_reference` applied ``n`` times.

    With a list ``hits``, the plant's limits act at every step, as the simulator applies
    them: the pump stops (``u4 = 0`` for that step) when the ballast is at the end of its
    range it would be driven beyond, and after the step the state is held in range by
    :func:`apply_limits_list`; the names of the limited states (``'mb'``, ``'rp1'``,
    ``'rp3'``) are appended to ``hits`` on their first occurrence. Bitwise the same as
    those operations around single steps.
    """
    p = vehicle
    m_h, m_f1, m_f3, m_bar, m = p.m_h, p.m_f1, p.m_f3, p.m_bar, p.m
    K_D0, K_D, K_L0, K_L, K_M0, K_M = p.K_D0, p.K_D, p.K_L0, p.K_L, p.K_M0, p.K_M
    J2, g = p.J2, p.g
    mbg = m_bar * g
    c1, c3 = float(current[0]), float(current[1])
    atan2, sin, cos = math.atan2, math.sin, math.cos

    lim = vehicle.actuators
    rp1_min, rp1_max, rp3_min, rp3_max = lim.rp1_min, lim.rp1_max, lim.rp3_min, lim.rp3_max
    mb_min, mb_max = lim.mb_min, lim.mb_max

    def rk4(s, u1, u3, u4, h, n, hits=None):
        x, z, th, w, v1, v3, r1, r3, p1, p3, mb = s
        hh = 0.5 * h
        h6 = h / 6.0
        # The momenta and the ballast have constant derivatives (the inputs).
        dp1 = u1 + 2.0 * u1 + 2.0 * u1 + u1
        dp3 = u3 + 2.0 * u3 + 2.0 * u3 + u3
        a4 = u4
        dmb = u4 + 2.0 * u4 + 2.0 * u4 + u4
        for _ in range(n):
            if hits is not None:
                if (mb >= mb_max and a4 > 0.0) or (mb <= mb_min and a4 < 0.0):
                    u4, dmb = 0.0, 0.0      # the pump stops at the end of the tank
                    if 'mb' not in hits:
                        hits.append('mb')
                elif u4 != a4:
                    u4 = a4
                    dmb = u4 + 2.0 * u4 + 2.0 * u4 + u4
            # The four stages of (19)-(26), the masses of (23)-(24) once per ballast value.
            p1h, p3h, mbh = p1 + hh * u1, p3 + hh * u3, mb + hh * u4
            mh = m_h + mb
            m1a = mh + m_f1
            m3a = mh + m_f3
            m0ga = (mh + m_bar - m) * g
            alpha = atan2(v3, v1)
            V2 = v1 * v1 + v3 * v3
            D = (K_D0 + K_D * alpha * alpha) * V2
            L = (K_L0 + K_L * alpha) * V2
            sa, ca = sin(alpha), cos(alpha)
            st, ct = sin(th), cos(th)
            ax = v1 * ct + v3 * st + c1
            az = -v1 * st + v3 * ct + c3
            aw = ((m3a - m1a) * v1 * v3 - mbg * (r1 * ct + r3 * st)
                  + (K_M0 + K_M * alpha) * V2 - r3 * u1 + r1 * u3) / J2
            av1 = (-m3a * v3 * w - p3 * w - m0ga * st + L * sa - D * ca
                   - u1) / m1a
            av3 = (m1a * v1 * w + p1 * w + m0ga * ct - L * ca - D * sa
                   - u3) / m3a
            ar1 = p1 / m_bar - v1 - r3 * w
            ar3 = p3 / m_bar - v3 + r1 * w
            bth = w + hh * aw
            s1, s2, s3, s4, s5 = (v1 + hh * av1, v3 + hh * av3, r1 + hh * ar1, r3 + hh * ar3,
                                  th + hh * w)
            mh = m_h + mbh
            m1b = mh + m_f1
            m3b = mh + m_f3
            m0gb = (mh + m_bar - m) * g
            alpha = atan2(s2, s1)
            V2 = s1 * s1 + s2 * s2
            D = (K_D0 + K_D * alpha * alpha) * V2
            L = (K_L0 + K_L * alpha) * V2
            sa, ca = sin(alpha), cos(alpha)
            st, ct = sin(s5), cos(s5)
            bx = s1 * ct + s2 * st + c1
            bz = -s1 * st + s2 * ct + c3
            bw = ((m3b - m1b) * s1 * s2 - mbg * (s3 * ct + s4 * st)
                  + (K_M0 + K_M * alpha) * V2 - s4 * u1 + s3 * u3) / J2
            bv1 = (-m3b * s2 * bth - p3h * bth - m0gb * st + L * sa - D * ca
                   - u1) / m1b
            bv3 = (m1b * s1 * bth + p1h * bth + m0gb * ct - L * ca - D * sa
                   - u3) / m3b
            br1 = p1h / m_bar - s1 - s4 * bth
            br3 = p3h / m_bar - s2 + s3 * bth
            cth = w + hh * bw
            s1, s2, s3, s4, s5 = (v1 + hh * bv1, v3 + hh * bv3, r1 + hh * br1, r3 + hh * br3,
                                  th + hh * bth)
            alpha = atan2(s2, s1)
            V2 = s1 * s1 + s2 * s2
            D = (K_D0 + K_D * alpha * alpha) * V2
            L = (K_L0 + K_L * alpha) * V2
            sa, ca = sin(alpha), cos(alpha)
            st, ct = sin(s5), cos(s5)
            cx = s1 * ct + s2 * st + c1
            cz = -s1 * st + s2 * ct + c3
            cw = ((m3b - m1b) * s1 * s2 - mbg * (s3 * ct + s4 * st)
                  + (K_M0 + K_M * alpha) * V2 - s4 * u1 + s3 * u3) / J2
            cv1 = (-m3b * s2 * cth - p3h * cth - m0gb * st + L * sa - D * ca
                   - u1) / m1b
            cv3 = (m1b * s1 * cth + p1h * cth + m0gb * ct - L * ca - D * sa
                   - u3) / m3b
            cr1 = p1h / m_bar - s1 - s4 * cth
            cr3 = p3h / m_bar - s2 + s3 * cth
            dth = w + h * cw
            s1, s2, s3, s4, s5 = (v1 + h * cv1, v3 + h * cv3, r1 + h * cr1, r3 + h * cr3,
                                  th + h * cth)
            s6, s7 = p1 + h * u1, p3 + h * u3
            mh = m_h + (mb + h * u4)
            m1a = mh + m_f1
            m3a = mh + m_f3
            m0ga = (mh + m_bar - m) * g
            alpha = atan2(s2, s1)
            V2 = s1 * s1 + s2 * s2
            D = (K_D0 + K_D * alpha * alpha) * V2
            L = (K_L0 + K_L * alpha) * V2
            sa, ca = sin(alpha), cos(alpha)
            st, ct = sin(s5), cos(s5)
            dx = s1 * ct + s2 * st + c1
            dz = -s1 * st + s2 * ct + c3
            dw = ((m3a - m1a) * s1 * s2 - mbg * (s3 * ct + s4 * st)
                  + (K_M0 + K_M * alpha) * V2 - s4 * u1 + s3 * u3) / J2
            dv1 = (-m3a * s2 * dth - s7 * dth - m0ga * st + L * sa - D * ca
                   - u1) / m1a
            dv3 = (m1a * s1 * dth + s6 * dth + m0ga * ct - L * ca - D * sa
                   - u3) / m3a
            dr1 = s6 / m_bar - s1 - s4 * dth
            dr3 = s7 / m_bar - s2 + s3 * dth
            x = x + h6 * (ax + 2.0 * bx + 2.0 * cx + dx)
            z = z + h6 * (az + 2.0 * bz + 2.0 * cz + dz)
            th = th + h6 * (w + 2.0 * bth + 2.0 * cth + dth)
            w = w + h6 * (aw + 2.0 * bw + 2.0 * cw + dw)
            v1 = v1 + h6 * (av1 + 2.0 * bv1 + 2.0 * cv1 + dv1)
            v3 = v3 + h6 * (av3 + 2.0 * bv3 + 2.0 * cv3 + dv3)
            r1 = r1 + h6 * (ar1 + 2.0 * br1 + 2.0 * cr1 + dr1)
            r3 = r3 + h6 * (ar3 + 2.0 * br3 + 2.0 * cr3 + dr3)
            p1 = p1 + h6 * dp1
            p3 = p3 + h6 * dp3
            mb = mb + h6 * dmb
            if hits is not None:
                # apply_limits_list, inline (the same operations).
                rel1 = p1 / m_bar - v1 - r3 * w
                if (r1 <= rp1_min and rel1 < 0.0) or (r1 >= rp1_max and rel1 > 0.0) \
                        or not rp1_min <= r1 <= rp1_max:
                    r1 = min(max(r1, rp1_min), rp1_max)
                    p1 = m_bar * (v1 + r3 * w)
                    if 'rp1' not in hits:
                        hits.append('rp1')
                rel3 = p3 / m_bar - v3 + r1 * w
                if (r3 <= rp3_min and rel3 < 0.0) or (r3 >= rp3_max and rel3 > 0.0) \
                        or not rp3_min <= r3 <= rp3_max:
                    r3 = min(max(r3, rp3_min), rp3_max)
                    p3 = m_bar * (v3 - r1 * w)
                    if 'rp3' not in hits:
                        hits.append('rp3')
                if not mb_min <= mb <= mb_max:
                    mb = min(max(mb, mb_min), mb_max)
                    if 'mb' not in hits:
                        hits.append('mb')
        return [x, z, th, w, v1, v3, r1, r3, p1, p3, mb]

    return rk4


def apply_limits(vehicle, s):
    """Hold the moving mass and the ballast inside their physical range (hard stops).

    A moving mass at a stop keeps no velocity into the stop relative to the body: its
    momentum is set so that ``dr_p/dt`` along that axis is zero, from (25)-(26).

    Parameters
    ----------
    vehicle : Vehicle
    s : array_like, shape (11,)

    Returns
    -------
    s : numpy.ndarray, shape (11,)
        The state inside the limits (a copy).
    hit : tuple of str
        Names of the limited states (``'rp1'``, ``'rp3'``, ``'mb'``), empty when none.
    """
    state, hit = apply_limits_list(vehicle, as_state(s).tolist())
    return np.array(state), hit


def apply_limits_list(vehicle, s):
    """:func:`apply_limits` on a list of 11 floats (the simulator's inner loop).

    Returns
    -------
    s : list of float
        The state inside the limits (``s`` itself when nothing is limited, else a copy).
    hit : tuple of str
        Names of the limited states, empty when none.
    """
    lim = vehicle.actuators
    m_bar = vehicle.m_bar
    _, _, _, w, v1, v3, r1, r3, p1, p3, mb = s
    hit = ()
    rel1 = p1 / m_bar - v1 - r3 * w
    if (r1 <= lim.rp1_min and rel1 < 0.0) or (r1 >= lim.rp1_max and rel1 > 0.0) \
            or not lim.rp1_min <= r1 <= lim.rp1_max:
        s = list(s)
        r1 = min(max(r1, lim.rp1_min), lim.rp1_max)
        s[6] = r1
        s[8] = m_bar * (v1 + r3 * w)
        hit += ('rp1',)
    rel3 = p3 / m_bar - v3 + r1 * w
    if (r3 <= lim.rp3_min and rel3 < 0.0) or (r3 >= lim.rp3_max and rel3 > 0.0) \
            or not lim.rp3_min <= r3 <= lim.rp3_max:
        s = list(s) if not hit else s
        s[7] = min(max(r3, lim.rp3_min), lim.rp3_max)
        s[9] = m_bar * (v3 - r1 * w)
        hit += ('rp3',)
    if not lim.mb_min <= mb <= lim.mb_max:
        s = list(s) if not hit else s
        s[10] = min(max(mb, lim.mb_min), lim.mb_max)
        hit += ('mb',)
    return s, hit


def glide_angle(s):
    """Glide path angle ``xi = theta - alpha`` [rad] of a state (negative = downward)."""
    s = as_state(s)
    return float(s[IX['theta']] - math.atan2(s[IX['v3']], s[IX['v1']]))


def speed(s):
    """Speed through the water ``V = sqrt(v1^2 + v3^2)`` [m/s] of a state."""
    s = as_state(s)
    return float(math.hypot(s[IX['v1']], s[IX['v3']]))


#: Reduced state of the single-degree-of-freedom moving mass (r_p3 fixed), section II end.
STATE_NAMES_1DOF = ('x', 'z', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'pp1', 'mb')
INPUT_NAMES_1DOF = ('u1', 'u4')
_KEEP_1DOF = [IX[name] for name in STATE_NAMES_1DOF]


class GliderModel1DOF:
    """The glider with the moving mass restricted to body e1 (r_p3 fixed), eq. (32).

    ``P_p3 = m_bar (v3 - r_p1 Omega2)`` is no longer a state, and ``u3 = dP_p3/dt`` becomes
    the constraint force that keeps ``dr_p3/dt = 0``. It is computed in closed form from
    (22), (24) and the time derivative of (32), which is equivalent to the paper's Z-matrix
    form of (22) and (24).

    Note: the paper prints the right-hand side of the Z-matrix equation with
    ``+ r_p1 m_bar Omega2 dr_p1/dt`` and ``- m_bar Omega2 dr_p1/dt``; differentiating (32)
    gives the opposite signs, which is what this class implements (see the tests).

    Parameters
    ----------
    vehicle : Vehicle
    rp3 : float
        The fixed vertical position of the moving mass [m].

    State ``(x, z, theta, omega2, v1, v3, rp1, pp1, mb)``, input ``(u1, u4)``.
    """

    def __init__(self, vehicle, rp3, current=(0.0, 0.0), environment=None):
        self.full = GliderModel(vehicle, current, environment)
        self.vehicle = vehicle
        self.rp3 = float(rp3)

    def embed(self, s):
        """Full 11-entry state of a reduced 9-entry state, with ``pp3`` from eq. (32)."""
        s = np.asarray(s, dtype=float)
        if s.shape != (len(STATE_NAMES_1DOF),):
            raise DimensionError(f'1-DOF state must have shape (9,), got {s.shape}')
        full = np.zeros(N_STATE)
        full[_KEEP_1DOF] = s
        full[IX['rp3']] = self.rp3
        full[IX['pp3']] = self.vehicle.m_bar * (full[IX['v3']] - full[IX['rp1']]
                                                * full[IX['omega2']])
        return full

    def reduce(self, full):
        """Reduced 9-entry state of a full state (drops ``rp3`` and ``pp3``)."""
        return as_state(full)[_KEEP_1DOF].copy()

    def constraint_input(self, s, u):
        """The ``u3`` [N] that holds ``r_p3`` fixed, for reduced state ``s``, input ``(u1, u4)``.
        """
        p = self.vehicle
        full = self.embed(s)
        u1, u4 = np.asarray(u, dtype=float)
        f0 = self.full._rhs(full.tolist(), float(u1), 0.0, float(u4))
        w, r1 = full[IX['omega2']], full[IX['rp1']]
        m3 = p.m_h + full[IX['mb']] + p.m_f3
        num = p.m_bar * (f0[IX['v3']] - f0[IX['rp1']] * w - r1 * f0[IX['omega2']])
        return num / (1.0 + p.m_bar / m3 + p.m_bar * r1 * r1 / p.J2)

    def derivatives(self, s, u):
        """Time derivative of the reduced state, input ``u = (u1, u4)`` [N, kg/s]."""
        u1, u4 = np.asarray(u, dtype=float)
        u3 = self.constraint_input(s, u)
        return self.full.derivatives(self.embed(s), (u1, u3, u4))[_KEEP_1DOF]

    def jacobian(self, s, u):
        """Analytic Jacobians (9 x 9, 9 x 2) of :meth:`derivatives`, by the chain rule
        through the full model's analytic Jacobian and the implicit constraint force."""
        p = self.vehicle
        full = self.embed(s)
        u1, u4 = np.asarray(u, dtype=float)
        u3 = self.constraint_input(s, u)
        A, B = self.full.jacobian(full, (u1, u3, u4))
        f = self.full.derivatives(full, (u1, u3, u4))
        w, r1 = full[IX['omega2']], full[IX['rp1']]
        # d(full)/d(reduced): identity on kept entries, pp3 = m_bar (v3 - rp1 omega2).
        E = np.zeros((N_STATE, len(STATE_NAMES_1DOF)))
        E[_KEEP_1DOF, range(len(STATE_NAMES_1DOF))] = 1.0
        red = {name: k for k, name in enumerate(STATE_NAMES_1DOF)}
        E[IX['pp3'], red['v3']] = p.m_bar
        E[IX['pp3'], red['rp1']] = -p.m_bar * w
        E[IX['pp3'], red['omega2']] = -p.m_bar * r1
        # G(full, u) = u3 - m_bar (f_v3 - f_rp1 omega2 - rp1 f_omega2) = 0 defines u3.
        iw, iv3, ir1 = IX['omega2'], IX['v3'], IX['rp1']
        dG = -p.m_bar * (A[iv3] - w * A[ir1] - r1 * A[iw])
        dG[iw] += p.m_bar * f[ir1]
        dG[ir1] += p.m_bar * f[iw]
        dG_du3 = 1.0 - p.m_bar * (B[iv3, 1] - w * B[ir1, 1] - r1 * B[iw, 1])
        dG_du1 = -p.m_bar * (B[iv3, 0] - w * B[ir1, 0] - r1 * B[iw, 0])
        du3_ds = -(dG @ E) / dG_du3
        du3_du1 = -dG_du1 / dG_du3
        Ar = (A @ E + np.outer(B[:, 1], du3_ds))[_KEEP_1DOF]
        Br = np.column_stack([B[:, 0] + B[:, 1] * du3_du1, B[:, 2]])[_KEEP_1DOF]
        return Ar, Br
