"""Closed-loop simulation of the nonlinear and the linearized model (section IV)."""

import dataclasses
import math

import numpy as np

from .linearization import linearize, paper_state
from .control import saturate
from .model import IX, GliderModel, apply_limits


@dataclasses.dataclass
class Trajectory:
    """A sampled run.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Time [s].
    s : numpy.ndarray, shape (N, 11)
        Full state at each time.
    u : numpy.ndarray, shape (N, 3)
        Input applied over [t[k], t[k+1]) (the last row repeats the one before).
    """

    t: np.ndarray
    s: np.ndarray
    u: np.ndarray

    @property
    def glide_angle(self):
        """Glide path angle ``theta - alpha`` [rad] at each sample."""
        return self.s[:, IX['theta']] - np.arctan2(self.s[:, IX['v3']], self.s[:, IX['v1']])

    @property
    def speed(self):
        """Speed through the water [m/s] at each sample."""
        return np.hypot(self.s[:, IX['v1']], self.s[:, IX['v3']])

    def at(self, time):
        """Index of the first sample at or after ``time`` [s]."""
        return int(np.searchsorted(self.t, time - 1e-9))


def simulate(vehicle, s0, controller, t_final, dt=0.02, control_period=None, enable_time=0.0,
             current=(0.0, 0.0), limits=False):
    """Fly the nonlinear model (19)-(29) with a feedback law held between control updates.

    Parameters
    ----------
    vehicle : Vehicle
    s0 : array_like, shape (11,)
        Initial state.
    controller : callable or None
        ``u = controller(s)`` [N, N, kg/s]; None flies open loop (u = 0).
    t_final : float
        Duration [s].
    dt : float
        Integration step [s] (RK4).
    control_period : float, optional
        Period of the control updates [s], a multiple of ``dt``; default ``dt``.
    enable_time : float
        The controller is off (u = 0) before this time [s], as in section IV (5 s).
    current : tuple of float
        Water current (horizontal, vertical) [m/s].
    limits : bool
        Enforce the actuator limits physically: commands saturated by
        :func:`~glider_dynamics.control.saturate`, hard stops by
        :func:`~glider_dynamics.model.apply_limits` after each step.

    Returns
    -------
    Trajectory
    """
    model = GliderModel(vehicle, current)
    every = 1 if control_period is None else max(1, int(round(control_period / dt)))
    n = int(round(t_final / dt))
    t = np.arange(n + 1) * dt
    s = np.empty((n + 1, len(IX)))
    u = np.zeros((n + 1, 3))
    s[0] = s0
    cmd = np.zeros(3)
    for k in range(n):
        if k % every == 0:
            cmd = (np.asarray(controller(s[k]), dtype=float)
                   if controller is not None and t[k] >= enable_time - 1e-9 else np.zeros(3))
        if limits:
            cmd = saturate(vehicle, s[k], cmd)
        u[k] = cmd
        s[k + 1] = model.step(s[k], cmd, dt)
        if limits:
            s[k + 1] = apply_limits(vehicle, s[k + 1])[0]
        if not np.all(np.isfinite(s[k + 1])):
            raise FloatingPointError(f'the state left the finite numbers at t = {t[k + 1]:.3f} s')
    u[n] = u[n - 1] if n else cmd
    return Trajectory(t, s, u)


def simulate_linear(vehicle, eq, K, x0, t_final, dt=0.02, t0=0.0, origin=(0.0, 0.0)):
    """Fly the linearization (48) about ``eq`` with ``u = -K dx``, from a full state ``x0``.

    The linear state is mapped back to full coordinates for comparison; the horizontal
    position x is integrated from (19) linearized about the glide.

    Returns
    -------
    Trajectory
        Starting at time ``t0``.
    """
    A, B = linearize(vehicle, eq)
    Acl = A - B @ K
    x_d = paper_state(eq.state(), eq.xi)
    x_d[0] = 0.0
    dx = paper_state(x0, eq.xi, origin) - x_d
    n = int(round(t_final / dt))
    t = t0 + np.arange(n + 1) * dt
    # Exact discretization of the closed loop.
    from scipy.linalg import expm
    Phi = expm(Acl * dt)
    xs = np.empty((n + 1, len(dx)))
    xs[0] = dx
    for k in range(n):
        xs[k + 1] = Phi @ xs[k]
    us = -(K @ xs.T).T
    full = np.tile(eq.state(), (n + 1, 1))
    full[:, 2:] += xs[:, 1:]
    # Along-track x' grows at the glide speed; z' is the linear state; rotate back to (x, z).
    xi = eq.xi
    xp0 = math.cos(xi) * (x0[IX['x']] - origin[0]) - math.sin(xi) * (x0[IX['z']] - origin[1])
    xp = xp0 + eq.speed * (t - t0)
    zp = xs[:, 0]
    full[:, IX['x']] = origin[0] + math.cos(xi) * xp + math.sin(xi) * zp
    full[:, IX['z']] = origin[1] - math.sin(xi) * xp + math.cos(xi) * zp
    return Trajectory(t, full, us)
