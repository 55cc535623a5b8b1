"""Heading control of the 3-D glider, ROS-free: rudder or roll mass, with the crab angle
against the estimated depth-averaged current.

**Law.** ``a = -(K_psi (psi - psi_cmd) + K_r r)``, saturated to ``max_angle``, where ``psi``
is the filtered heading, ``r`` its rate (the observer's navigation estimate) and ``a`` the
rudder angle or the roll-mass angle, whichever the vehicle file gives (rudder first).

**Gains** (:func:`design_heading_gains`): on the 3-D model's linearization about the
straight glide of the initial glide path with the moving mass locked
(:func:`~glider_dynamics.spiral.locked_linearization`, the lateral states roll,
``Omega1``, ``Omega3``, ``v2`` and the heading), discretized for the control period (zero-
order hold), ``(K_psi, K_r)`` minimise the discrete LQ cost ``sum q_psi psi^2 + q_r r^2 +
q_a a^2`` of the output feedback (Levine and Athans' optimal output feedback: the expected
cost from the initial spread ``X0``, the trace of the closed-loop Lyapunov solution), by
Nelder-Mead from the gain that gives a ``tau0`` time constant on the turn-rate gain.

**Glides it cannot steer.** The gains are designed for the dive of the initial glide path
and for the climb at the mirrored angle; a glide whose linearization shows that the
actuator hardly turns the vehicle in steady flight (``|turn rate per rad| < min_turn_gain``,
or no stabilising gain) gets no gains, and the controller holds the setting at zero there
(the shipped Slocum's rudder turns it about 0.04 rad/s per rad in the 26 deg dive and
climb alike, as real Slocum logs show: docs/vehicles.md). It also holds zero in transitions
and while floating (the controller's mode).

**Crab.** With a current estimate ``c`` and the course over the ground ``chi`` that the
mission asks for, the commanded heading is ``psi_cmd = chi - asin(c_perp / u)``, with
``c_perp`` the current across the track (positive to starboard) and ``u`` the horizontal
speed through the water of the glide path (``v_d cos(xi_d)``): the water-relative velocity
then cancels the cross current. ``|crab| <= max_crab``: beyond it the glider cannot hold the
track (counted, ``track_lost``); and when the speed made good along the track
``u cos(crab) + c_along`` is not positive it *cannot make way* (counted).
"""

import dataclasses
import math
from typing import Optional, Tuple

import numpy as np
import scipy.linalg

from glider_dynamics.linearization import c2d
from glider_dynamics.model3d import GliderModel3D
from glider_dynamics.spiral import locked_linearization, straight_glide3d

#: Lateral states of the locked linearization (its indices) and the heading.
LATERAL = (0, 2, 4, 6, 8)                  # roll, omega1, omega3, v2, heading
COLUMN = {'roll': 1, 'rudder': 2}          # setting columns of locked_linearization


class HeadingDesignError(ValueError):
    """The heading controller cannot be designed (no turning actuator, unstable result)."""


def actuator_of(vehicle) -> Optional[str]:
    """``'rudder'``, ``'roll'`` or None: the vehicle file's turning actuator."""
    td = vehicle.three_d
    if td is None:
        return None
    if td.rudder is not None:
        return 'rudder'
    if td.roll_mass is not None:
        return 'roll'
    return None


def lateral_model(vehicle, rp1: float, mb: float, actuator: str):
    """``(A, B, C)`` of the lateral dynamics about the straight glide with the mass at
    ``rp1`` [m] and ballast ``mb`` [kg]: states (roll, Omega1, Omega3, v2, heading), the
    input the actuator's setting [rad], outputs (heading, heading rate)."""
    model = GliderModel3D(vehicle)
    glide = straight_glide3d(model, rp1, mb)
    A, B = locked_linearization(model, glide, heading=True)
    idx = np.array(LATERAL)
    Al = A[np.ix_(idx, idx)]
    Bl = B[idx, COLUMN[actuator]].reshape(-1, 1)
    C = np.vstack([np.eye(5)[4], Al[4]])
    return Al, Bl, C


def turn_gain(A, B) -> float:
    """Steady turn rate [rad/s] per rad of the setting of a lateral model."""
    x = -np.linalg.solve(A[:4, :4], B[:4, 0])
    return float(A[4, :4] @ x)


def design_heading_gains(vehicle, rp1: float, mb: float, period: float, actuator: str,
                         q_heading: float = 1.0 / math.radians(5.0) ** 2,
                         q_rate: float = 0.0, q_input: float = 1.0 / math.radians(10.0) ** 2,
                         tau0: float = 30.0, min_turn_gain: float = 0.02):
    """``(K_psi, K_r, eigenvalues)``: the optimal output-feedback gains (module docstring)
    and the closed loop's continuous-time eigenvalues [1/s] (``log(z) / period``).

    Raises
    ------
    HeadingDesignError
        When the actuator does not turn the vehicle or no stabilising gain is found.
    """
    A, B, C = lateral_model(vehicle, rp1, mb, actuator)
    F, G = c2d(A, B, period)
    k = turn_gain(A, B)
    if not abs(k) > min_turn_gain:
        raise HeadingDesignError(f'the {actuator} hardly turns {vehicle.name} on this glide '
                                 f'({k:.3g} rad/s per rad)')
    Qy = np.diag([q_heading, q_rate])
    X0 = np.diag([0.01, 1e-4, 1e-4, 1e-4, 0.1])

    def closed(K):
        return F - G @ (np.asarray(K).reshape(1, 2) @ C)

    def cost(K):
        Fc = closed(K)
        if max(abs(np.linalg.eigvals(Fc))) >= 0.9999:
            return 1e12
        Kc = np.asarray(K).reshape(1, 2) @ C
        Q = C.T @ Qy @ C + q_input * Kc.T @ Kc + 1e-9 * np.eye(5)
        P = scipy.linalg.solve_discrete_lyapunov(Fc.T, Q)
        return float(np.trace(P @ X0))

    start = np.array([1.0 / (k * tau0), 0.0])
    from scipy.optimize import minimize     # here: a 2-D controller never needs it
    best = minimize(cost, start, method='Nelder-Mead',
                    options={'xatol': 1e-6, 'fatol': 1e-9, 'maxiter': 2000})
    K = best.x
    if cost(K) >= 1e12:
        raise HeadingDesignError(f'no stabilising heading gain for {vehicle.name}')
    z = np.linalg.eigvals(closed(K))
    return float(K[0]), float(K[1]), np.log(z.astype(complex)) / period


@dataclasses.dataclass
class TurnCommand:
    """One heading-control output: the settings and what was asked."""

    roll_angle: float
    rudder: float
    heading_cmd: float
    crab: float


class HeadingController:
    """Heading hold with crab-angle correction (module docstring).

    Parameters
    ----------
    actuator : str
        ``'rudder'`` or ``'roll'``.
    gains : mapping
        ``{'dive': (K_psi, K_r), 'climb': (K_psi, K_r) or None}`` [rad/rad, rad/(rad/s)]
        (None: hold zero on that glide).
    max_angle : float
        Largest setting it commands [rad].
    speed : float
        Horizontal speed through the water for the crab angle [m/s].
    crab : bool
        Correct for the current (False: steer the course itself).
    max_crab : float
        Largest crab angle [rad].
    """

    def __init__(self, actuator: str, gains, max_angle: float,
                 speed: float, crab: bool = True, max_crab: float = math.radians(60.0)):
        if actuator not in COLUMN:
            raise ValueError(f"actuator must be 'rudder' or 'roll' (got {actuator!r})")
        self.actuator = actuator
        self.gains = {k: (None if g is None else (float(g[0]), float(g[1])))
                      for k, g in dict(gains).items()}
        self.glide = 'dive'
        self.active = True
        self.max_angle, self.speed = float(max_angle), float(speed)
        self.crab_enabled, self.max_crab = bool(crab), float(max_crab)
        self.course: Optional[float] = None
        self.current = np.zeros(2)
        self.current_valid = False
        self.track_lost = 0
        self.no_way = 0
        self.last: Optional[TurnCommand] = None

    def set_glide(self, xi: float, speed: float):
        """The glide flown: its angle [rad] picks the gains, and ``speed cos(xi)`` is the
        speed through the water of the crab angle."""
        self.glide = 'dive' if xi < 0.0 else 'climb'
        self.speed = float(speed) * math.cos(xi)

    @property
    def K(self):
        """The gains ``(K_psi, K_r)`` of the current glide, or None."""
        return self.gains.get(self.glide)

    def set_course(self, course: Optional[float]):
        """The course over the ground [rad] to make good; None: no heading control."""
        if course is not None and not math.isfinite(course):
            raise ValueError(f'course must be finite (got {course})')
        self.course = None if course is None else math.remainder(float(course), 2 * math.pi)

    def set_current(self, current, valid: bool = True):
        """The depth-averaged current estimate (north, east) [m/s]."""
        c = np.asarray(current, dtype=float)
        if c.shape != (2,) or not np.isfinite(c).all():
            raise ValueError(f'current must be 2 finite numbers (got {c.tolist()})')
        self.current, self.current_valid = c, bool(valid)

    def crab(self, course: float) -> Tuple[float, float, bool]:
        """``(crab [rad], speed made good along the course [m/s], track held)``."""
        if not (self.crab_enabled and self.current_valid):
            return 0.0, self.speed, True
        cn, ce = self.current
        across = -cn * math.sin(course) + ce * math.cos(course)
        along = cn * math.cos(course) + ce * math.sin(course)
        u = max(self.speed, 1e-3)
        ratio = across / u
        held = abs(ratio) <= math.sin(self.max_crab)
        angle = -math.asin(max(-math.sin(self.max_crab), min(math.sin(self.max_crab), ratio)))
        return angle, u * math.cos(angle) + along, held

    def command(self, heading: float, heading_rate: float) -> TurnCommand:
        """The settings for the filtered heading [rad] and its rate [rad/s]."""
        crab = 0.0
        if self.course is not None:
            crab, made_good, held = self.crab(self.course)
        K = self.K
        if self.course is None or K is None or not self.active \
                or not (math.isfinite(heading) and math.isfinite(heading_rate)):
            target = math.nan if self.course is None else \
                math.remainder(self.course + crab, 2 * math.pi)
            out = TurnCommand(0.0, 0.0, target, crab)
            self.last = out
            return out
        if not held:
            self.track_lost += 1
        if made_good <= 0.0:
            self.no_way += 1
        target = math.remainder(self.course + crab, 2 * math.pi)
        e = math.remainder(heading - target, 2 * math.pi)
        a = -(K[0] * e + K[1] * heading_rate)
        a = min(max(a, -self.max_angle), self.max_angle)
        out = TurnCommand(a if self.actuator == 'roll' else 0.0,
                          a if self.actuator == 'rudder' else 0.0, target, crab)
        self.last = out
        return out
