"""The simulator's configuration: its parameters, their defaults and checks, and the one
construction path of :class:`~glider_sim.core.SimulatorCore` (no rclpy).

``SimulatorConfig.from_parameters(mapping)`` reads the flat parameters of the ``simulator``
node (``sensors.pitch.rate``, ``initial.glide_angle``, ...; :data:`SCHEMA`), loads the
vehicle file, scales the true vehicle by ``mismatch.*`` and solves the initial glide;
``build()`` returns the core. The node, the fast-time runner, the tests and the benchmarks
all build the simulator this way.
"""

import dataclasses
import math
from typing import Any, Mapping, Optional, Tuple

import numpy as np

from glider_dynamics import GliderError, Vehicle, steady_glide
from glider_dynamics.model3d import embed_planar
from glider_dynamics.surface import HullSurface, floating_state
from glider_ros.config import (
    Param, ParameterReader, finite, load_vehicle_parameter, nan_to_none, non_negative,
    number_list, one_of, period, positive, stamp_period, stamp_time, time_span)
from glider_ros.config import std as std_dev
from glider_ros.validation import VALIDATION_SCHEMA, InputLimits
from glider_ros.watch import WATCH_SCHEMA
from glider_sim.core import NS, SensorConfig, SimConfigError, SimulatorCore, period_in_steps
from glider_sim.core3d import SimulatorCore3D, SurfaceSimulatorCore
from glider_sim.lockstep import MISSION_ANSWERS
from glider_sim.water import CurrentField, CurrentFieldError

#: Default rate [Hz] and noise standard deviations [SI] of each sensor.
DEFAULT_SENSORS = {
    'pitch': (10.0, [math.radians(0.1)]),
    'moving_mass': (10.0, [5e-4, 5e-4]),
    'ballast': (10.0, [1e-3]),
    'depth': (10.0, [0.01]),
}
#: The 3-D simulator's extra sensors (attitude: compass heading and roll).
DEFAULT_SENSORS_3D = {
    'heading': (10.0, [math.radians(0.5)]),
    'roll': (10.0, [math.radians(0.2)]),
}
#: ``mismatch.<key>`` scales these coefficients of the true vehicle.
MISMATCH = {'K_D': ('K_D0', 'K_D'), 'K_L': ('K_L0', 'K_L'), 'K_M': ('K_M0', 'K_M'),
            'added_mass': ('m_f1', 'm_f3')}


def sensor_noise(n: int):
    """Check of ``sensors.<name>.noise``: ``n`` standard deviations [SI], each > 0 with a
    square (the variance the message carries) finite and > 0: the observer refuses a
    measurement whose variance is 0 or not finite, so a noise of 0 (a perfect sensor) or
    1e300 left that sensor unused, every sample rejected."""
    return number_list(n, 0.0, inclusive=False, each=lambda v: std_dev(v) is None,
                       what='numbers > 0 whose squares (the variances) are finite and > 0')


#: Most RK4 substeps in one step (``step / substep``): about 0.6 s of this machine, well
#: within the default ``lockstep.stall_timeout``; a step that needs more (a substep of
#: 1e-300 s: 1e299 substeps) would never end, and the run would stall on it for ever.
MAX_SUBSTEPS = 100_000

SCHEMA = (
    Param('vehicle_file', '', 'true vehicle YAML (empty: ROGUE)'),
    Param('model', '2d', '2d: the planar model (19)-(29); 3d: the model of section II (the '
          'vehicle needs a three_d section)', one_of('2d', '3d')),
    Param('form', 'exact', "3d: 'exact' moment equation or the printed (18) ('paper')",
          one_of('exact', 'paper')),
    Param('pacing', 'lockstep', 'lockstep or realtime', one_of('lockstep', 'realtime')),
    Param('realtime_factor', 1.0, 'realtime pacing speed-up', positive),
    Param('realtime.wait_for_graph', False,
          'realtime pacing: start once the graph is ready (as lockstep)'),
    Param('step', 0.1, 'step [s]: command hold and sensor sampling grid',
          stamp_period),
    Param('substep', 0.02, f'largest RK4 step [s] (at least step / {MAX_SUBSTEPS})', positive),
    Param('duration', 0.0, 'simulated time to run [s] (0: forever)',
          stamp_time),
    Param('seed', 1, 'seed of the sensor and actuator noise',
          lambda v: None if v >= 0 else 'must be >= 0'),
    Param('body_frame', 'base_link_frd', 'body frame id (x fwd, z down)'),
    Param('world_frame', 'map_ned', 'inertial frame id (z down)'),
    Param('lockstep.feedback', 'estimate', 'what the controller answers: estimate or truth',
          one_of('estimate', 'truth')),
    Param('lockstep.ready_topics', ['estimate/state'],
          'topics that need a publisher and a subscriber before start'),
    Param('lockstep.mission_answers', 'none',
          'what a mission in the lockstep answers on lockstep/mission, and the step waits '
          'for: none, depth (each depth sample: a yo mission) or depth_and_navigation (also '
          'each estimate/navigation: a waypoint mission)',
          one_of(*MISSION_ANSWERS)),
    Param('lockstep.stall_timeout', 5.0,
          'wall time without an answer before a stall is reported [s]; in realtime pacing '
          'the longest the end of a run waits for the answers to its last steps', period),
    Param('lockstep.clock_again', 0.5,
          'wall time a step waits before its /clock is sent again, for a node whose /clock '
          'subscription matched after the tick [s]; 0: never', time_span),
    Param('lockstep.stall_action', 'wait',
          'on a stall: wait, hold (step on with the last command) or shutdown',
          one_of('wait', 'hold', 'shutdown')),
    Param('command_reject_factor', 100.0,
          'commands beyond this multiple of the limits are rejected', positive),
    Param('disturbance.current', [0.0, 0.0], 'water current (horizontal, vertical) [m/s]',
          number_list(2)),
    Param('current.depths', [0.0], 'depths of the horizontal current profile [m], '
          'increasing (one: uniform)'),
    Param('current.north', [0.0], 'north current at each depth [m/s] (planar: along x, '
          'added to disturbance.current)'),
    Param('current.east', [0.0], 'east current at each depth [m/s] (3d)'),
    Param('current.drift', [0.0, 0.0], 'slow drift of the whole profile (north, east) '
          '[m/s^2]', number_list(2)),
    Param('surface.enabled', False, 'a sea surface at z = 0: the hull loses buoyancy with '
          'its submerged volume and floats (off: the paper\'s unbounded water)'),
    Param('surface.hull_radius', 0.1, 'radius of the hull cross-section [m]: the freeboard',
          positive),
    Param('surface.waterplane', False, 'the buoyancy acts at the centre of the submerged part '
          '(the waterplane\'s restoring moment; off: at the CB, from the depth only; '
          'docs/navigation.md)'),
    Param('actuator.bias', [0.0, 0.0, 0.0], 'bias of applied (u1, u3, u4)', number_list(3)),
    Param('actuator.noise', [0.001, 0.001, 1e-5],
          'std of applied (u1, u3, u4) errors, held per step', number_list(3, 0.0)),
) + tuple(
    p for name, (rate, std) in DEFAULT_SENSORS.items() for p in (
        Param(f'sensors.{name}.rate', rate, f'{name} sample rate [Hz] (0: off)', non_negative),
        Param(f'sensors.{name}.noise', std, f'{name} noise std [SI] (> 0)',
              sensor_noise(len(std))))
) + (
    Param('sensors.position_fix.rate', 1.0, 'GPS fix rate at the surface [Hz] (0: off)',
          non_negative),
    Param('sensors.position_fix.noise', 2.0, 'GPS fix noise std [m]', std_dev),
    Param('sensors.position_fix.max_depth', 0.5, 'deepest depth with a fix [m]'),
    Param('sensors.position_fix.ttff', 0.0, 'time to first fix after surfacing [s]',
          time_span),
) + tuple(
    p for name, (rate, std) in DEFAULT_SENSORS_3D.items() for p in (
        Param(f'sensors.{name}.rate', rate, f'3d: {name} sample rate [Hz] (0: off)',
              non_negative),
        Param(f'sensors.{name}.noise', std, f'3d: {name} noise std [rad] (> 0)',
              sensor_noise(len(std))))
) + tuple(
    Param(f'mismatch.{key}', 1.0, f'scale of the true {"/".join(names)}', positive)
    for key, names in MISMATCH.items()
) + (
    Param('initial.state', [0.0],
          'explicit initial state (11 values; overrides the glide); [0.0] for none'),
    Param('initial.glide_angle', -30.0, 'initial steady glide angle [deg]'),
    Param('initial.speed', 0.3, 'initial glide speed [m/s] (NaN: use the ballast)'),
    Param('initial.ballast', math.nan, 'initial ballast [kg] (NaN: use the speed)'),
    Param('initial.rp3', math.nan, 'initial r_p3 [m] (NaN: the vehicle nominal)'),
    Param('initial.x', 0.0, 'initial horizontal position [m]'),
    Param('initial.z', 0.0, 'initial depth [m]'),
    Param('initial.y', 0.0, '3d: initial east position [m]', finite),
    Param('initial.heading', 0.0, '3d: initial heading [deg] (clockwise from north)', finite),
    Param('initial.float', False, 'start at rest at the surface, most buoyant (needs '
          'surface.enabled; the glide parameters are then unused)'),
) + VALIDATION_SCHEMA + WATCH_SCHEMA


@dataclasses.dataclass(frozen=True)
class InitialGlide:
    """Where the simulated glider starts: a steady glide (angle [deg], speed [m/s] or
    ballast [kg], r_p3 [m]; NaN: not given) at (x, z) [m], or an explicit state."""

    glide_angle: float = -30.0
    speed: float = 0.3
    ballast: float = math.nan
    rp3: float = math.nan
    x: float = 0.0
    z: float = 0.0
    state: Optional[Tuple[float, ...]] = None
    y: float = 0.0
    heading: float = 0.0
    float: bool = False

    def describe(self) -> str:
        """The parameters of the glide, as ``initial.key=value, ...``."""
        return ', '.join(f'initial.{k}={getattr(self, k)!r}' for k in
                         ('glide_angle', 'speed', 'ballast', 'rp3'))

    def resolve(self, vehicle: Vehicle, surface: Optional[HullSurface] = None):
        """``(s0, xi0)``: the initial state (tuple of 11 floats) and its glide angle [rad] on
        ``vehicle`` (floating at ``surface``, at rest: glide angle 0, with ``float``).

        Raises
        ------
        GliderError
            For an infeasible glide.
        """
        if self.float and surface is not None:
            return tuple(floating_state(vehicle, surface, x=self.x).tolist()), 0.0
        if self.state is not None:
            s = tuple(float(v) for v in self.state)
            return s, s[2] - math.atan2(s[5], s[4])
        xi = math.radians(self.glide_angle)
        kwargs = {'rp3': nan_to_none(self.rp3)}
        if math.isfinite(self.ballast):
            kwargs['ballast'] = self.ballast
        else:
            kwargs['speed'] = self.speed
        eq = steady_glide(vehicle, xi, **kwargs)
        return tuple(eq.state(x=self.x, z=self.z).tolist()), xi

    def embed(self, s0) -> Tuple[float, ...]:
        """The 3-D state (20 floats) of the planar ``s0``: at (x, y) = (``initial.x``,
        ``initial.y``) on the heading ``initial.heading``, the planar x kept as the
        along-track distance."""
        s2 = np.array(s0, dtype=float)
        s2[0] = 0.0
        s = embed_planar(s2, 0.0, math.radians(self.heading))
        s[0], s[1] = self.x, self.y
        return tuple(s.tolist())


def mismatched(vehicle: Vehicle, scales: Mapping[str, float]) -> Vehicle:
    """``vehicle`` with the coefficients of :data:`MISMATCH` scaled (unchanged if all 1)."""
    changes = {}
    for key, names in MISMATCH.items():
        scale = scales.get(key, 1.0)
        if scale != 1.0:
            changes.update({n: getattr(vehicle, n) * scale for n in names})
    if not changes:
        return vehicle
    return vehicle.replace(name=vehicle.name + ' (mismatched)', **changes)


@dataclasses.dataclass(frozen=True)
class SimulatorConfig:
    """Everything the simulator needs, validated; :meth:`from_parameters` makes one and
    :meth:`build` the core. Units as in :data:`SCHEMA`."""

    vehicle: Vehicle                    # the vehicle file's (before the mismatch)
    true_vehicle: Vehicle               # what is simulated (mismatch applied)
    initial: InitialGlide
    initial_state: Tuple[float, ...]    # (11 values) on the true vehicle
    initial_glide_angle: float          # [rad]
    step: float = 0.1
    substep: float = 0.02
    seed: int = 1
    sensors: Tuple[SensorConfig, ...] = ()
    position_fix: Tuple[float, float, float] = (1.0, 2.0, 0.5)
    current: Tuple[float, float] = (0.0, 0.0)
    actuator_bias: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    actuator_noise: Tuple[float, float, float] = (0.001, 0.001, 1e-5)
    mismatch: Tuple[Tuple[str, float], ...] = ()
    duration: float = 0.0
    pacing: str = 'lockstep'
    realtime_factor: float = 1.0
    realtime_wait_for_graph: bool = False
    feedback: str = 'estimate'
    ready_topics: Tuple[str, ...] = ('estimate/state',)
    mission_answers: str = 'none'
    stall_timeout: float = 5.0
    clock_again: float = 0.5
    stall_action: str = 'wait'
    command_reject_factor: float = 100.0
    body_frame: str = 'base_link_frd'
    world_frame: str = 'map_ned'
    limits: InputLimits = InputLimits()     # the input checks (glider_ros.validation)
    peer_timeout: float = 1.0               # realtime pacing: a silent controller [s wall]
    model: str = '2d'
    form: str = 'exact'
    surface: Optional[HullSurface] = None
    field: Optional[CurrentField] = None
    ttff: float = 0.0
    initial_state3d: Optional[Tuple[float, ...]] = None    # (20 values) with model 3d
    problems: Tuple[str, ...] = ()
    #: ``(name, value used)`` of each parameter that fell back (the node writes them back).
    fallbacks: Tuple[Tuple[str, Any], ...] = ()

    SCHEMA = SCHEMA

    @classmethod
    def from_parameters(cls, mapping: Mapping = None, *, strict: bool = False,
                        vehicle: Optional[Vehicle] = None) -> 'SimulatorConfig':
        """Validate the ``simulator`` node's flat parameters (missing keys: defaults).

        Parameters
        ----------
        mapping : mapping, optional
            ``{name: value}`` with the names of :data:`SCHEMA`.
        strict : bool
            Raise :class:`~glider_ros.config.ConfigError` on the first problem instead of
            falling back to the default and recording it in ``problems``.
        vehicle : Vehicle, optional
            Use this vehicle instead of loading ``vehicle_file``.
        """
        r = ParameterReader(SCHEMA, mapping or {}, strict)
        if vehicle is None:
            vehicle = load_vehicle_parameter(r, role='simulating')
        step = r['step']
        step_ns = int(round(step * NS))
        substep = r['substep']
        if step / substep > MAX_SUBSTEPS:
            fallback = max(r.default('substep'), step / MAX_SUBSTEPS)
            substep = r.fallback('substep', substep, f'step / substep = {step / substep:g} RK4 '
                                 f'steps in one step; at most {MAX_SUBSTEPS}', fallback,
                                 f'using {fallback:g} s')
        factor = r['realtime_factor']
        # the realtime pacing's timer period (lockstep pacing does not use the factor)
        if r['pacing'] == 'realtime' and period(step / factor) is not None:
            r.fallback('realtime_factor', factor, f'step / realtime_factor = {step / factor:g} '
                       's: ' + period(step / factor))
        model = r['model']
        if model == '3d' and vehicle.three_d is None:
            model = r.fallback('model', '3d', f'vehicle {vehicle.name} has no three_d section',
                               '2d')
        sensors = []
        extra = DEFAULT_SENSORS_3D if model == '3d' else {}
        for name, (rate, std) in dict(DEFAULT_SENSORS, **extra).items():
            key = f'sensors.{name}.rate'
            value = _rate(r, key, step_ns)
            sensors.append(SensorConfig(name, value, tuple(r[f'sensors.{name}.noise'])))
        fix = (_rate(r, 'sensors.position_fix.rate', step_ns),
               r['sensors.position_fix.noise'], r['sensors.position_fix.max_depth'])
        if not math.isfinite(fix[2]):
            fix = fix[:2] + (r.fallback('sensors.position_fix.max_depth', fix[2],
                                        'must be finite'),)
        scales = tuple((key, r[f'mismatch.{key}']) for key in MISMATCH)
        true_vehicle = mismatched(vehicle, dict(scales))
        surface = (HullSurface(r['surface.hull_radius'], waterplane=r['surface.waterplane'])
                   if r['surface.enabled'] else None)
        field = _field(r)
        if model == '2d' and any(field.east) or field.drift[1] != 0.0 and model == '2d':
            r.problem('current.east, current.drift: the planar simulator flies along north; '
                      'the east current is ignored')
        initial = _initial(r)
        if initial.float and surface is None:
            r.fallback('initial.float', True, 'needs surface.enabled', False,
                       'starting on the glide')
            initial = dataclasses.replace(initial, float=False)
        try:
            s0, xi0 = initial.resolve(true_vehicle, surface)
        except (GliderError, ArithmeticError) as exc:   # ArithmeticError: speed:=1e300
            r.problem(f'initial glide ({initial.describe()}): {exc}; starting on a 30 deg '
                      'dive at 0.3 m/s')
            initial = InitialGlide(-30.0, 0.3, math.nan, math.nan, initial.x, initial.z)
            # The glide used is the schema's defaults (also y, heading, no explicit state,
            # no float): the node shows them.
            for key in ('initial.glide_angle', 'initial.speed', 'initial.ballast',
                        'initial.rp3', 'initial.state', 'initial.y', 'initial.heading',
                        'initial.float'):
                if r[key] != r.default(key):
                    r.replace(key, r.default(key))
            try:
                s0, xi0 = initial.resolve(true_vehicle)
            except (GliderError, ArithmeticError) as exc:
                # The mismatch left the true vehicle without that glide (mismatch.K_D:=1e10):
                # it is no vehicle to simulate; the vehicle file's is.
                for key, scale in scales:
                    if scale != 1.0:
                        r.fallback(f'mismatch.{key}', scale, f'the true vehicle has no 30 deg '
                                   f'dive at 0.3 m/s ({exc})', 1.0)
                scales = tuple((key, 1.0) for key in MISMATCH)
                true_vehicle = vehicle
                s0, xi0 = initial.resolve(true_vehicle)
        s3 = initial.embed(s0) if model == '3d' else None
        return cls(
            vehicle=vehicle, true_vehicle=true_vehicle, initial=initial, initial_state=s0,
            initial_glide_angle=xi0, step=step, substep=substep, seed=r['seed'],
            sensors=tuple(sensors), position_fix=fix,
            current=tuple(r['disturbance.current']), actuator_bias=tuple(r['actuator.bias']),
            actuator_noise=tuple(r['actuator.noise']),
            mismatch=tuple((k, v) for k, v in scales if v != 1.0),
            duration=r['duration'], pacing=r['pacing'], realtime_factor=r['realtime_factor'],
            realtime_wait_for_graph=r['realtime.wait_for_graph'],
            feedback=r['lockstep.feedback'], ready_topics=tuple(r['lockstep.ready_topics']),
            mission_answers=r['lockstep.mission_answers'],
            stall_timeout=r['lockstep.stall_timeout'], clock_again=r['lockstep.clock_again'],
            stall_action=r['lockstep.stall_action'],
            command_reject_factor=r['command_reject_factor'], body_frame=r['body_frame'],
            world_frame=r['world_frame'], model=model, form=r['form'], surface=surface,
            field=field, ttff=r['sensors.position_fix.ttff'], initial_state3d=s3,
            limits=InputLimits.from_reader(r, vehicle, r['body_frame'], r['world_frame']),
            peer_timeout=r['diagnostics.peer_timeout'], problems=tuple(r.problems),
            fallbacks=tuple(r.fallbacks.items()))

    def build(self, vehicle: Optional[Vehicle] = None, seed: Optional[int] = None
              ) -> SimulatorCore:
        """The simulator core: on the configured true vehicle, or on ``vehicle`` (a vehicle
        file's, to which the mismatch is applied, and the initial glide solved again);
        ``seed`` overrides the configured seed."""
        true, s0, s3 = self.true_vehicle, self.initial_state, self.initial_state3d
        if vehicle is not None:
            true = mismatched(vehicle, dict(self.mismatch))
            try:
                s0, _ = self.initial.resolve(true, self.surface)
            except GliderError as exc:
                raise SimConfigError(f'initial glide on {vehicle.name}: {exc}') from exc
            s3 = self.initial.embed(s0) if self.model == '3d' else None
        seed = self.seed if seed is None else seed
        field = self.field if self.field is not None else CurrentField.uniform()
        if self.model == '3d':
            if self.current[0] != 0.0:
                field = dataclasses.replace(
                    field, north=tuple(c + self.current[0] for c in field.north))
            return SimulatorCore3D(true, np.array(s3), self.step, self.substep, self.sensors,
                                   seed, field, self.actuator_bias, self.actuator_noise,
                                   self.position_fix, self.ttff, self.surface, s0[0],
                                   self.form)
        if self.surface is None and field.constant and self.ttff == 0.0 \
                and field.north[0] == 0.0:
            return SimulatorCore(true, np.array(s0), self.step, self.substep, self.sensors,
                                 seed, self.current, self.actuator_bias, self.actuator_noise,
                                 self.position_fix)
        return SurfaceSimulatorCore(true, np.array(s0), self.step, self.substep, self.sensors,
                                    seed, self.current, self.actuator_bias,
                                    self.actuator_noise, self.position_fix, self.surface,
                                    dataclasses.replace(field, north=tuple(
                                        c + self.current[0] for c in field.north)),
                                    self.ttff)

    @property
    def step_ns(self) -> int:
        """The step [ns]."""
        return int(round(self.step * NS))


def _rate(r, key, step_ns):
    rate = r[key]
    try:
        period_in_steps(rate, step_ns, key)
        return rate
    except SimConfigError as exc:
        default = r.default(key)
        try:
            period_in_steps(default, step_ns, key)
        except SimConfigError:
            default = NS / step_ns          # the default does not fit the step: every step
        return r.fallback(key, rate, str(exc).split(': ', 1)[-1], default,
                          f'using {default:g} Hz')


def _initial(r):
    state = r['initial.state']
    values = {k: r[f'initial.{k}'] for k in ('glide_angle', 'speed', 'ballast', 'rp3')}
    for key in ('x', 'z'):
        value = r[f'initial.{key}']
        values[key] = value if math.isfinite(value) else r.fallback(
            f'initial.{key}', value, 'must be finite')
    if not math.isfinite(values['glide_angle']):
        values['glide_angle'] = r.fallback('initial.glide_angle', values['glide_angle'],
                                           'must be finite')
    for key in ('y', 'heading'):
        values[key] = r[f'initial.{key}']
    values['float'] = r['initial.float']
    explicit = None
    if len(state) == 11:
        if all(math.isfinite(v) for v in state):
            explicit = tuple(state)
        else:
            r.fallback('initial.state', state, 'must be finite', using='using the glide')
    elif list(state) != [0.0]:
        r.fallback('initial.state', state, 'needs 11 values', using='using the glide')
    return InitialGlide(state=explicit, **values)


def _field(r):
    keys = ('current.depths', 'current.north', 'current.east')
    try:
        return CurrentField(*(tuple(r[k]) for k in keys), tuple(r['current.drift']))
    except (CurrentFieldError, TypeError) as exc:
        r.problem(f'{", ".join(keys)}: {exc}; no current')
        return CurrentField.uniform()
