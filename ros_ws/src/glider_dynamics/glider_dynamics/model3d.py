"""The 3-D equations of motion of section II, eq. (18) of Leonard and Graver (2001).

State vector (20 entries, :data:`STATE_NAMES_3D`)::

    s = (x, y, z, q0, q1, q2, q3, omega1, omega2, omega3, v1, v2, v3,
         rp1, rp2, rp3, pp1, pp2, pp3, mb)

with the position ``b = (x, y, z)`` [m] in the inertial frame (north, east, down: map_ned),
the attitude as a unit quaternion ``q = (q0, q1, q2, q3)`` (scalar first) that maps body
(forward, starboard, down: base_link_frd) to inertial coordinates, the body angular
velocity ``Omega`` [rad/s] and velocity relative to the water ``v`` [m/s], the moving-mass
position ``r_p`` [m] and momentum ``P_p`` [kg m/s] in body coordinates and the ballast mass
``m_b`` [kg]. The rotation matrix is ``R(q / |q|)``: a quaternion off the unit sphere (inside
an RK4 stage) still gives an orthogonal R. :meth:`GliderModel3D.step` renormalises q.

Input vector ``u = (u1, u2, u3, u4, delta)`` (:data:`INPUT_NAMES_3D`): ``u_bar = dP_p/dt``
[N] of eq. (11), the pump rate ``u4 = dm_b/dt`` [kg/s] and the rudder angle ``delta`` [rad]
(held over a step; 0 without a rudder). The planar model's input ``(u1, u3, u4)`` is
``(u1, 0, u3, u4, 0)`` here.

The actuator *settings* of a real glider (moving-mass position along e1, roll-mass angle,
rudder, ballast) become inputs through a position servo on the moving mass
(:class:`MassServo`): on its axes ``u_bar`` is the force that makes the mass follow
``d^2 r_p/dt^2 = -omega_n^2 (r_p - r_p*) - 2 zeta omega_n dr_p/dt`` relative to the body
exactly (computed at every RK4 stage from the equations of motion, as a geared drive would
impose it). At the setting the mass is then locked to the body; at any steady motion
``u_bar = 0`` (``P_p`` is constant in the body).

Two forms of the moment equation (``form``):

``'exact'`` (default)
    ``J dOmega/dt = Pi x Omega + P x v + T - dr_p/dt x P_p - r_p x u_bar`` with
    ``P = M v + P_p``, ``Pi = J Omega + r_p x P_p``: what (9) and (14) give. It conserves
    energy and momentum (tests/test_dynamics_model3d.py).
``'paper'``
    The printed (18): ``T_bar = (J Omega + r_p x P_p) x Omega + M v x v + ...``. It lacks
    the term ``-P_p x (Omega x r_p)`` (the two differ by ``P_p x v - dr_p/dt x P_p +
    P_p x (Omega x r_p) = 0``), and so does its planar restriction (22), which is today's
    :class:`~glider_dynamics.model.GliderModel`. With ``form='paper'`` the 3-D model
    restricts to that planar model exactly (see docs/model3d.md).

Forces and moments of the water are modelled in the current frame (drag, side force, lift;
roll, pitch and yaw moments with rotational damping, the rudder's side force and yaw
moment), as in Zhang et al. (2013) and Mahmoudian et al. (2010); see
:class:`~glider_dynamics.vehicle.ThreeD`. The vehicle's hull centre of mass may be off the
centre of buoyancy (``hull_cg``) and the fluid kinetic energy may have the cross term
``D_f``: the paper's general kinetic energy before it sets both to zero. The mass matrix is
then ``K = [[M, D_f^T - m_h hat(r_w)], [D_f + m_h hat(r_w), J]]``; with both zero it is
``diag(M, J)`` as in (18).

The right-hand side and RK4 run on plain floats (the simulator's inner loop), in straight-line
code that :mod:`~glider_dynamics.kernel3d` writes for each model from its constants.
"""

import dataclasses
import math
from typing import Callable, Optional, Sequence, Union

import numpy as np

from . import buoyancy, kernel3d
from .exceptions import DimensionError, VehicleParameterError

STATE_NAMES_3D = ('x', 'y', 'z', 'q0', 'q1', 'q2', 'q3', 'omega1', 'omega2', 'omega3',
                  'v1', 'v2', 'v3', 'rp1', 'rp2', 'rp3', 'pp1', 'pp2', 'pp3', 'mb')
INPUT_NAMES_3D = ('u1', 'u2', 'u3', 'u4', 'delta')
#: Index of each state name in the 3-D state vector.
IX3 = {name: i for i, name in enumerate(STATE_NAMES_3D)}
N_STATE_3D = len(STATE_NAMES_3D)
N_INPUT_3D = len(INPUT_NAMES_3D)
FORMS = ('exact', 'paper')

_POS = slice(0, 3)
_QUAT = slice(3, 7)
_OMEGA = slice(7, 10)
_VEL = slice(10, 13)
_RP = slice(13, 16)
_PP = slice(16, 19)
_MB = 19

#: A water current: a constant 3-vector [m/s] (north, east, down) or a callable ``c(z)`` of
#: the depth [m] returning one (a depth profile).
Current = Union[Sequence[float], Callable[[float], Sequence[float]], None]


def as_state3d(s):
    """``s`` as a float array of shape (20,), or :class:`DimensionError`."""
    arr = np.asarray(s, dtype=float)
    if arr.shape != (N_STATE_3D,):
        raise DimensionError(f'3-D state must have shape ({N_STATE_3D},), got {arr.shape}')
    return arr


def as_input3d(u):
    """``u`` as a float array of shape (5,), or :class:`DimensionError`."""
    arr = np.asarray(u, dtype=float)
    if arr.shape != (N_INPUT_3D,):
        raise DimensionError(f'3-D input must have shape ({N_INPUT_3D},), got {arr.shape}')
    return arr


# -- attitude conversions ----------------------------------------------------------------------
def quaternion_from_euler(roll: float, pitch: float, heading: float) -> np.ndarray:
    """Unit quaternion (scalar first) of the roll-pitch-heading angles [rad].

    The rotation is ``R = Rz(heading) Ry(pitch) Rx(roll)`` (aerospace z-y-x order), body
    (forward, starboard, down) to inertial (north, east, down).
    """
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    ch, sh = math.cos(0.5 * heading), math.sin(0.5 * heading)
    return np.array([cr * cp * ch + sr * sp * sh, sr * cp * ch - cr * sp * sh,
                     cr * sp * ch + sr * cp * sh, cr * cp * sh - sr * sp * ch])


def rotation_matrix(q) -> np.ndarray:
    """Rotation matrix ``R(q / |q|)`` (body to inertial) of a nonzero quaternion."""
    q0, q1, q2, q3 = (float(c) for c in q)
    n = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    if not n > 0.0:
        raise ValueError('the quaternion is zero')
    return np.array([
        [q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
        [2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)],
        [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3],
    ]) / n


def euler_from_quaternion(q):
    """Roll, pitch and heading [rad] of a quaternion (inverse of
    :func:`quaternion_from_euler`; heading in (-pi, pi], pitch in [-pi/2, pi/2])."""
    R = rotation_matrix(q)
    roll = math.atan2(R[2, 1], R[2, 2])
    pitch = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
    heading = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, heading


def gravity_direction(q) -> np.ndarray:
    """``zeta = R^T k``: the direction of gravity in body coordinates."""
    return rotation_matrix(q)[2].copy()


def roll_pitch_heading(s):
    """Roll, pitch and heading [rad] of a 3-D state."""
    return euler_from_quaternion(as_state3d(s)[_QUAT])


def position(s) -> np.ndarray:
    """Position ``(x, y, z)`` [m] (north, east, down) of a 3-D state."""
    return as_state3d(s)[_POS].copy()


def attitude(s) -> np.ndarray:
    """The unit quaternion (scalar first, body to map_ned) of a 3-D state."""
    q = as_state3d(s)[_QUAT]
    return q / np.linalg.norm(q)


def euler_rates(s):
    """Roll, pitch and heading rates [rad/s] of a 3-D state (z-y-x Euler kinematics)."""
    s = as_state3d(s)
    roll, pitch, _ = roll_pitch_heading(s)
    w1, w2, w3 = s[_OMEGA]
    sr, cr = math.sin(roll), math.cos(roll)
    cp = math.cos(pitch)
    return (w1 + (w2 * sr + w3 * cr) * math.tan(pitch), w2 * cr - w3 * sr,
            (w2 * sr + w3 * cr) / cp)


def flow_angles(s):
    """Speed [m/s], angle of attack and sideslip [rad] of a 3-D state:
    ``alpha = atan2(v3, v1)``, ``beta = asin(v2 / V)``."""
    v1, v2, v3 = as_state3d(s)[_VEL]
    V = math.sqrt(v1 * v1 + v2 * v2 + v3 * v3)
    return V, math.atan2(v3, v1), math.atan2(v2, math.hypot(v1, v3))


def glide_angle3d(s, current=(0.0, 0.0, 0.0)):
    """Glide path angle [rad] of a 3-D state: the angle of ``R v`` (plus a current) below the
    horizontal, negative downward (the planar model's ``theta - alpha``)."""
    s = as_state3d(s)
    vel = rotation_matrix(s[_QUAT]) @ s[_VEL] + np.asarray(current, dtype=float)
    return math.atan2(-vel[2], math.hypot(vel[0], vel[1]))


def embed_planar(s2, y: float = 0.0, heading: float = 0.0) -> np.ndarray:
    """The 3-D state of a planar state ``(x, z, theta, omega2, v1, v3, rp1, rp3, pp1, pp3,
    mb)``: in the vertical plane through ``y`` [m] along ``heading`` [rad] (0: x north)."""
    s2 = np.asarray(s2, dtype=float)
    if s2.shape != (11,):
        raise DimensionError(f'planar state must have shape (11,), got {s2.shape}')
    x, z, th, w, v1, v3, r1, r3, p1, p3, mb = s2.tolist()
    s = np.zeros(N_STATE_3D)
    s[0] = x * math.cos(heading)
    s[1] = y + x * math.sin(heading)
    s[2] = z
    s[_QUAT] = quaternion_from_euler(0.0, th, heading)
    s[IX3['omega2']] = w
    s[IX3['v1']], s[IX3['v3']] = v1, v3
    s[IX3['rp1']], s[IX3['rp3']] = r1, r3
    s[IX3['pp1']], s[IX3['pp3']] = p1, p3
    s[_MB] = mb
    return s


def reduce_planar(s) -> np.ndarray:
    """The planar state of a 3-D state: the shared entries, pitch from the quaternion and
    ``x`` the north coordinate (a state off the vertical plane loses its lateral part)."""
    s = as_state3d(s)
    _, pitch, _ = roll_pitch_heading(s)
    i = IX3
    return np.array([s[i['x']], s[i['z']], pitch, s[i['omega2']], s[i['v1']], s[i['v3']],
                     s[i['rp1']], s[i['rp3']], s[i['pp1']], s[i['pp3']], s[_MB]])


def planar_input(u2d) -> np.ndarray:
    """The 3-D input ``(u1, 0, u3, u4, 0)`` of a planar input ``(u1, u3, u4)``."""
    u1, u3, u4 = (float(c) for c in u2d)
    return np.array([u1, 0.0, u3, u4, 0.0])


# -- actuator settings and the mass servo ----------------------------------------------------
def mass_position(vehicle, rp1: float, roll_angle: float = 0.0,
                  rp3: Optional[float] = None) -> np.ndarray:
    """Moving-mass position ``r_p`` [m] of the actuator settings.

    Parameters
    ----------
    vehicle : Vehicle
    rp1 : float
        Position along e1 [m].
    roll_angle : float
        Rotation ``gamma`` of the mass about e1 [rad]: ``r_p = (rp1, rp3 sin gamma, rp3 cos
        gamma)``, positive to starboard. Must be 0 for a vehicle without a roll mass.
    rp3 : float, optional
        Offset below the e1 axis [m]; default ``actuators.rp3_nominal``. Only a vehicle with
        ``three_d.translate_e3`` can set another value.

    Raises
    ------
    VehicleParameterError
        When the vehicle lacks the actuator the setting needs.
    """
    td = vehicle.require_3d()
    if roll_angle != 0.0 and td.roll_mass is None:
        raise VehicleParameterError(
            f'vehicle {vehicle.name} has no roll mass (three_d.roll_mass)', 'three_d.roll_mass')
    nominal = vehicle.actuators.rp3_nominal
    if rp3 is None:
        rp3 = nominal
    elif rp3 != nominal and not td.translate_e3:
        raise VehicleParameterError(
            f'vehicle {vehicle.name} cannot move its mass along e3 (three_d.translate_e3 is '
            f'false): rp3 stays {nominal} m', 'three_d.translate_e3')
    return np.array([float(rp1), rp3 * math.sin(roll_angle), rp3 * math.cos(roll_angle)])


@dataclasses.dataclass(frozen=True)
class MassServo:
    """Position servo of the moving mass: on the axes ``axes`` the force ``u_bar`` that gives
    ``d^2 r_p/dt^2 = -omega^2 (r_p - target) - 2 zeta omega dr_p/dt`` (relative to the body);
    the other axes take the input's ``u_i``.

    Attributes
    ----------
    target : tuple of 3 float
        Commanded ``r_p`` [m] (see :func:`mass_position`).
    omega : float
        Natural frequency [rad/s] (``three_d.servo_omega``).
    zeta : float
        Damping ratio (``three_d.servo_zeta``).
    axes : tuple of 3 bool
        Which body axes the servo drives.
    """

    target: tuple
    omega: float = 1.0
    zeta: float = 1.0
    axes: tuple = (True, True, True)

    @classmethod
    def for_settings(cls, vehicle, rp1, roll_angle=0.0, rp3=None, axes=(True, True, True)):
        """The servo holding the mass at the settings, with the vehicle's servo gains."""
        td = vehicle.require_3d()
        target = tuple(float(c) for c in mass_position(vehicle, rp1, roll_angle, rp3))
        return cls(target, td.servo_omega, td.servo_zeta, tuple(bool(a) for a in axes))

    def gains(self):
        """``(kp, kd)`` [1/s^2, 1/s] of the commanded relative acceleration."""
        return self.omega ** 2, 2.0 * self.zeta * self.omega

    def packed(self):
        """The tuple the RK4 kernel takes (built once: the servo is immutable)."""
        pack = self.__dict__.get('_packed')
        if pack is None:
            kp, kd = self.gains()
            pack = (tuple(self.target), kp, kd, tuple(bool(a) for a in self.axes))
            object.__setattr__(self, '_packed', pack)
        return pack


def _skew(x):
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


class GliderModel3D:
    """The 3-D glider model (18) for one vehicle, with a fixed-step RK4 integrator.

    Parameters
    ----------
    vehicle : Vehicle
        Must have a ``three_d`` section.
    current : sequence of 3 float or callable, optional
        Water current (north, east, down) [m/s], constant or a function ``c(z)`` of the depth
        (a depth profile). It carries the vehicle (``db/dt = R v + c``); the vehicle's
        dynamics see the water as uniform (exact for a uniform current).
    displaced_mass : callable, optional
        Displaced-mass hook ``m(z)`` [kg] (see :mod:`~glider_dynamics.buoyancy`); None for the
        constant ``vehicle.m``.
    form : str
        ``'exact'`` or ``'paper'`` (module docstring).
    hydrostatics : callable, optional
        ``h(z, zeta1, zeta2, zeta3)`` -> (displaced mass [kg], its first moment about the CB
        in body coordinates [kg m], 3 floats), e.g.
        :meth:`~glider_dynamics.surface.HullSurface.hydrostatics`: a hull breaking the
        surface, whose buoyancy acts at the centre of its submerged part (the moment ``-g h x
        zeta``). It replaces ``displaced_mass`` in the equations of motion (the right-hand
        side and RK4); :meth:`jacobian`-type linearisations and :meth:`energy` keep
        ``displaced_mass``.
    hydrodynamics : bool
        False switches the water's viscous forces and moments off (drag, lift, side force,
        their moments, damping and rudder), leaving the ideal-fluid (added-mass) dynamics:
        for the conservation checks.
    kernel : str, optional
        ``'auto'``, ``'c'`` or ``'python'``: the backend of the generated kernel
        (:class:`~glider_dynamics.kernel3d.Kernel`; default ``$GLIDER_KERNEL``, else
        ``'auto'``: C when it builds, with one logged warning and Python when it cannot).
        Both backends give the same results to the bit.
    """

    def __init__(self, vehicle, current: Current = None,
                 displaced_mass: Optional[buoyancy.DisplacedMass] = None, form: str = 'exact',
                 hydrodynamics: bool = True, hydrostatics: Optional[Callable] = None,
                 kernel: Optional[str] = None):
        self.three_d = vehicle.require_3d()
        if form not in FORMS:
            raise ValueError(f'form must be one of {FORMS} (got {form!r})')
        self.vehicle = vehicle
        self.form = form
        self.hydrodynamics = bool(hydrodynamics)
        self.displaced_mass = displaced_mass
        self.hydrostatics = hydrostatics
        if current is None:
            current = (0.0, 0.0, 0.0)
        if callable(current):
            self.current = current
        else:
            c = tuple(float(x) for x in current)
            if len(c) != 3 or not all(math.isfinite(x) for x in c):
                raise ValueError(f'current must be 3 finite numbers [m/s] (got {current!r})')
            self.current = c
        self._kernel = kernel3d.make_kernel(self, kernel)

    @property
    def kernel_backend(self) -> str:
        """``'c'`` or ``'python'``: the backend of the generated kernel (``'c'`` unless it was
        asked for Python, the model has a Python callback or a C build failed)."""
        return self._kernel.backend

    # -- parameters --------------------------------------------------------------------------
    def servo(self, rp1, roll_angle=0.0, rp3=None, axes=(True, True, True)) -> MassServo:
        """:meth:`MassServo.for_settings` for this model's vehicle."""
        return MassServo.for_settings(self.vehicle, rp1, roll_angle, rp3, axes)

    def current_at(self, z: float) -> np.ndarray:
        """The current (north, east, down) [m/s] at depth ``z`` [m]."""
        c = self.current(z) if callable(self.current) else self.current
        return np.asarray(c, dtype=float).reshape(3)

    def mass_matrix(self, mb: float) -> np.ndarray:
        """The 6 x 6 matrix ``K`` of ``K d(v, Omega)/dt = (F_bar, T_bar)`` at ballast ``mb``."""
        p, td = self.vehicle, self.three_d
        K = np.zeros((6, 6))
        ms = p.m_h + mb
        K[0, 0], K[1, 1], K[2, 2] = ms + p.m_f1, ms + td.m_f2, ms + p.m_f3
        K[3, 3], K[4, 4], K[5, 5] = td.J1, p.J2, td.J3
        C = np.array(td.D_f, dtype=float).T - p.m_h * _skew(td.hull_cg)
        K[:3, 3:] = C
        K[3:, :3] = C.T
        return K

    # -- right-hand side ---------------------------------------------------------------------
    def derivatives(self, s, u, servo: Optional[MassServo] = None) -> np.ndarray:
        """Time derivative of the state, eq. (18) (in the chosen form).

        Parameters
        ----------
        s : array_like, shape (20,)
            State (module docstring).
        u : array_like, shape (5,)
            Input ``(u1, u2, u3, u4, delta)`` [N, N, N, kg/s, rad].
        servo : MassServo, optional
            Replaces ``u1..u3`` on its axes by the servo's force.

        Returns
        -------
        numpy.ndarray, shape (20,)
        """
        s = as_state3d(s)
        u = as_input3d(u)
        pack = None if servo is None else servo.packed()
        return np.array(self._kernel.rhs(s.tolist(), *u.tolist(), pack))

    def servo_input(self, s, u, servo: MassServo) -> np.ndarray:
        """The input ``(u1, u2, u3, u4, delta)`` with the servo's force on its axes (the
        derivative of ``P_p`` that :meth:`derivatives` returns)."""
        u = as_input3d(u).copy()
        d = self.derivatives(s, u, servo)
        u[:3] = d[_PP]
        return u

    def lock_input(self, s, u4: float = 0.0, delta: float = 0.0) -> np.ndarray:
        """The input whose ``u_bar`` locks the moving mass to the body: ``d^2 r_p/dt^2 = 0``.

        With ``dr_p/dt = 0`` at the start the mass then stays where it is, and the internal
        force does no work (the energy test). Solves the 3 x 3 system of ``u_bar``.
        """
        s = as_state3d(s)
        rhs = self._kernel.rhs
        sl = s.tolist()
        rd = self._rp_rate(s)
        r, w = s[_RP], s[_OMEGA]
        m_bar = self.vehicle.m_bar

        def accel(u1, u2, u3):
            d = rhs(sl, u1, u2, u3, u4, delta)
            return (np.array([u1, u2, u3]) / m_bar - np.array(d[10:13])
                    - np.cross(d[7:10], r) - np.cross(w, rd))
        a0 = accel(0.0, 0.0, 0.0)
        A = np.column_stack([accel(1.0, 0.0, 0.0) - a0, accel(0.0, 1.0, 0.0) - a0,
                             accel(0.0, 0.0, 1.0) - a0])
        ubar = np.linalg.solve(A, -a0)
        return np.concatenate([ubar, [u4, delta]])

    def _rp_rate(self, s):
        return s[_PP] / self.vehicle.m_bar - s[_VEL] - np.cross(s[_OMEGA], s[_RP])

    # -- integration -------------------------------------------------------------------------
    def step(self, s, u, dt: float, servo: Optional[MassServo] = None) -> np.ndarray:
        """One classical RK4 step of ``dt`` [s] with the input (and servo) held; the quaternion
        is renormalised after the step. Deterministic: the same arguments give the same bits.
        """
        s = as_state3d(s)
        u = as_input3d(u)
        pack = None if servo is None else servo.packed()
        return np.array(self._kernel.rk4(s.tolist(), *u.tolist(), float(dt), 1, pack))

    def integrate(self, s, u, duration: float, dt: float,
                  servo: Optional[MassServo] = None) -> np.ndarray:
        """Integrate over ``duration`` [s] in ``ceil(duration / dt)`` equal RK4 steps."""
        s = as_state3d(s)
        u = as_input3d(u)
        if not dt > 0.0 or not duration >= 0.0:
            raise ValueError(f'need dt > 0 and duration >= 0 (got dt={dt}, duration={duration})')
        n = max(1, math.ceil(duration / dt - 1e-9)) if duration > 0.0 else 0
        h = duration / n if n else 0.0
        pack = None if servo is None else servo.packed()
        return np.array(self._kernel.rk4(s.tolist(), *u.tolist(), h, n, pack))

    def step_list(self, s, u, h, n=1, servo_pack=None):
        """:meth:`integrate` on plain lists (the simulator's inner loop): ``s`` 20 floats,
        ``u`` 5 floats, ``servo_pack`` from :meth:`MassServo.packed` or None."""
        return self._kernel.rk4(s, u[0], u[1], u[2], u[3], u[4], h, n, servo_pack)

    def derivatives_list(self, s, u, servo_pack=None):
        """:meth:`derivatives` on plain lists, as :meth:`step_list` (with a servo, entries
        16-18 are its force ``u_bar``)."""
        return self._kernel.rhs(s, u[0], u[1], u[2], u[3], u[4], servo_pack)

    # -- invariants (tests, diagnostics) -----------------------------------------------------
    def energy(self, s) -> float:
        """Kinetic plus potential energy [J] of vehicle, moving mass and fluid:
        ``T = (v, Omega)' K (v, Omega) / 2 + |P_p|^2 / (2 m_bar)``, ``U = -g (m_0 z + zeta .
        (m_bar r_p + m_h r_w))``. Conserved without water forces at constant displaced mass
        when the internal force does no work."""
        s = as_state3d(s)
        p = self.vehicle
        nu = np.concatenate([s[_VEL], s[_OMEGA]])
        T = 0.5 * nu @ self.mass_matrix(s[_MB]) @ nu + s[_PP] @ s[_PP] / (2 * p.m_bar)
        zeta = gravity_direction(s[_QUAT])
        m0 = buoyancy.excess_mass(p, s[_MB], s[2], self.displaced_mass)
        rc = p.m_bar * s[_RP] + p.m_h * np.asarray(self.three_d.hull_cg)
        return float(T - p.g * (m0 * s[2] + zeta @ rc))

    def momenta(self, s):
        """Body momenta ``P`` [kg m/s] and ``Pi`` [kg m^2/s] of the vehicle-fluid system."""
        s = as_state3d(s)
        K = self.mass_matrix(s[_MB])
        lin = K @ np.concatenate([s[_VEL], s[_OMEGA]])
        P = lin[:3] + s[_PP]
        Pi = lin[3:] + np.cross(s[_RP], s[_PP])
        return P, Pi

    def inertial_momenta(self, s):
        """``p = R P`` and the angular momentum about the inertial origin ``pi = R Pi + b x p``
        (eqs. (4)-(5))."""
        s = as_state3d(s)
        R = rotation_matrix(s[_QUAT])
        P, Pi = self.momenta(s)
        p = R @ P
        return p, R @ Pi + np.cross(s[_POS], p)

    # -- Jacobian ----------------------------------------------------------------------------
    def jacobian(self, s, u, servo: Optional[MassServo] = None, with_target: bool = False):
        """Analytic Jacobians of :meth:`derivatives` with respect to the state and the input.

        Parameters
        ----------
        with_target : bool
            Also return the Jacobian with respect to the servo's target (needs a servo).

        Returns
        -------
        A : numpy.ndarray, shape (20, 20)
        B : numpy.ndarray, shape (20, 5)
            With a servo, A includes its feedback, and B the servo's response to u4 and
            delta; the columns of the servo's axes are zero.
        C : numpy.ndarray, shape (20, 3)
            With ``with_target``: ``d(ds/dt)/d target`` (zero columns off the servo's axes).
        """
        s = as_state3d(s)
        u = as_input3d(u)
        if servo is None:
            if with_target:
                raise ValueError('with_target needs a servo')
            return _jacobian(self, s, u)
        # The servo's force u_S solves Gamma(s, u) = d2r_p/dt2(s, u) - a*(s) = 0 on its
        # axes S: differentiate implicitly through the force-input Jacobian.
        u = self.servo_input(s, u, servo)
        A, B = _jacobian(self, s, u)
        d = self.derivatives(s, u)
        m_bar = self.vehicle.m_bar
        r, w = s[_RP], s[_OMEGA]
        rd = self._rp_rate(s)
        wd = d[_OMEGA]
        S = _skew
        # d(dr_p/dt)/ds and d(d2 r_p/dt2)/d(s, u) with
        # d2r_p/dt2 = u_bar/m_bar - v' - Omega' x r_p - Omega x dr_p/dt
        drd = A[_RP]
        dr = np.zeros((3, N_STATE_3D))
        dr[:, _RP] = np.eye(3)
        dw = np.zeros((3, N_STATE_3D))
        dw[:, _OMEGA] = np.eye(3)
        rdd_s = -A[_VEL] + S(r) @ A[_OMEGA] - S(wd) @ dr - S(w) @ drd + S(rd) @ dw
        rdd_u = -B[_VEL] + S(r) @ B[_OMEGA]
        rdd_u[:, :3] += np.eye(3) / m_bar
        kp, kd = servo.gains()
        gam_s = rdd_s + kp * dr + kd * drd
        on = [i for i, a in enumerate(servo.axes) if a]
        gam_u = rdd_u.copy()
        gam_u[:, on] = 0.0                       # the servo overrides these inputs
        H = rdd_u[np.ix_(on, on)]
        dus_ds = -np.linalg.solve(H, gam_s[on])
        dus_du = -np.linalg.solve(H, gam_u[on])
        Bs = B[:, on]
        A = A + Bs @ dus_ds
        B = B.copy()
        B[:, on] = 0.0
        B = B + Bs @ dus_du
        if not with_target:
            return A, B
        C = np.zeros((N_STATE_3D, 3))
        C[:, on] = Bs @ np.linalg.solve(H, kp * np.eye(len(on)))
        return A, B, C


# -- the analytic Jacobian ---------------------------------------------------------------------
def _dR_dq(q):
    """``R(q / |q|)`` and its derivatives with respect to q0..q3 (4 matrices)."""
    q0, q1, q2, q3 = q
    n = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    Rh = rotation_matrix(q) * n
    dRh = [2 * np.array([[q0, -q3, q2], [q3, q0, -q1], [-q2, q1, q0]]),
           2 * np.array([[q1, q2, q3], [q2, -q1, -q0], [q3, q0, -q1]]),
           2 * np.array([[-q2, q1, q0], [q1, q2, q3], [-q0, q3, -q2]]),
           2 * np.array([[-q3, -q0, q1], [q0, -q3, q2], [q1, q2, q3]])]
    return Rh / n, [d / n - Rh * (2 * qi / n ** 2) for d, qi in zip(dRh, q)]


def _hydro_with_derivatives(model, v, w, delta):
    """Body-frame water force and moment and their derivatives w.r.t. v, Omega, delta."""
    p, td = model.vehicle, model.three_d
    rud = td.rudder
    K_SFd, K_MYd = (rud.K_SF_delta, rud.K_MY_delta) if rud is not None else (0.0, 0.0)
    v1, v2, v3 = v
    vxz2 = v1 * v1 + v3 * v3
    zero3, zero33 = np.zeros(3), np.zeros((3, 3))
    if not vxz2 > 0.0 or not model.hydrodynamics:
        return zero3, zero3, zero33, zero33, zero33, zero33, zero3, zero3
    vxz = math.sqrt(vxz2)
    V2 = vxz2 + v2 * v2
    alpha = math.atan2(v3, v1)
    beta = math.atan2(v2, vxz)
    ca, sa, cb, sb = v1 / vxz, v3 / vxz, vxz / math.sqrt(V2), v2 / math.sqrt(V2)
    R = np.array([[ca * cb, -ca * sb, -sa], [sb, cb, 0.0], [sa * cb, -sa * sb, ca]])
    dR_da = np.array([[-sa * cb, sa * sb, -ca], [0.0, 0.0, 0.0], [ca * cb, -ca * sb, -sa]])
    dR_db = np.array([[-ca * sb, -ca * cb, 0.0], [cb, -sb, 0.0], [-sa * sb, -sa * cb, 0.0]])
    fc = V2 * np.array([-(p.K_D0 + p.K_D * alpha ** 2), td.K_beta * beta + K_SFd * delta,
                        -(p.K_L0 + p.K_L * alpha)])
    tc = V2 * np.array([td.K_MR * beta + td.K_p * w[0],
                        p.K_M0 + p.K_M * alpha + td.K_q * w[1],
                        td.K_MY * beta + td.K_r * w[2] + K_MYd * delta])
    fc_a = V2 * np.array([-2 * p.K_D * alpha, 0.0, -p.K_L])
    fc_b = V2 * np.array([0.0, td.K_beta, 0.0])
    tc_a = V2 * np.array([0.0, p.K_M, 0.0])
    tc_b = V2 * np.array([td.K_MR, 0.0, td.K_MY])
    da_dv = np.array([-v3, 0.0, v1]) / vxz2
    db_dv = np.array([-v1 * v2, vxz2, -v3 * v2]) / (V2 * vxz)
    dV2_dv = 2.0 * np.asarray(v, dtype=float)
    F = R @ fc
    T = R @ tc
    F_v = (np.outer(dR_da @ fc + R @ fc_a, da_dv) + np.outer(dR_db @ fc + R @ fc_b, db_dv)
           + np.outer(R @ fc / V2, dV2_dv))
    T_v = (np.outer(dR_da @ tc + R @ tc_a, da_dv) + np.outer(dR_db @ tc + R @ tc_b, db_dv)
           + np.outer(R @ tc / V2, dV2_dv))
    T_w = R @ np.diag([td.K_p, td.K_q, td.K_r]) * V2
    F_d = R @ np.array([0.0, K_SFd * V2, 0.0])
    T_d = R @ np.array([0.0, 0.0, K_MYd * V2])
    return F, T, F_v, T_v, zero33, T_w, F_d, T_d


def _jacobian(model, s, u):
    p, td = model.vehicle, model.three_d
    q, w, v, r, pp, mb = s[_QUAT], s[_OMEGA], s[_VEL], s[_RP], s[_PP], s[_MB]
    ubar, delta = u[:3], u[4]
    g, m_bar = p.g, p.m_bar
    exact = model.form == 'exact'
    R, dR = _dR_dq(q)
    zeta = R[2]
    dzeta_dq = np.column_stack([d[2] for d in dR])
    K = model.mass_matrix(mb)
    M, C = K[:3, :3], K[:3, 3:]
    J = K[3:, 3:]
    Pv = M @ v + C @ w
    P = Pv + pp
    Pi = C.T @ v + J @ w + np.cross(r, pp)
    rd = pp / m_bar - v - np.cross(w, r)
    z = s[2]
    m0 = buoyancy.excess_mass(p, mb, z, model.displaced_mass)
    dm_dz = buoyancy.displaced_mass_slope(p, z, model.displaced_mass)
    rc = m_bar * r + p.m_h * np.asarray(td.hull_cg, dtype=float)
    Fh, Th, Fh_v, Th_v, Fh_w, Th_w, Fh_d, Th_d = _hydro_with_derivatives(model, v, w, delta)
    Q = P if exact else Pv
    Fbar = np.cross(P, w) + m0 * g * zeta + Fh - ubar
    Tbar = (np.cross(Pi, w) + np.cross(Q, v) + g * np.cross(rc, zeta) + Th
            - np.cross(r, ubar))
    if exact:
        Tbar -= np.cross(rd, pp)
    Kinv = np.linalg.inv(K)
    nudot = Kinv @ np.concatenate([Fbar, Tbar])

    S = _skew
    I3 = np.eye(3)
    # d(F_bar, T_bar) / d(state pieces) and / d(inputs), 6 rows each
    G = np.zeros((6, N_STATE_3D))
    Gu = np.zeros((6, N_INPUT_3D))
    # attitude (through zeta) and depth (through the displaced mass)
    G[:3, _QUAT] = m0 * g * dzeta_dq
    G[3:, _QUAT] = g * S(rc) @ dzeta_dq
    G[:3, 2] = -g * zeta * dm_dz
    # angular velocity
    G[:3, _OMEGA] = S(P) - S(w) @ C + Fh_w
    TO = S(Pi) - S(w) @ J - S(v) @ C + Th_w
    # velocity
    G[:3, _VEL] = -S(w) @ M + Fh_v
    TV = -S(w) @ C.T + S(Q) - S(v) @ M + Th_v
    # moving-mass position
    TR = S(w) @ S(pp) - g * m_bar * S(zeta) + S(ubar)
    # moving-mass momentum
    G[:3, _PP] = -S(w)
    TP = -S(w) @ S(r)
    if exact:
        TP = TP - S(v) + S(pp) / m_bar - S(rd)
        TO = TO + S(pp) @ S(r)
        TV = TV - S(pp)
        TR = TR - S(pp) @ S(w)
    G[3:, _OMEGA] = TO
    G[3:, _VEL] = TV
    G[3:, _RP] = TR
    G[3:, _PP] = TP
    # ballast: M grows with m_b (d P/d m_b = v) and so does m_0
    G[:3, _MB] = np.cross(v, w) + g * zeta
    Gu[:3, :3] = -I3
    Gu[3:, :3] = -S(r)
    Gu[:3, 4] = Fh_d
    Gu[3:, 4] = Th_d
    dK = np.zeros((6, 6))
    dK[:3, :3] = I3
    A_nu = Kinv @ G
    A_nu[:, _MB] -= Kinv @ dK @ nudot
    B_nu = Kinv @ Gu

    A = np.zeros((N_STATE_3D, N_STATE_3D))
    B = np.zeros((N_STATE_3D, N_INPUT_3D))
    # position: R v + c(z)
    A[_POS, _QUAT] = np.column_stack([d @ v for d in dR])
    A[_POS, _VEL] = R
    if callable(model.current):
        h = buoyancy.SLOPE_STEP
        A[_POS, 2] += (model.current_at(z + h) - model.current_at(z - h)) / (2 * h)
    # quaternion: q' = Omega_mat q / 2
    w1, w2, w3 = w
    A[_QUAT, _QUAT] = 0.5 * np.array([[0.0, -w1, -w2, -w3], [w1, 0.0, w3, -w2],
                                      [w2, -w3, 0.0, w1], [w3, w2, -w1, 0.0]])
    q0, q1, q2, q3 = q
    A[_QUAT, _OMEGA] = 0.5 * np.array([[-q1, -q2, -q3], [q0, -q3, q2], [q3, q0, -q1],
                                       [-q2, q1, q0]])
    # (v, Omega) rows: nudot = (v', Omega')
    A[_VEL] = A_nu[:3]
    A[_OMEGA] = A_nu[3:]
    B[_VEL] = B_nu[:3]
    B[_OMEGA] = B_nu[3:]
    # moving mass: r_p' = P_p / m_bar - v - Omega x r_p, P_p' = u_bar, m_b' = u4
    A[_RP, _PP] = I3 / m_bar
    A[_RP, _VEL] = -I3
    A[_RP, _OMEGA] = S(r)
    A[_RP, _RP] = -S(w)
    B[_PP, :3] = I3
    B[_MB, 3] = 1.0
    return A, B


# -- limits ------------------------------------------------------------------------------------
def apply_limits3d(vehicle, s):
    """Hold the moving mass and the ballast inside their physical range (hard stops).

    The stops are the e1 travel ``[rp1_min, rp1_max]``, the roll-mass rotation
    ``|gamma| <= roll_mass.angle_max`` (``gamma = atan2(r_p2, r_p3)``), for a vehicle with
    ``translate_e3`` the radius ``hypot(r_p2, r_p3)`` in ``[rp3_min, rp3_max]``, and the ballast
    range ``[mb_min, mb_max]``. At a stop the mass keeps no velocity into the stop relative to
    the body (its momentum is reset from (14)). Where there is no stop to model (the e3 offset
    of a mass that only rotates, the e2 position of one that neither rotates nor moves along
    e3) the mass servo holds the mass, not this function.

    Returns
    -------
    s : numpy.ndarray, shape (20,)
        The state inside the limits (a copy).
    hit : tuple of str
        Names of the stops met (``'rp1'``, ``'roll'``, ``'radius'``, ``'mb'``).
    """
    s = as_state3d(s).copy()
    lim, td = vehicle.actuators, vehicle.require_3d()
    m_bar = vehicle.m_bar
    r = s[_RP].copy()
    w, v = s[_OMEGA], s[_VEL]
    rel = s[_PP] / m_bar - v - np.cross(w, r)         # dr_p/dt in the body
    hit = []
    if _at_stop(r[0], rel[0], lim.rp1_min, lim.rp1_max):
        r[0] = min(max(r[0], lim.rp1_min), lim.rp1_max)
        rel[0] = 0.0
        hit.append('rp1')
    rho = math.hypot(r[1], r[2])
    gamma = math.atan2(r[1], r[2])
    radial = np.array([0.0, math.sin(gamma), math.cos(gamma)])
    tangent = np.array([0.0, math.cos(gamma), -math.sin(gamma)])   # direction of +gamma
    if td.roll_mass is not None and rho > 0.0:
        gmax = td.roll_mass.angle_max
        if _at_stop(gamma, rel @ tangent / rho, -gmax, gmax):
            gamma = min(max(gamma, -gmax), gmax)
            rel = rel - (rel @ tangent) * tangent
            hit.append('roll')
    if td.translate_e3 and _at_stop(rho, rel @ radial, lim.rp3_min, lim.rp3_max):
        rho = min(max(rho, lim.rp3_min), lim.rp3_max)
        rel = rel - (rel @ radial) * radial
        hit.append('radius')
    if 'roll' in hit or 'radius' in hit:
        r[1], r[2] = rho * math.sin(gamma), rho * math.cos(gamma)
    if hit:
        s[_RP] = r
        s[_PP] = m_bar * (v + np.cross(w, r) + rel)
    if not lim.mb_min <= s[_MB] <= lim.mb_max:
        s[_MB] = min(max(s[_MB], lim.mb_min), lim.mb_max)
        hit.append('mb')
    return s, tuple(hit)


def _at_stop(x, rate, lo, hi):
    return not lo <= x <= hi or (x <= lo and rate < 0.0) or (x >= hi and rate > 0.0)


def saturate3d(vehicle, s, u) -> np.ndarray:
    """Clip a 3-D input to the actuator limits: ``|u1| <= u1_max``, ``|u2|, |u3| <= u3_max``
    (the transverse drive), the pump rate as :func:`~glider_dynamics.control.saturate`, and
    ``|delta| <= rudder.angle_max`` (0 without a rudder)."""
    lim, td = vehicle.actuators, vehicle.require_3d()
    u = as_input3d(u).copy()
    u[0] = min(max(u[0], -lim.u1_max), lim.u1_max)
    u[1] = min(max(u[1], -lim.u3_max), lim.u3_max)
    u[2] = min(max(u[2], -lim.u3_max), lim.u3_max)
    u[3] = min(max(u[3], -lim.u4_max), lim.u4_max)
    mb = as_state3d(s)[_MB]
    if (mb >= lim.mb_max and u[3] > 0.0) or (mb <= lim.mb_min and u[3] < 0.0):
        u[3] = 0.0
    dmax = td.rudder.angle_max if td.rudder is not None else 0.0
    u[4] = min(max(u[4], -dmax), dmax)
    return u


def rate_limit(previous: float, command: float, rate_max: float, dt: float) -> float:
    """Move a setting from ``previous`` toward ``command`` by at most ``rate_max dt``."""
    step = rate_max * dt
    return previous + min(max(command - previous, -step), step)
