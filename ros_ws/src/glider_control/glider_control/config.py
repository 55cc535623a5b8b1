"""The controller's and the mission's configurations: their parameters, defaults and checks,
and the one construction path of :class:`~glider_control.core.ControllerCore` and
:class:`~glider_control.mission.MissionCore` (no rclpy).

``ControllerConfig.from_parameters(mapping)`` reads the flat parameters of the
``controller`` node (:data:`CONTROLLER_SCHEMA`) and checks the initial glide path;
``build()`` designs the LQR for it. ``MissionConfig.from_parameters(mapping)`` reads the
``mission`` node's (:data:`MISSION_SCHEMA`) and validates the plan; ``build()`` returns the
leg sequencer.
"""

import contextlib
import dataclasses
import math
import warnings
from typing import Any, Mapping, Optional, Tuple

import numpy as np

from glider_control.core import ControllerCore
from glider_control.heading import (
    HeadingController, HeadingDesignError, actuator_of, design_heading_gains)
from glider_control.mission import (
    PLAN_DEFAULTS, MissionCore, MissionPlanError, YoPlan, load_plan)
from glider_control.waypoints import (
    LOOK_AHEAD, MAX_INTERCEPT, WaypointMission, WaypointPlan, WaypointPlanError)
from glider_dynamics import (
    PAPER_Q, PAPER_R, GlideEquilibrium, GliderError, InfeasibleGlideError, Vehicle,
    steady_glide)
from glider_control.safety import SAFETY_SCHEMA
from glider_ros.config import (
    ConfigError, Param, ParameterReader, finite, load_vehicle_parameter, nan_to_none,
    non_negative, number_list, one_of, positive, std, time_span)
from glider_ros.validation import (
    VALIDATION_SCHEMA, InputLimits, RejectedInput, glide_path_equilibrium)
from glider_ros.watch import WATCH_SCHEMA


@contextlib.contextmanager
def _quiet_numerics():
    """numpy's and scipy's RuntimeWarnings of a design that is being tried (overflow in the
    matrix exponential of period:=1e10, ...): a failure is said as one problem instead."""
    with warnings.catch_warnings(), np.errstate(all='ignore'):
        warnings.simplefilter('ignore', RuntimeWarning)
        yield


#: Check of ``heading.weights``: two angles [deg] > 0 whose Bryson costs 1 / w**2 (w in rad)
#: are finite and > 0, i.e. each a std (:func:`glider_ros.config.std`) whose square is not
#: too small to invert (1e-300 deg: a division by zero; 1e300: an OverflowError in the
#: design).
_heading_weights = number_list(
    2, 0.0, inclusive=False,
    each=lambda w: std(math.radians(w)) is None and math.isfinite(1.0 / math.radians(w) ** 2),
    what='angles > 0 [deg] whose costs 1 / w**2 (w in rad) are finite')


CONTROLLER_SCHEMA = (
    Param('vehicle_file', '', 'assumed vehicle YAML (empty: ROGUE)'),
    Param('period', 0.1, 'control period of the discrete LQR design [s]', positive),
    Param('enable_time', 0.0, 'commands are zero before this time [s]', time_span),
    Param('feedback', 'estimate', 'estimate or truth', one_of('estimate', 'truth')),
    Param('glide_path.angle', -30.0, 'initial glide path angle [deg]', finite),
    Param('glide_path.speed', 0.3, 'initial glide path speed [m/s]', positive),
    Param('glide_path.rp3', math.nan, 'initial glide path r_p3 [m] (NaN: nominal)'),
    Param('lqr.Q', np.diag(PAPER_Q).tolist(),
          'diagonal of Q for (zp, theta, omega2, v1, v3, rp1, rp3, pp1, pp3, mb)',
          number_list(10, 0.0)),
    Param('lqr.R', np.diag(PAPER_R).tolist(), 'diagonal of R for (u1, u3, u4)',
          number_list(3, 0.0, inclusive=False)),
    Param('lqr.integral', [0.0, 0.0],
          'weights of the integrals of the speed error and the r_p3 error (both > 0: '
          "integral action; both 0: none, the paper's LQR)", number_list(2, 0.0)),
    Param('transition.feedforward', True,
          'fly glide changes across dive/climb as feedforward transitions'),
    Param('transition.threshold', 15.0,
          'glide-angle change [deg] above which a change is a transition', non_negative),
    Param('transition.rate_fraction', 0.8, 'fraction of the pump limit a transition uses',
          lambda v: positive(v) or (None if v <= 1.0 else 'must be <= 1')),
    Param('transition.blend', 10.0, 'feedforward-to-LQR blend time [s]', non_negative),
    Param('transition.servo_frequency', 4.0, 'natural frequency of the moving-mass servo of '
          'transitions and of the float [rad/s] (at most about 1 / period)', positive),
    Param('float.rp1', 0.0, 'moving-mass position along e1 while floating at the surface [m] '
          "(within the vehicle's travel)", finite),
    Param('float.hold', True, "while floating, the vehicle's own position servo holds the "
          "moving mass at (float.rp1, the glide path's rp3): the command's mass hold "
          "(docs/navigation.md); false: the controller's sampled servo through u1, u3"),
    Param('float.servo_frequency', 0.0, 'natural frequency of the sampled moving-mass servo '
          "while floating without float.hold [rad/s] (0: the transitions'; the floating "
          "hull's pitch is in its loop, docs/navigation.md)", non_negative),
    Param('heading.enabled', False, 'heading control (3-D): rudder or roll mass, from the '
          'course (control/course) and the navigation estimate'),
    Param('heading.actuator', 'auto', 'auto (the vehicle file: rudder, else roll mass), '
          'rudder or roll', one_of('auto', 'rudder', 'roll')),
    Param('heading.max_angle', 15.0, 'largest rudder or roll-mass angle commanded [deg]',
          positive),
    Param('heading.crab', True, 'correct the heading for the current estimate (crab angle)'),
    Param('heading.max_crab', 60.0, 'largest crab angle [deg]', positive),
    Param('heading.weights', [5.0, 2.0], 'LQ design: heading error and setting that cost '
          'alike [deg, deg] (a costly setting: the heading and its rate come from a filtered '
          'compass; docs/navigation.md)', _heading_weights),
    Param('body_frame', 'base_link_frd', 'body frame id of the command'),
    Param('world_frame', 'map_ned', 'inertial frame id of the state it takes'),
) + VALIDATION_SCHEMA + SAFETY_SCHEMA + WATCH_SCHEMA

MISSION_SCHEMA = (
    Param('vehicle_file', '', 'assumed vehicle YAML (empty: ROGUE)'),
    Param('plan_file', '', 'yo or waypoint plan YAML (empty: the plan.* yo parameters)'),
    Param('world_frame', 'map_ned', 'inertial frame id of the depth it takes'),
    Param('start', [0.0, 0.0], 'waypoint plans: the start position (north, east) [m], where '
          'the first leg begins', number_list(2)),
    Param('track.follow', True, 'waypoint plans: follow the track line between waypoints '
          '(the leg bearing less an intercept angle atan(cross-track / look_ahead)); false: '
          'home on the bearing to the waypoint'),
    Param('track.look_ahead', LOOK_AHEAD, 'waypoint plans: look-ahead distance of the '
          'intercept course [m]', positive),
    Param('track.max_intercept', math.degrees(MAX_INTERCEPT), 'waypoint plans: largest '
          'intercept angle [deg] (at most 90)',
          lambda v: positive(v) or (None if v <= 90.0 else 'must be <= 90')),
) + tuple(Param(f'plan.{key}', default, f'yo plan: {key}')
          for key, default in PLAN_DEFAULTS.items()) + VALIDATION_SCHEMA


def feasible_path(vehicle: Vehicle, xi: float, speed: float,
                  rp3: Optional[float]) -> GlideEquilibrium:
    """The glide of a path the controller can fly; raise GliderError (infeasible, outside
    the envelope or the actuator limits: :func:`glider_ros.validation.glide_path_equilibrium`,
    the observer's check too)."""
    try:
        return glide_path_equilibrium(vehicle, xi, speed, rp3)
    except RejectedInput as exc:
        raise InfeasibleGlideError(str(exc)) from exc


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller needs, validated; :meth:`from_parameters` makes one and
    :meth:`build` the core. Angles in radians here (degrees in the parameters)."""

    vehicle: Vehicle
    glide_path: Tuple[float, float, Optional[float]] = (-math.pi / 6, 0.3, None)
    period: float = 0.1
    enable_time: float = 0.0
    feedback: str = 'estimate'
    Q: Tuple[float, ...] = tuple(np.diag(PAPER_Q).tolist())
    R: Tuple[float, ...] = tuple(np.diag(PAPER_R).tolist())
    integral: Optional[Tuple[float, float]] = None
    feedforward: bool = True
    transition_threshold: float = math.radians(15.0)
    rate_fraction: float = 0.8
    blend: float = 10.0
    servo_frequency: float = 4.0
    float_rp1: float = 0.0
    float_servo_frequency: float = 0.0
    float_hold: bool = True
    heading: Optional[Tuple] = None       # (actuator, max_angle, crab, max_crab, weights)
    body_frame: str = 'base_link_frd'
    world_frame: str = 'map_ned'
    limits: InputLimits = InputLimits()     # the input checks (glider_ros.validation)
    stale_after: float = 1.0                # glider_control.safety
    peer_timeout: float = 1.0
    problems: Tuple[str, ...] = ()
    #: ``(name, value used)`` of each parameter that fell back (the node writes them back).
    fallbacks: Tuple[Tuple[str, Any], ...] = ()

    SCHEMA = CONTROLLER_SCHEMA

    @classmethod
    def from_parameters(cls, mapping: Mapping = None, *, strict: bool = False,
                        vehicle: Optional[Vehicle] = None) -> 'ControllerConfig':
        """Validate the ``controller`` node's flat parameters (missing keys: defaults);
        ``strict``: raise :class:`~glider_ros.config.ConfigError` instead of falling back;
        ``vehicle``: use it instead of loading ``vehicle_file``."""
        r = ParameterReader(CONTROLLER_SCHEMA, mapping or {}, strict)
        if vehicle is None:
            vehicle = load_vehicle_parameter(r)
        integral = r['lqr.integral']
        if min(integral) == 0.0 < max(integral):
            integral = r.fallback('lqr.integral', integral, 'needs both weights > 0 (or both '
                                  '0)', using='flying without integral action')
        path = (math.radians(r['glide_path.angle']), r['glide_path.speed'],
                nan_to_none(r['glide_path.rp3']))
        try:
            feasible_path(vehicle, *path)
        except GliderError as exc:
            r.problem(f'glide path (glide_path.angle={r["glide_path.angle"]!r}, '
                      f'glide_path.speed={r["glide_path.speed"]!r}, '
                      f'glide_path.rp3={r["glide_path.rp3"]!r}): {exc}; using the 30 deg '
                      'dive at 0.3 m/s')
            path = (-math.pi / 6, 0.3, None)
            for key in ('glide_path.angle', 'glide_path.speed', 'glide_path.rp3'):
                r.replace(key, r.default(key))
        lim = vehicle.actuators
        float_rp1 = r['float.rp1']
        if not lim.rp1_min <= float_rp1 <= lim.rp1_max:
            # The mass would be held against its stop, the observer's model of the hold
            # beyond it (its r_p1 estimate off the travel).
            default = min(max(r.default('float.rp1'), lim.rp1_min), lim.rp1_max)
            float_rp1 = r.fallback('float.rp1', float_rp1, f'outside the moving mass\'s travel '
                                   f'[{lim.rp1_min:g}, {lim.rp1_max:g}] m of {vehicle.name}',
                                   default)
        heading = None
        if r['heading.enabled']:
            actuator = r['heading.actuator']
            found = actuator_of(vehicle)
            if actuator == 'auto':
                actuator = found
            elif actuator == 'rudder' and (vehicle.three_d is None or
                                           vehicle.three_d.rudder is None) or \
                    actuator == 'roll' and (vehicle.three_d is None or
                                            vehicle.three_d.roll_mass is None):
                actuator = r.fallback('heading.actuator', actuator,
                                      f'vehicle {vehicle.name} has no such actuator', found,
                                      f'using {found}')
            if actuator is None:
                r.fallback('heading.enabled', True, f'vehicle {vehicle.name} has no rudder or '
                           'roll mass (three_d)', False, 'no heading control')
            else:
                heading = (actuator, math.radians(r['heading.max_angle']), r['heading.crab'],
                           math.radians(r['heading.max_crab']),
                           tuple(math.radians(w) for w in r['heading.weights']))
        cfg = cls(vehicle=vehicle, glide_path=path, period=r['period'],
                  enable_time=r['enable_time'], feedback=r['feedback'], Q=tuple(r['lqr.Q']),
                  R=tuple(r['lqr.R']),
                  integral=tuple(integral) if min(integral) > 0.0 else None,
                  feedforward=r['transition.feedforward'],
                  transition_threshold=math.radians(r['transition.threshold']),
                  rate_fraction=r['transition.rate_fraction'], blend=r['transition.blend'],
                  servo_frequency=r['transition.servo_frequency'], float_rp1=float_rp1,
                  float_servo_frequency=r['float.servo_frequency'],
                  float_hold=bool(r['float.hold']),
                  heading=heading, body_frame=r['body_frame'], world_frame=r['world_frame'],
                  limits=InputLimits.from_reader(r, vehicle, r['body_frame'],
                                                 r['world_frame']),
                  stale_after=r['safety.stale_after'],
                  peer_timeout=r['diagnostics.peer_timeout'], problems=tuple(r.problems),
                  fallbacks=tuple(r.fallbacks.items()))
        return cfg._designable(r)

    #: The parameters of the LQR design: with no finite design, those changed fall back.
    DESIGN = ('period', 'lqr.Q', 'lqr.R', 'lqr.integral')

    def _designable(self, r: ParameterReader) -> 'ControllerConfig':
        """This config, or (when its LQR design for the initial glide path fails: the
        node's build would raise at startup, e.g. period:=1e10 or lqr.R:=[1e300, ...]) the
        one with the default design parameters, the failure a problem naming them."""
        cfg = self
        try:
            with _quiet_numerics():
                cfg.build()
        except (ConfigError, ValueError, ArithmeticError) as exc:
            changed = [k for k in self.DESIGN if r[k] != r.default(k)]
            if not changed:
                raise               # the defaults fail too: the vehicle's design
            r.problem(f'{", ".join(f"{k}={r[k]!r}" for k in changed)}: no LQR design '
                      f'({exc})' + ('' if r.strict else
                                    f'; using the default {", ".join(changed)}'))
            d = r.default
            for k in changed:
                r.replace(k, d(k))
            cfg = dataclasses.replace(
                cfg, period=d('period'), Q=tuple(d('lqr.Q')), R=tuple(d('lqr.R')),
                integral=tuple(d('lqr.integral')) if min(d('lqr.integral')) > 0.0 else None)
        if cfg.heading is not None:
            try:
                with _quiet_numerics():
                    cfg.build_heading()
            except (ConfigError, ValueError, ArithmeticError) as exc:
                # heading.weights:=[1e-150, 1e-150]: no stabilising heading gain
                weights = r['heading.weights']
                default = r.default('heading.weights')
                heading = cfg.heading[:4] + (tuple(math.radians(w) for w in default),)
                try:
                    if weights != default:
                        with _quiet_numerics():
                            dataclasses.replace(cfg, heading=heading).build_heading()
                except (ConfigError, ValueError, ArithmeticError):
                    weights = default           # the default weights fail too
                if weights != default:
                    r.fallback('heading.weights', weights, f'no heading design ({exc})')
                else:
                    r.fallback('heading.enabled', True, f'no heading design ({exc})', False,
                               'no heading control')
                    heading = None
                cfg = dataclasses.replace(cfg, heading=heading)
        return dataclasses.replace(cfg, problems=tuple(r.problems),
                                   fallbacks=tuple(r.fallbacks.items()))

    def build(self, vehicle: Optional[Vehicle] = None) -> ControllerCore:
        """The controller core designed for the initial glide path, on the configured
        vehicle or on ``vehicle``."""
        vehicle = self.vehicle if vehicle is None else vehicle
        core = ControllerCore(vehicle, self.period, np.diag(self.Q), np.diag(self.R),
                              self.enable_time, self.feedforward, self.transition_threshold,
                              self.rate_fraction, self.blend,
                              None if self.integral is None else list(self.integral),
                              self.servo_frequency, self.float_rp1,
                              self.float_servo_frequency, self.float_hold)
        try:
            core.set_glide_path(*self.glide_path)
        except GliderError as exc:
            raise ConfigError(f'glide_path on {vehicle.name}: {exc}') from exc
        return core

    def build_heading(self, vehicle: Optional[Vehicle] = None) -> Optional[HeadingController]:
        """The heading controller (None without ``heading.enabled``), its gains designed on
        the 3-D linearization about the straight glide of the initial glide path
        (:func:`~glider_control.heading.design_heading_gains`).

        Raises
        ------
        ConfigError
            When the gains cannot be designed for the vehicle.
        """
        if self.heading is None:
            return None
        vehicle = self.vehicle if vehicle is None else vehicle
        actuator, max_angle, crab, max_crab, (w_psi, w_a) = self.heading
        xi, v, rp3 = self.glide_path
        gains = {}
        for name, angle in (('dive', -abs(xi)), ('climb', abs(xi))):
            try:
                eq = steady_glide(vehicle, angle, speed=v, rp3=rp3)
                K_psi, K_r, _ = design_heading_gains(
                    vehicle, eq.rp1, eq.mb, self.period, actuator, q_heading=1.0 / w_psi ** 2,
                    q_input=1.0 / w_a ** 2)
                gains[name] = (K_psi, K_r)
            except (GliderError, HeadingDesignError) as exc:
                if name == 'dive':
                    raise ConfigError(f'heading controller for {vehicle.name}: {exc}') from exc
                gains[name] = None              # held at zero on the climbs
        out = HeadingController(actuator, gains, max_angle, v, crab, max_crab)
        out.set_glide(xi, v)
        return out


@dataclasses.dataclass(frozen=True)
class MissionConfig:
    """The mission's vehicle and yo plan, validated. ``plan`` is None when the plan is bad
    (non-strict): ``plan_error`` says why, and the node stays idle."""

    vehicle: Vehicle
    plan: Optional[YoPlan]
    plan_file: str = ''
    plan_error: str = ''
    limits: InputLimits = InputLimits()     # the input checks (glider_ros.validation)
    start: Tuple[float, float] = (0.0, 0.0)
    #: Waypoint plans: (line following, look-ahead [m], largest intercept [rad]).
    track: Tuple[bool, float, float] = (True, LOOK_AHEAD, MAX_INTERCEPT)
    problems: Tuple[str, ...] = ()
    #: ``(name, value used)`` of each parameter that fell back (the node writes them back).
    fallbacks: Tuple[Tuple[str, Any], ...] = ()

    SCHEMA = MISSION_SCHEMA

    @classmethod
    def from_parameters(cls, mapping: Mapping = None, *, strict: bool = False,
                        vehicle: Optional[Vehicle] = None) -> 'MissionConfig':
        """Validate the ``mission`` node's flat parameters and its plan (``plan_file``, or
        the ``plan.*`` parameters when it is empty); a bad plan raises
        :class:`~glider_ros.config.ConfigError` when ``strict``."""
        r = ParameterReader(MISSION_SCHEMA, mapping or {}, strict)
        error = ''
        plan = None
        try:
            if vehicle is None:
                vehicle = load_vehicle_parameter(r)
            plan_file = r['plan_file']
            plan = (load_plan(plan_file, vehicle) if plan_file else
                    YoPlan.from_mapping({k: r[f'plan.{k}'] for k in PLAN_DEFAULTS}, vehicle))
        except (MissionPlanError, WaypointPlanError, GliderError) as exc:
            if strict:
                key = 'plan_file' if r['plan_file'] else 'plan'
                raise ConfigError(f'{key}: {exc}') from exc
            error = str(exc)
            if vehicle is None:
                from glider_dynamics import rogue
                vehicle = rogue()
        return cls(vehicle=vehicle, plan=plan, plan_file=r['plan_file'], plan_error=error,
                   limits=InputLimits.from_reader(r, vehicle, world_frame=r['world_frame']),
                   start=tuple(r['start']),
                   track=(bool(r['track.follow']), float(r['track.look_ahead']),
                          math.radians(r['track.max_intercept'])),
                   problems=tuple(r.problems), fallbacks=tuple(r.fallbacks.items()))

    @property
    def rp3(self) -> float:
        """The r_p3 [m] of the legs' glide paths (the plan's, or the vehicle's nominal)."""
        if isinstance(self.plan, YoPlan) and math.isfinite(self.plan.rp3):
            return self.plan.rp3
        return self.vehicle.actuators.rp3_nominal

    @property
    def waypoints(self) -> bool:
        """The plan is a waypoint plan."""
        return isinstance(self.plan, WaypointPlan)

    def build(self):
        """The leg sequencer of the plan (:class:`~glider_control.mission.MissionCore` for a
        yo plan, :class:`~glider_control.waypoints.WaypointMission` for a waypoint plan);
        raise ConfigError without a valid plan."""
        if self.plan is None:
            raise ConfigError(f'no valid plan: {self.plan_error}')
        if isinstance(self.plan, WaypointPlan):
            follow, look_ahead, max_intercept = self.track
            return WaypointMission(self.plan, self.start, follow, look_ahead, max_intercept)
        return MissionCore(self.plan)
