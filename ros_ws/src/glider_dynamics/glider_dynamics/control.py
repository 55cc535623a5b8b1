"""LQR design about a steady glide (section IV), with python-control's names.

``K, S, E = lqr(A, B, Q, R)`` as in python-control: gain, Riccati solution, closed-loop
eigenvalues; the control law is ``u = u_d - K (x - x_d)``.
"""

import dataclasses

import numpy as np
import scipy.linalg

from .exceptions import DimensionError
from .linearization import c2d, linearize, paper_state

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
    """
    A, B, Q, R = _check_weights(A, B, Q, R)
    S = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ S)
    return K, S, np.linalg.eigvals(A - B @ K)


def dlqr(F, G, Q, R):
    """Discrete-time LQR: minimise ``sum x'Qx + u'Ru`` for ``x[k+1] = F x[k] + G u[k]``.

    Returns
    -------
    K, S, E
        Gain, discrete Riccati solution and closed-loop eigenvalues ``eig(F - G K)``.
    """
    F, G, Q, R = _check_weights(F, G, Q, R)
    S = scipy.linalg.solve_discrete_are(F, G, Q, R)
    K = np.linalg.solve(R + G.T @ S @ G, G.T @ S @ F)
    return K, S, np.linalg.eigvals(F - G @ K)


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

    @classmethod
    def design(cls, vehicle, eq, Q=None, R=None, period=None, origin=(0.0, 0.0)):
        """Design the LQR gain with :func:`design_lqr` and build the controller."""
        K, _, _ = design_lqr(vehicle, eq, Q, R, period)
        return cls(vehicle, eq, K, tuple(origin))

    def error(self, s):
        """``x - x_d`` in the paper's coordinates for a full state ``s``."""
        x = paper_state(s, self.eq.xi, self.origin)
        x_d = paper_state(self.eq.state(), self.eq.xi)
        x_d[0] = 0.0
        return x - x_d

    def command(self, s):
        """Unsaturated command ``(u1, u3, u4)`` [N, N, kg/s] for a full state ``s``."""
        return -self.K @ self.error(s)

    def __call__(self, s):
        """Command for state ``s``, saturated by :func:`saturate` to the vehicle limits."""
        return saturate(self.vehicle, s, self.command(s))


def saturate(vehicle, s, u):
    """Clip a command to the actuator limits, given the current state.

    The forces are clipped to ``|u1| <= u1_max``, ``|u3| <= u3_max``; the pump rate to
    ``|u4| <= u4_max`` and to zero where it would drive the ballast beyond its range.

    Returns
    -------
    numpy.ndarray, shape (3,)
    """
    lim = vehicle.actuators
    u = np.array(u, dtype=float)
    u[0] = np.clip(u[0], -lim.u1_max, lim.u1_max)
    u[1] = np.clip(u[1], -lim.u3_max, lim.u3_max)
    u[2] = np.clip(u[2], -lim.u4_max, lim.u4_max)
    mb = s[-1]
    if (mb >= lim.mb_max and u[2] > 0.0) or (mb <= lim.mb_min and u[2] < 0.0):
        u[2] = 0.0
    return u
