"""LQR design about a steady glide (section IV), with python-control's names.

``K, S, E = lqr(A, B, Q, R)`` as in python-control: gain, Riccati solution, closed-loop
eigenvalues; the control law is ``u = u_d - K (x - x_d)``.

:func:`design_integral_lqr` adds integral action on the speed and on r_p3 (not in the
paper): the steady glides form a three-parameter family (glide angle, speed, r_p3), z' is
already the integral of the glide-angle error, so integrators of the other two make the
closed loop settle on the commanded glide of whatever vehicle it flies, not on the
equilibrium of the vehicle file (which, with a mismatched vehicle, the proportional gain
alone trades against the other states).
"""

import dataclasses
import functools
import math

import numpy as np

from .exceptions import DesignError, DimensionError
from .linearization import PAPER_STATE_NAMES, c2d, linearize, paper_state
from .model import IX

#: The full state's entries of the paper's state (x in place of z', which is computed).
_PAPER_OF_FULL = np.array([IX['x']] + [IX[name] for name in PAPER_STATE_NAMES[1:]])

#: State weights of section IV for (z', theta, Omega2, v1, v3, rp1, rp3, Pp1, Pp3, mb).
PAPER_Q = np.diag([0.05, 0.5, 1.0, 2.0, 2.0, 0.1, 0.1, 1.0, 1.0, 0.5])
#: Input weights of section IV for (u1, u3, u4).
PAPER_R = np.diag([1.0, 1.0, 1.0])


def _check_weights(A, B, Q, R):
    A, B, Q, R = (np.asarray(M, dtype=float) for M in (A, B, Q, R))
    n, m = B.shape
    if A.shape != (n, n):
        raise DimensionError(f'A must be {n}x{n}, got {A.shape}')
    if Q.shape != (n, n):
        raise DimensionError(f'Q must be {n}x{n}, got {Q.shape}')
    if R.shape != (m, m):
        raise DimensionError(f'R must be {m}x{m}, got {R.shape}')
    return A, B, Q, R


def lqr(A, B, Q, R):
    """Continuous-time LQR: minimise ``int x'Qx + u'Ru dt`` for ``dx/dt = Ax + Bu``.

    Returns
    -------
    K : numpy.ndarray, shape (m, n)
        Gain of ``u = -K x``.
    S : numpy.ndarray, shape (n, n)
        Solution of the continuous algebraic Riccati equation.
    E : numpy.ndarray, shape (n,)
        Closed-loop eigenvalues, ``eig(A - B K)``.

    Raises
    ------
    DesignError
        The Riccati equation has no finite solution for these weights.
    """
    A, B, Q, R = _check_weights(A, B, Q, R)
    import scipy.linalg     # here: a node that never designs a controller need not
    try:
        S = scipy.linalg.solve_continuous_are(A, B, Q, R)
        K = np.linalg.solve(R, B.T @ S)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
        raise _design_error('continuous', exc) from exc
    _check_gain(K, 'continuous')
    return K, S, np.linalg.eigvals(A - B @ K)


def dlqr(F, G, Q, R):
    """Discrete-time LQR: minimise ``sum x'Qx + u'Ru`` for ``x[k+1] = F x[k] + G u[k]``.

    Returns
    -------
    K, S, E
        Gain, discrete Riccati solution and closed-loop eigenvalues ``eig(F - G K)``.

    Raises
    ------
    DesignError
        The Riccati equation has no finite solution for these weights.
    """
    F, G, Q, R = _check_weights(F, G, Q, R)
    import scipy.linalg
    try:
        S = scipy.linalg.solve_discrete_are(F, G, Q, R)
        K = np.linalg.solve(R + G.T @ S @ G, G.T @ S @ F)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
        raise _design_error('discrete', exc) from exc
    _check_gain(K, 'discrete')
    return K, S, np.linalg.eigvals(F - G @ K)


def _design_error(kind, exc):
    return DesignError(f'the {kind} LQR design has no finite solution for these weights '
                       f'({type(exc).__name__}: {exc})')


def _check_gain(K, kind):
    if not np.all(np.isfinite(K)):
        raise DesignError(f'the {kind} LQR design gave a gain that is not finite (check the '
                          'weights Q and R)')


def design_lqr(vehicle, eq, Q=None, R=None, period=None):
    """LQR gain for the glide ``eq``, continuous or for a sampled controller.

    Parameters
    ----------
    vehicle : Vehicle
    eq : GlideEquilibrium
    Q, R : array_like, optional
        Weights; default :data:`PAPER_Q`, :data:`PAPER_R`.
    period : float, optional
        Control period [s]. When given, the linearization is discretized with a zero-order
        hold and the weights sampled as ``Q period``, ``R period`` (so the gain tends to the
        continuous one as the period shrinks).

    Returns
    -------
    K, S, E
        As :func:`lqr` or :func:`dlqr`; ``E`` are continuous eigenvalues, or discrete ones
        (inside the unit circle) when ``period`` is given.
    """
    A, B = linearize(vehicle, eq)
    Q = PAPER_Q if Q is None else np.asarray(Q, dtype=float)
    R = PAPER_R if R is None else np.asarray(R, dtype=float)
    if period is None:
        return lqr(A, B, Q, R)
    F, G = c2d(A, B, period)
    return dlqr(F, G, Q * period, R * period)


#: The integrated outputs of :func:`design_integral_lqr`, in order.
INTEGRAL_OUTPUTS = ('speed', 'rp3')


def integral_output_matrix(eq):
    """Linearized outputs ``(V - V_d, r_p3 - r_p3d) = C (x - x_d)`` about the glide ``eq``.

    Returns
    -------
    numpy.ndarray, shape (2, 10)
        In the paper's coordinates; V is linearized as ``(v1_d dv1 + v3_d dv3) / V_d``.
    """
    C = np.zeros((len(INTEGRAL_OUTPUTS), 10))
    C[0, 3], C[0, 4] = eq.v1 / eq.speed, eq.v3 / eq.speed
    C[1, 6] = 1.0
    return C


def integral_outputs(s, eq):
    """The integrated outputs ``(V - V_d [m/s], r_p3 - r_p3d [m])`` of a full state ``s``."""
    return np.array([math.hypot(s[IX['v1']], s[IX['v3']]) - eq.speed, s[IX['rp3']] - eq.rp3])


def design_integral_lqr(vehicle, eq, Q=None, R=None, Qi=(1.0, 1.0), period=None):
    """LQR gain with integral action on the speed and on r_p3, for the glide ``eq``.

    The state is augmented with ``q = int (V - V_d, r_p3 - r_p3d) dt``. Continuous:
    ``dq/dt = C x``; sampled (``period`` given): ``q[k+1] = q[k] + period C x[k]`` (forward
    Euler, as :class:`~glider_control.core.ControllerCore` integrates), with the plant
    discretized by a zero-order hold and the weights sampled as in :func:`design_lqr`.

    Parameters
    ----------
    vehicle : Vehicle
    eq : GlideEquilibrium
    Q, R : array_like, optional
        Weights of the paper's state and input (default :data:`PAPER_Q`, :data:`PAPER_R`).
    Qi : sequence of float
        Weights of the two integrals, > 0 [1/m^2, 1/(m s)^2].
    period : float, optional
        Control period [s].

    Returns
    -------
    K : numpy.ndarray, shape (3, 12)
        Gain of ``u = -K (x - x_d, q)``: the first 10 columns act on the paper's state, the
        last two on ``q``.
    S, E
        Riccati solution and closed-loop eigenvalues (discrete ones when ``period`` is
        given).

    Raises
    ------
    ValueError
        If a weight of ``Qi`` is not finite and > 0 (a zero weight leaves an undamped
        integrator, for which no stabilizing solution exists).
    """
    Qi = np.asarray(Qi, dtype=float)
    if Qi.shape != (len(INTEGRAL_OUTPUTS),) or not np.all(np.isfinite(Qi)) \
            or not np.all(Qi > 0.0):
        raise ValueError(f'Qi must be {len(INTEGRAL_OUTPUTS)} finite weights > 0 '
                         f'(got {Qi.tolist()})')
    A, B = linearize(vehicle, eq)
    Q = PAPER_Q if Q is None else np.asarray(Q, dtype=float)
    R = PAPER_R if R is None else np.asarray(R, dtype=float)
    C = integral_output_matrix(eq)
    n, m, ni = A.shape[0], B.shape[1], len(Qi)
    Qa = np.zeros((n + ni, n + ni))
    Qa[:n, :n] = Q
    Qa[n:, n:] = np.diag(Qi)
    if period is None:
        Aa = np.block([[A, np.zeros((n, ni))], [C, np.zeros((ni, ni))]])
        return lqr(Aa, np.vstack([B, np.zeros((ni, m))]), Qa, R)
    F, G = c2d(A, B, period)
    Fa = np.block([[F, np.zeros((n, ni))], [period * C, np.eye(ni)]])
    return dlqr(Fa, np.vstack([G, np.zeros((ni, m))]), Qa * period, R * period)


@dataclasses.dataclass
class GlideController:
    """State feedback ``u = -K (x - x_d)`` about a glide, saturated to the vehicle limits.

    Attributes
    ----------
    vehicle : Vehicle
    eq : GlideEquilibrium
        The commanded glide (``u_d = 0`` at every steady glide).
    K : numpy.ndarray, shape (3, 10)
        Gain in the paper's coordinates.
    origin : tuple of float
        A point (x, z) [m] of the desired glide line.
    """

    vehicle: object
    eq: object
    K: np.ndarray
    origin: tuple = (0.0, 0.0)
    # (eq, x_d) of the last command: the glide's x_d without hashing eq at every call.
    _desired_of: tuple = dataclasses.field(default=(None, None), init=False, repr=False,
                                           compare=False)

    @classmethod
    def design(cls, vehicle, eq, Q=None, R=None, period=None, origin=(0.0, 0.0)):
        """Design the LQR gain with :func:`design_lqr` and build the controller."""
        K, _, _ = design_lqr(vehicle, eq, Q, R, period)
        return cls(vehicle, eq, K, tuple(origin))

    def error(self, s):
        """``x - x_d`` in the paper's coordinates for a full state ``s``."""
        return paper_state(s, self.eq.xi, self.origin) - _desired(self.eq)

    def command(self, s):
        """Unsaturated command ``(u1, u3, u4)`` [N, N, kg/s] for a full state ``s`` (shape
        (11,); an array of states, shape (N, 11), gives the commands, shape (N, 3))."""
        s = np.asarray(s, dtype=float)
        if s.shape != (len(IX),):
            return -(self.error(s) @ self.K.T)
        # error(s) for one state, with the same operations.
        eq = self.eq
        of, x_d = self._desired_of
        if of is not eq:
            x_d = _desired(eq)
            self._desired_of = (eq, x_d)
        x = s.take(_PAPER_OF_FULL)
        x[0] = (math.sin(eq.xi) * (s[0] - self.origin[0])
                + math.cos(eq.xi) * (s[1] - self.origin[1]))        # z' (30)
        return self.K @ (x_d - x)          # -K (x - x_d), the same bits

    def __call__(self, s):
        """Command for state ``s``, saturated by :func:`saturate` to the vehicle limits."""
        return saturate(self.vehicle, s, self.command(s))


@functools.lru_cache(maxsize=64)
def _desired(eq):
    """``x_d`` of a glide in the paper's coordinates (z' = 0), read-only."""
    x_d = paper_state(eq.state(), eq.xi)
    x_d[0] = 0.0
    x_d.flags.writeable = False
    return x_d


def saturate(vehicle, s, u):
    """Clip a command to the actuator limits, given the current state.

    The forces are clipped to ``|u1| <= u1_max``, ``|u3| <= u3_max``; the pump rate to
    ``|u4| <= u4_max`` and to zero where it would drive the ballast beyond its range.

    Returns
    -------
    numpy.ndarray, shape (3,)
    """
    lim = vehicle.actuators
    u1, u3, u4 = np.asarray(u, dtype=float).tolist()
    # min/max of floats: np.clip's values (also for NaN), without its per-call cost.
    u1 = min(max(u1, -lim.u1_max), lim.u1_max)
    u3 = min(max(u3, -lim.u3_max), lim.u3_max)
    u4 = min(max(u4, -lim.u4_max), lim.u4_max)
    mb = s[-1]
    if (mb >= lim.mb_max and u4 > 0.0) or (mb <= lim.mb_min and u4 < 0.0):
        u4 = 0.0
    return np.array([u1, u3, u4])
