"""ROS-free simulator cores with water: the sea surface, GPS at the surface, a current
field, and the 3-D plant.

- :class:`GpsReceiver`: fixes only while the centre of buoyancy is within ``max_depth`` of
  the surface, from ``ttff`` seconds after it got there (time to first fix), at the fix
  rate, with Gaussian noise; none underwater.
- :class:`SurfaceSimulatorCore`: the planar :class:`~glider_sim.core.SimulatorCore` on the
  planar model with a sea surface and a current profile
  (:class:`~glider_dynamics.surface.SurfaceGliderModel`).
- :class:`SimulatorCore3D`: the 3-D model of section II
  (:class:`~glider_dynamics.model3d.GliderModel3D`) behind the same interface: the command
  ``(u1, u3, u4)`` of the planar controller plus the turning settings (roll-mass angle,
  rudder), the planar sensors and heading and roll, fixes of (north, east).

The 3-D plant's moving mass: along e1 it is driven by the force ``u1`` (the planar
controller's input); across (e2, e3) the vehicle's position servo
(:class:`~glider_dynamics.model3d.MassServo`) holds it at ``(rp3 sin g, rp3 cos g)`` for
the roll-mass angle g (0 without a roll mass) and the nominal offset ``rp3``: the planar
``u3`` moves nothing in 3-D. With a mass hold (:meth:`SimulatorCore3D.set_mass_hold`, the
command's HOLD: the floating glider) the servo drives e1 too, to the held ``rp1``, and
``u1`` is ignored. The settings move toward their commands at the vehicle's rate
limits (``roll_mass.rate_max``, ``rudder.rate_max``) within their angle limits.

Its planar state (:attr:`SimulatorCore3D.state`, what ``truth/state`` carries) is the
vertical-plane view of the glide: ``x`` the distance travelled through the water along the
heading (what the planar observer dead-reckons), z, the pitch, ``Omega2``, ``v1``, ``v3``,
``rp1``, the e3 offset ``rp3``, ``pp1``, ``pp3``, ``mb``. The map position is in
:attr:`SimulatorCore3D.state3d` (:meth:`pose`).
"""

import math
from typing import Optional, Tuple

import numpy as np

from glider_dynamics.model3d import (
    IX3, GliderModel3D, MassServo, apply_limits3d, as_state3d, attitude, rate_limit,
    roll_pitch_heading)
from glider_dynamics.surface import HullSurface, SurfaceGliderModel
from glider_sim.core import (
    IX, MAX_SPEED, NS, SENSOR_FIELDS, PlantDivergedError, SimConfigError, SimulatorCore,
    StepReport, period_in_steps)
from glider_ros.validation import hold_in_travel
from glider_sim.water import CurrentField

#: Measured quantities of each sensor of the 3-D simulator, in publication order.
SENSOR_FIELDS_3D = dict(SENSOR_FIELDS, heading=('heading',), roll=('roll',))


class GpsReceiver:
    """GPS fixes at the surface: ``poll(k, t_ns, depth)`` is True when a fix is due.

    Parameters
    ----------
    period : int
        Fix period in steps (0: off).
    max_depth : float
        Deepest centre-of-buoyancy depth with a fix [m] (the antenna out of the water).
    ttff_ns : int
        Time to first fix after reaching ``max_depth`` [ns]; a dive resets it.
    """

    def __init__(self, period: int, max_depth: float, ttff_ns: int):
        self.period, self.max_depth, self.ttff_ns = int(period), float(max_depth), int(ttff_ns)
        self.surfaced_at: Optional[int] = None

    def poll(self, k: int, t_ns: int, depth: float) -> bool:
        """True if a fix is due at step ``k`` (time ``t_ns``, depth ``depth`` [m])."""
        if depth > self.max_depth:
            self.surfaced_at = None
            return False
        if self.surfaced_at is None:
            self.surfaced_at = t_ns
        return bool(self.period) and k % self.period == 0 \
            and t_ns - self.surfaced_at >= self.ttff_ns


class SurfaceSimulatorCore(SimulatorCore):
    """The planar simulator core with a sea surface, a current field and GPS that needs a
    time to first fix. Extra parameters: ``surface`` (:class:`HullSurface` or None),
    ``field`` (:class:`~glider_sim.water.CurrentField`: its north component is the
    horizontal current), ``vertical_current`` [m/s], ``ttff`` [s]."""

    def __init__(self, vehicle, s0, step=0.1, substep=0.02, sensors=(), seed=0,
                 current=(0.0, 0.0), actuator_bias=(0.0, 0.0, 0.0),
                 actuator_noise=(0.0, 0.0, 0.0), position_fix=(0.0, 1.0, 0.5),
                 surface: Optional[HullSurface] = None, field: Optional[CurrentField] = None,
                 ttff: float = 0.0):
        super().__init__(vehicle, s0, step, substep, sensors, seed, current, actuator_bias,
                         actuator_noise, position_fix)
        field = field if field is not None else CurrentField.uniform(current[0], 0.0)
        w = float(current[1])
        self.field = field
        if field.constant:
            flow = (field.north[0], w)
        else:
            def flow(z, t):
                return field.at(z, t)[0], w
        self.model = SurfaceGliderModel(vehicle, surface, flow)
        self.surface = surface
        self.gps = GpsReceiver(self._fix[0], self._fix[2], int(round(ttff * NS)))

    def advance(self):
        self.model.time = self.t
        return super().advance()

    def position_fix(self):
        """A GPS fix ``(x [m], variance [m^2])`` when one is due at the surface, else None."""
        _, std, _, rng = self._fix
        if not self.gps.poll(self.k, self.t_ns, self.state[1]):
            return None
        return self.state[0] + rng.normal() * std, std * std


class SimulatorCore3D:
    """The simulated glider in 3-D (module docstring); the interface of
    :class:`~glider_sim.core.SimulatorCore`.

    Parameters
    ----------
    vehicle : Vehicle
        The true vehicle, with a ``three_d`` section.
    s0 : array_like, shape (20,)
        Initial 3-D state.
    step, substep : float
        Lockstep period and largest RK4 step [s].
    sensors : sequence of SensorConfig
        Of :data:`SENSOR_FIELDS_3D`.
    seed : int
    field : CurrentField
        The horizontal current.
    actuator_bias, actuator_noise : tuple of float
        On the applied ``(u1, u3, u4)`` [N, N, kg/s], as the planar core.
    position_fix : tuple of float
        ``(rate [Hz], noise std [m], max_depth [m])`` of the GPS.
    ttff : float
        Time to first fix [s].
    surface : HullSurface, optional
    x0 : float
        Initial along-track distance of the planar view [m].
    form : str
        ``'exact'`` or ``'paper'`` (:class:`~glider_dynamics.model3d.GliderModel3D`).
    """

    def __init__(self, vehicle, s0, step=0.1, substep=0.02, sensors=(), seed=0,
                 field: Optional[CurrentField] = None, actuator_bias=(0.0, 0.0, 0.0),
                 actuator_noise=(0.0, 0.0, 0.0), position_fix=(0.0, 1.0, 0.5),
                 ttff: float = 0.0, surface: Optional[HullSurface] = None, x0: float = 0.0,
                 form: str = 'exact'):
        if not (math.isfinite(step) and step > 0.0):
            raise SimConfigError(f'step must be > 0 s (got {step})')
        if not (math.isfinite(substep) and substep > 0.0):
            raise SimConfigError(f'substep must be > 0 s (got {substep})')
        for name, values in (('actuator_bias', actuator_bias),
                             ('actuator_noise', actuator_noise)):
            if not all(math.isfinite(v) for v in values):
                raise SimConfigError(f'{name} must be finite (got {list(values)})')
        if min(actuator_noise) < 0.0:
            raise SimConfigError('actuator_noise must be >= 0')
        if vehicle.three_d is None:
            raise SimConfigError(f'vehicle {vehicle.name} has no three_d section: it cannot '
                                 'fly the 3-D model')
        self.vehicle = vehicle
        self.three_d = td = vehicle.three_d
        self.field = field if field is not None else CurrentField.uniform()
        self.surface = surface
        self._time = 0.0
        if self.field.constant:
            current = (self.field.north[0], self.field.east[0], 0.0)
        else:
            fld = self.field

            def current(z):
                n, e = fld.at(z, self._time)
                return (n, e, 0.0)
        law = surface.law(vehicle) if surface is not None else None
        hull = surface.hydrostatics(vehicle) if surface is not None and surface.waterplane \
            else None
        self.model = GliderModel3D(vehicle, current=current, displaced_mass=law, form=form,
                                   hydrostatics=hull)
        self.step_ns = int(round(step * NS))
        self.n_sub = max(1, math.ceil(step / substep - 1e-9))
        self.state3d = as_state3d(s0).copy()
        if not np.all(np.isfinite(self.state3d)):
            raise SimConfigError('initial state must be finite')
        self.k = 0
        self.command = np.zeros(3)
        self.hold = None                         # the held rp1 [m], or None (u1 drives e1)
        self.turn = np.zeros(2)                  # commanded (roll_angle, rudder) [rad]
        rp = self.state3d[13:16]
        self.roll_setting = math.atan2(rp[1], rp[2]) if td.roll_mass is not None else 0.0
        self.rudder = 0.0
        self._rho = vehicle.actuators.rp3_nominal
        self._pack = (None, None, None)
        self.bias = np.asarray(actuator_bias, dtype=float)
        self.noise = np.asarray(actuator_noise, dtype=float)
        self._noisy = bool(np.any(self.noise > 0.0))
        seeds = np.random.SeedSequence(seed).spawn(len(SENSOR_FIELDS_3D) + 2)
        self._actuator_rng = np.random.default_rng(seeds[0])
        rate, std, depth = (float(v) for v in position_fix)
        if not (math.isfinite(std) and std > 0.0 and math.isfinite(depth)):
            raise SimConfigError('position_fix: noise must be > 0 and max_depth finite')
        self._fix = (std, np.random.default_rng(seeds[-1]))
        self.gps = GpsReceiver(period_in_steps(rate, self.step_ns, 'position_fix'), depth,
                               int(round(ttff * NS)))
        self.sensors = {}
        for cfg in sensors:
            if cfg.name not in SENSOR_FIELDS_3D:
                raise SimConfigError(f'unknown sensor {cfg.name!r}')
            noise = np.asarray(cfg.noise, dtype=float)
            if noise.shape != (len(SENSOR_FIELDS_3D[cfg.name]),) or not np.all(noise >= 0.0) \
                    or not np.all(np.isfinite(noise)):
                raise SimConfigError(
                    f'{cfg.name}: noise needs {len(SENSOR_FIELDS_3D[cfg.name])} values >= 0')
            period = period_in_steps(cfg.rate, self.step_ns, cfg.name)
            index = list(SENSOR_FIELDS_3D).index(cfg.name) + 1
            self.sensors[cfg.name] = (period, noise, np.random.default_rng(seeds[index]))
        self._variances = {name: noise ** 2 for name, (_, noise, _) in self.sensors.items()}
        self.saturation_counts = {name: 0 for name in ('u1', 'u3', 'u4', 'rp1', 'rp3', 'mb',
                                                       'roll', 'rudder')}
        self._along = float(x0)
        self._planar = self._reduce()

    # -- time ---------------------------------------------------------------------------------
    @property
    def t_ns(self) -> int:
        """Current time [ns]."""
        return self.k * self.step_ns

    @property
    def t(self) -> float:
        """Current time [s]."""
        return self.t_ns / NS

    # -- commands -----------------------------------------------------------------------------
    def set_command(self, u):
        """Hold ``(u1, u3, u4)`` [N, N, kg/s] from now on (ValueError if not 3 finite)."""
        u = np.asarray(u, dtype=float)
        if u.shape != (3,) or not np.isfinite(u).all():
            raise ValueError(f'a command must be three finite numbers (got {u.tolist()})')
        self.command = u.copy()

    def set_mass_hold(self, hold):
        """From now on hold the moving mass at ``hold = (rp1, rp3)`` [m]: the vehicle's
        servo (:class:`~glider_dynamics.model3d.MassServo`) then drives e1 too, to ``rp1``
        (the command's ``u1`` is ignored), while e2, e3 stay held at the roll-mass setting
        as always (``rp3`` is the planar plant's: the 3-D mass sits at the nominal offset).
        ``None`` (the default): e1 driven by ``u1``. An ``rp1`` beyond the travel is held at
        its end (:func:`~glider_ros.validation.hold_in_travel`). ValueError if not None or two
        finite numbers (the hold is unchanged)."""
        if hold is None:
            self.hold = None
            return
        self.hold = hold_in_travel(self.vehicle, hold)[0]

    def set_turn(self, roll_angle: float, rudder: float):
        """Command the turning settings [rad] (clipped to the vehicle's angle limits; an
        actuator the vehicle lacks stays at 0). ValueError if not finite."""
        if not (math.isfinite(roll_angle) and math.isfinite(rudder)):
            raise ValueError(f'turn settings must be finite (got {roll_angle}, {rudder})')
        self.turn = np.array([float(roll_angle), float(rudder)])

    def _targets(self):
        """The commanded (roll_angle, rudder) within the angle limits, as Python floats (a
        numpy scalar among the kernel's inputs makes all its arithmetic numpy's, several
        times slower)."""
        td = self.three_d
        turn_roll, turn_rudder = self.turn.tolist()
        roll = 0.0
        if td.roll_mass is not None:
            gmax = td.roll_mass.angle_max
            roll = min(max(turn_roll, -gmax), gmax)
        rudder = 0.0
        if td.rudder is not None:
            dmax = td.rudder.angle_max
            rudder = min(max(turn_rudder, -dmax), dmax)
        return roll, rudder

    # -- integration --------------------------------------------------------------------------
    def advance(self) -> StepReport:
        """Integrate one step with the held commands; returns a :class:`StepReport`."""
        lim, td = self.vehicle.actuators, self.three_d
        cmd = self.command
        hit = []
        applied = cmd.copy()
        for i, (name, bound) in enumerate((('u1', lim.u1_max), ('u3', lim.u3_max),
                                           ('u4', lim.u4_max))):
            if abs(applied[i]) > bound:
                applied[i] = math.copysign(bound, applied[i])
                hit.append(name)
        if self._noisy:
            applied = applied + self.bias + self._actuator_rng.normal(0.0, 1.0, 3) * self.noise
        else:
            applied = applied + self.bias
        roll_cmd, rudder_cmd = self._targets()
        if roll_cmd != self.turn[0] and td.roll_mass is not None:
            hit.append('roll')
        if rudder_cmd != self.turn[1] and td.rudder is not None:
            hit.append('rudder')
        h = self.step_ns / NS / self.n_sub
        self._time = self.t
        state = self.state3d.tolist()
        a1, a4 = float(applied[0]), float(applied[2])
        servo = self.vehicle.three_d
        vehicle = self.vehicle
        rho = self._rho
        step = self.model.step_list
        along = self._along
        u_h = self._forward_speed(state)
        check_roll = td.roll_mass is not None or td.translate_e3
        surface, m_bar = self.surface, vehicle.m_bar
        hold = self.hold
        try:
            for _ in range(self.n_sub):
                if td.roll_mass is not None:
                    self.roll_setting = rate_limit(self.roll_setting, roll_cmd,
                                                   td.roll_mass.rate_max, h)
                if td.rudder is not None:
                    self.rudder = rate_limit(self.rudder, rudder_cmd, td.rudder.rate_max, h)
                g = self.roll_setting
                if g != self._pack[0] or hold != self._pack[1]:
                    e1 = hold if hold is not None else 0.0
                    self._pack = (g, hold, MassServo(
                        (e1, rho * math.sin(g), rho * math.cos(g)), servo.servo_omega,
                        servo.servo_zeta, (hold is not None, True, True)).packed())
                pack = self._pack[2]
                mb = state[19]
                u4 = a4
                if (mb >= lim.mb_max and a4 > 0.0) or (mb <= lim.mb_min and a4 < 0.0):
                    u4 = 0.0
                    if 'mb' not in hit:
                        hit.append('mb')
                new = step(state, (a1, 0.0, 0.0, u4, self.rudder), h, 1, pack)
                stops = ()
                if not (lim.rp1_min < new[13] < lim.rp1_max
                        and lim.mb_min < new[19] < lim.mb_max) or check_roll:
                    arr, stops = apply_limits3d(vehicle, new)
                    new = arr.tolist() if stops else new
                if surface is not None:
                    decay = surface.damping_rate(new[2])
                    if decay > 0.0:
                        new = _damp(new, math.exp(-decay * h), m_bar)
                state = new
                for name in stops:
                    name = 'rp3' if name == 'radius' else name
                    if name not in hit:
                        hit.append(name)
                u_new = self._forward_speed(state)
                along += 0.5 * (u_h + u_new) * h
                u_h = u_new
        except (ValueError, OverflowError, ZeroDivisionError) as exc:
            raise PlantDivergedError(
                f'the simulated glider left the model at t = {self.t:.2f} s ({exc})') from exc
        state = np.array(state)
        speed = float(np.linalg.norm(state[10:13]))
        if not (np.isfinite(state).all() and speed < MAX_SPEED):
            raise PlantDivergedError(
                f'the simulated glider left the model at t = {self.t + h * self.n_sub:.2f} s '
                f'(speed {speed:.3g} m/s, state finite: {bool(np.all(np.isfinite(state)))})')
        self.state3d = state
        self._along = along
        self._planar = self._reduce()
        self.k += 1
        for name in hit:
            self.saturation_counts[name] += 1
        return StepReport(cmd.copy(), applied, tuple(hit))

    @staticmethod
    def _forward_speed(s):
        """Horizontal speed through the water along the heading [m/s] of a state list."""
        q0, q1, q2, q3 = s[3:7]
        n = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
        v1, v2, v3 = s[10:13]
        vn = ((q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * v1 + 2 * (q1 * q2 - q0 * q3) * v2
              + 2 * (q1 * q3 + q0 * q2) * v3) / n
        ve = (2 * (q1 * q2 + q0 * q3) * v1 + (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * v2
              + 2 * (q2 * q3 - q0 * q1) * v3) / n
        # heading of the body x axis: R[1,0], R[0,0]
        hn = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
        he = 2 * (q1 * q2 + q0 * q3)
        norm = math.hypot(hn, he)
        return (vn * hn + ve * he) / norm if norm > 0.0 else 0.0

    def _reduce(self):
        s = self.state3d
        _, pitch, _ = roll_pitch_heading(s)
        i = IX3
        return np.array([self._along, s[i['z']], pitch, s[i['omega2']], s[i['v1']],
                         s[i['v3']], s[i['rp1']], s[i['rp3']], s[i['pp1']], s[i['pp3']],
                         s[i['mb']]])

    # -- outputs ------------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """The planar view of the state (11 entries; module docstring)."""
        return self._planar.copy()

    def pose(self) -> Tuple[np.ndarray, np.ndarray]:
        """Position (north, east, down) [m] and the unit quaternion (w, x, y, z) of the body
        (base_link_frd) in map_ned."""
        return self.state3d[0:3].copy(), attitude(self.state3d)

    def euler(self) -> Tuple[float, float, float]:
        """True roll, pitch and heading [rad]."""
        return roll_pitch_heading(self.state3d)

    def current_at(self, z: float) -> Tuple[float, float]:
        """The true current (north, east) [m/s] at depth ``z`` now."""
        return self.field.at(z, self.t)

    def sensors_due(self):
        """Names of the sensors that sample at the current step, in a fixed order."""
        return [name for name, (period, _, _) in self.sensors.items()
                if period and self.k % period == 0]

    def measure(self, name):
        """A noisy sample ``(values, variances)`` of sensor ``name`` (heading in [0, 2 pi))."""
        _, noise, rng = self.sensors[name]
        if name == 'heading':
            truth = np.array([roll_pitch_heading(self.state3d)[2]])
        elif name == 'roll':
            truth = np.array([roll_pitch_heading(self.state3d)[0]])
        else:
            truth = np.array([self._planar[IX[f]] for f in SENSOR_FIELDS[name]])
        values = truth + rng.normal(0.0, 1.0, truth.shape) * noise
        if name == 'heading':
            values = np.mod(values, 2.0 * math.pi)
        return values, self._variances[name].copy()

    def sample(self, name):
        """:meth:`measure` as lists of floats (the same numbers)."""
        values, variances = self.measure(name)
        return values.tolist(), variances.tolist()

    def position_fix(self):
        """A GPS fix ``(x, y [m], variance [m^2])`` when one is due at the surface, else
        None."""
        std, rng = self._fix
        if not self.gps.poll(self.k, self.t_ns, self.state3d[2]):
            return None
        return (self.state3d[0] + rng.normal() * std, self.state3d[1] + rng.normal() * std,
                std * std)


def _damp(s, factor, m_bar):
    """The surface damping over a substep (operator splitting): the body velocity and rates
    scaled by ``factor``, the moving mass's velocity relative to the body kept."""
    w1, w2, w3, v1, v2, v3 = (c * factor for c in s[7:13])
    r1, r2, r3 = s[13:16]
    dw1, dw2, dw3 = w1 - s[7], w2 - s[8], w3 - s[9]
    dp1 = m_bar * ((v1 - s[10]) + (dw2 * r3 - dw3 * r2))
    dp2 = m_bar * ((v2 - s[11]) + (dw3 * r1 - dw1 * r3))
    dp3 = m_bar * ((v3 - s[12]) + (dw1 * r2 - dw2 * r1))
    return (s[:7] + [w1, w2, w3, v1, v2, v3] + list(s[13:16])
            + [s[16] + dp1, s[17] + dp2, s[18] + dp3, s[19]])
