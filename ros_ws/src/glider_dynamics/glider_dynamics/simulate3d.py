"""Closed- and open-loop runs of the 3-D model (:mod:`~glider_dynamics.model3d`)."""

import dataclasses
import math
from typing import Callable, Optional

import numpy as np

from .model3d import (
    IX3, N_INPUT_3D, N_STATE_3D, GliderModel3D, MassServo, apply_limits3d, as_input3d,
    as_state3d, planar_input, reduce_planar, saturate3d)


@dataclasses.dataclass
class Trajectory3D:
    """A sampled 3-D run.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Time [s].
    s : numpy.ndarray, shape (N, 20)
        State at each time.
    u : numpy.ndarray, shape (N, 5)
        Input held over [t[k], t[k+1]) (the servo's force on its axes when a servo flies;
        the last row repeats the one before).
    """

    t: np.ndarray
    s: np.ndarray
    u: np.ndarray

    def euler(self):
        """Roll, pitch and heading [rad] at each sample, shape (N, 3); heading unwrapped."""
        q = self.s[:, 3:7] / np.linalg.norm(self.s[:, 3:7], axis=1)[:, None]
        q0, q1, q2, q3 = q.T
        r20 = 2 * (q1 * q3 - q0 * q2)
        r21 = 2 * (q2 * q3 + q0 * q1)
        r22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
        r10 = 2 * (q1 * q2 + q0 * q3)
        r00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
        return np.column_stack([np.arctan2(r21, r22), np.arctan2(-r20, np.hypot(r21, r22)),
                                np.unwrap(np.arctan2(r10, r00))])

    @property
    def speed(self):
        """Speed through the water [m/s]."""
        return np.linalg.norm(self.s[:, 10:13], axis=1)

    def rotation(self):
        """Rotation matrices ``R(q / |q|)`` at each sample, shape (N, 3, 3)."""
        q0, q1, q2, q3 = self.s[:, 3:7].T
        n = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
        R = np.empty((len(self.t), 3, 3))
        R[:, 0, 0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
        R[:, 0, 1] = 2 * (q1 * q2 - q0 * q3)
        R[:, 0, 2] = 2 * (q1 * q3 + q0 * q2)
        R[:, 1, 0] = 2 * (q1 * q2 + q0 * q3)
        R[:, 1, 1] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
        R[:, 1, 2] = 2 * (q2 * q3 - q0 * q1)
        R[:, 2, 0] = 2 * (q1 * q3 - q0 * q2)
        R[:, 2, 1] = 2 * (q2 * q3 + q0 * q1)
        R[:, 2, 2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
        return R / n[:, None, None]

    def inertial_velocity(self):
        """``R v`` [m/s] (north, east, down) at each sample (through the water)."""
        return np.einsum('nij,nj->ni', self.rotation(), self.s[:, 10:13])

    def glide_angle(self):
        """Glide path angle [rad] through the water, negative downward."""
        vel = self.inertial_velocity()
        return np.arctan2(-vel[:, 2], np.hypot(vel[:, 0], vel[:, 1]))

    def turn_rate(self):
        """Heading rate [rad/s] from the body rates and the attitude."""
        e = self.euler()
        w2, w3 = self.s[:, IX3['omega2']], self.s[:, IX3['omega3']]
        return (w2 * np.sin(e[:, 0]) + w3 * np.cos(e[:, 0])) / np.cos(e[:, 1])

    def turn_radius(self):
        """Radius [m] of the horizontal path through the water: horizontal speed over the
        heading rate (infinite on a straight glide)."""
        vel = self.inertial_velocity()
        with np.errstate(divide='ignore'):
            return np.hypot(vel[:, 0], vel[:, 1]) / np.abs(self.turn_rate())

    def at(self, time):
        """Index of the first sample at or after ``time`` [s]."""
        return int(np.searchsorted(self.t, time - 1e-9))


def simulate3d(model: GliderModel3D, s0, t_final: float, dt: float = 0.02,
               controller: Optional[Callable] = None, control_period: Optional[float] = None,
               enable_time: float = 0.0, u0=None, servo: Optional[MassServo] = None,
               limits: bool = False, record_every: int = 1) -> Trajectory3D:
    """Fly the 3-D model with the input held between control updates.

    Parameters
    ----------
    model : GliderModel3D
    s0 : array_like, shape (20,)
        Initial state.
    t_final : float
        Duration [s].
    dt : float
        RK4 step [s].
    controller : callable, optional
        ``u = controller(s)``, the 5-entry input (e.g. :func:`planar_controller`); None holds
        ``u0``.
    control_period : float, optional
        Period of the control updates [s], a multiple of ``dt``; default ``dt``.
    enable_time : float
        The controller is off (``u0``) before this time [s].
    u0 : array_like, shape (5,), optional
        The input while the controller is off (default zero).
    servo : MassServo, optional
        Moving-mass servo flown throughout (its axes override the input's ``u1..u3``).
    limits : bool
        Saturate commands (:func:`~glider_dynamics.model3d.saturate3d`) and hold the stops
        (:func:`~glider_dynamics.model3d.apply_limits3d`) after each step.
    record_every : int
        Keep every n-th step (and the last, so the run ends at ``t_final``).

    Returns
    -------
    Trajectory3D
    """
    s = as_state3d(s0).tolist()
    u_off = np.zeros(N_INPUT_3D) if u0 is None else as_input3d(u0)
    every = 1 if control_period is None else max(1, int(round(control_period / dt)))
    n = int(round(t_final / dt))
    keep = max(1, int(record_every))
    rows = n // keep + 1 + (1 if n % keep else 0)
    T = np.empty(rows)
    S = np.empty((rows, N_STATE_3D))
    U = np.zeros((rows, N_INPUT_3D))
    S[0], T[0] = s, 0.0
    pack = None if servo is None else servo.packed()
    cmd = u_off.tolist()
    vehicle = model.vehicle
    j = 0
    for k in range(n):
        t = k * dt
        if k % every == 0:
            if controller is not None and t >= enable_time - 1e-9:
                cmd = as_input3d(controller(np.array(s))).tolist()
            else:
                cmd = u_off.tolist()
            if limits:
                cmd = saturate3d(vehicle, s, cmd).tolist()
        if k % keep == 0:
            if servo is None:
                U[j] = cmd
            else:                                # model.servo_input, on lists
                d = model.derivatives_list(s, cmd, pack)
                U[j] = (d[16], d[17], d[18], cmd[3], cmd[4])
        s = model.step_list(s, cmd, dt, 1, pack)
        if limits:
            s = apply_limits3d(vehicle, s)[0].tolist()
        if (k + 1) % keep == 0 or k + 1 == n:
            j += 1
            S[j], T[j] = s, (k + 1) * dt
            if not all(math.isfinite(x) for x in s):
                raise FloatingPointError(
                    f'the state left the finite numbers at t = {(k + 1) * dt:.3f} s')
    if j + 1 < rows:
        S, T, U = S[:j + 1], T[:j + 1], U[:j + 1]
    if len(U) > 1:
        U[-1] = U[-2]
    return Trajectory3D(T, S, U)


def planar_controller(controller):
    """A 3-D controller of a planar one: ``u3d = (u1, 0, u3, u4, 0)`` with
    ``(u1, u3, u4) = controller.command(reduce_planar(s))`` (unsaturated, as the paper's run).
    """
    def law(s):
        return planar_input(controller.command(reduce_planar(s)))
    return law
