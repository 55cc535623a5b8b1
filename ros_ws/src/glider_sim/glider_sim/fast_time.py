"""Fast time: the lockstep graph's flight in one process, without DDS (no rclpy needed).

The simulator, observer, controller and (for a mission) mission cores are built by their
config objects from the parameter files the demo launches the nodes with (:data:`FLIGHTS`),
and called in the order the estimate-feedback lockstep of the graph calls them. Per step t:

1. the simulator measures the sensors due at t, in its publication order; before the first
   of them the observer applies the position fixes older than t; the observer fuses each,
   and the mission takes each depth sample (a new leg's glide path goes to the observer at
   once, and to the controller from the next step: the controller node applies a path from
   the first feedback stamped after it);
2. the simulator's position fix of t, if any, waits for the next step's data;
3. the one estimate of t is answered by the controller with one command stamped t (the
   safe command for one the controller node refuses: outside its frame or the physical
   ranges), which the observer takes as its process input (clipped to the limits, as the
   observer node does);
4. the plant integrates to t + step with that command (with no sensor due, the command
   held).

With ``lockstep.feedback: truth`` the controller answers the true state instead. So the
trajectory equals the graph's bit for bit (``tests/test_fast_time.py``). :func:`fly` returns
the arrays; it writes trajectory.csv and summary.json (:mod:`glider_sim.trajectory`) and an
MCAP bag of the graph's topics only when asked. A campaign builds a :class:`Flight` once
(:func:`load_flight`) and calls :func:`fly` per run with its seed.

Command line: ``python -m glider_sim fly [--mission section4|sawtooth] [--params-file F ...]
[-p node:key:=value ...] [--seed N] [--duration S] [--bag] --out DIR``.
"""

import dataclasses
import math
import time
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Tuple

import numpy as np

from glider_control.config import ControllerConfig, MissionConfig
from glider_control.safety import SAFE_COMMAND
from glider_control.waypoints import WaypointMission
from glider_dynamics import GliderError, Vehicle, steady_glide
from glider_estimator.config import ObserverConfig
from glider_ros.config import ConfigError
from glider_ros.param_files import node_parameters
from glider_ros.validation import SENSOR_FRAMES, SENSOR_QUANTITIES
from glider_sim.config import SimulatorConfig
from glider_sim.core import NS, PlantDivergedError

NODES = ('simulator', 'observer', 'controller', 'mission')
#: The simulator settings of the sawtooth's start (as the demo gives them): on the 30 deg
#: dive at 2 m.
SAWTOOTH_START = ('initial.glide_angle:=-30.0', 'initial.speed:=0.3', 'initial.ballast:=.nan',
                  'initial.z:=2.0')
#: Per flight and node: the parameter files (package, file name[, folder]) in the order
#: the demo gives them, and the ``-p`` overrides it adds (glider_bringup.demo ``specs``).
FLIGHTS = {
    'section4': {
        'simulator': ([('glider_sim', 'simulator.yaml')],
                      ['duration:=120.0', 'lockstep.feedback:=estimate']),
        'observer': ([('glider_estimator', 'observer.yaml')],
                     ['lockstep.wait_for_commands:=true']),
        'controller': ([('glider_control', 'controller.yaml')], ['feedback:=estimate']),
    },
    'sawtooth': {
        'simulator': ([('glider_sim', 'simulator.yaml')],
                      ['duration:=3000.0', 'lockstep.feedback:=estimate', *SAWTOOTH_START]),
        'observer': ([('glider_estimator', 'observer.yaml'), ('glider_control', 'sawtooth.yaml')],
                     ['lockstep.wait_for_commands:=true']),
        'controller': ([('glider_control', 'controller.yaml'),
                        ('glider_control', 'sawtooth.yaml')], ['feedback:=estimate']),
        'mission': ([('glider_control', 'mission.yaml')],
                    ['plan_file:={glider_control/plans/sawtooth_plan.yaml}']),
    },
    'waypoints': {
        'simulator': ([('glider_sim', 'simulator.yaml'), ('glider_control', 'waypoints.yaml')],
                      ['duration:=30000.0', 'lockstep.feedback:=estimate']),
        'observer': ([('glider_estimator', 'observer.yaml'),
                      ('glider_control', 'waypoints.yaml')],
                     ['lockstep.wait_for_commands:=true']),
        'controller': ([('glider_control', 'controller.yaml'),
                        ('glider_control', 'waypoints.yaml')], ['feedback:=estimate']),
        'mission': ([('glider_control', 'mission.yaml'), ('glider_control', 'waypoints.yaml')],
                    ['plan_file:={glider_control/plans/box.yaml}']),
    },
}


def share_file(package: str, name: str, folder: str = 'config') -> str:
    """The installed file ``share/<package>/<folder>/<name>``."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return str(Path(get_package_share_directory(package)) / folder / name)
    except PackageNotFoundError as exc:
        raise ConfigError(f'package {package} not found (is the workspace sourced?)') from exc


def _expand(item):
    """``key:={pkg/folder/name}`` -> the installed file's path."""
    key, _, value = item.partition(':=')
    if value.startswith('{') and value.endswith('}'):
        package, folder, name = value[1:-1].split('/')
        value = share_file(package, name, folder)
    return f'{key}:={value}'


def split_override(item: str) -> Tuple[str, str]:
    """``(node, 'key:=value')`` of a ``node:key:=value`` override."""
    node, sep, rest = item.partition(':')
    if not sep or node not in NODES or ':=' not in rest:
        raise ConfigError(f'override {item!r}: expected node:key:=value with node one of '
                          f'{", ".join(NODES)}')
    return node, rest


def flight_parameters(mission: str = 'section4', params_files: Iterable = (),
                      overrides: Iterable[str] = ()) -> Dict[str, dict]:
    """``{node: flat parameters}`` of a flight: the demo's files and overrides of each
    node, then ``params_files`` (every node reads its sections, as with the launcher's
    ``--params-file``), then the ``node:key:=value`` ``overrides``."""
    if mission not in FLIGHTS:
        raise ConfigError(f'unknown mission {mission!r} (choose from {", ".join(FLIGHTS)})')
    extra = [split_override(item) for item in overrides]
    out = {}
    for node, (files, items) in FLIGHTS[mission].items():
        paths = [share_file(*f) for f in files] + [str(p) for p in params_files]
        items = [_expand(i) for i in items] + [rest for n, rest in extra if n == node]
        out[node] = node_parameters(paths, node, items)
    for node, _ in extra:
        if node not in out:
            raise ConfigError(f'the {mission} flight has no {node} node')
    return out


@dataclasses.dataclass(frozen=True)
class Flight:
    """The validated configs of one flight (build it once, fly it many times)."""

    mission: str
    simulator: SimulatorConfig
    observer: ObserverConfig
    controller: ControllerConfig
    plan: Optional[MissionConfig] = None

    @property
    def problems(self) -> Tuple[str, ...]:
        """The problems of every config (non-strict loading)."""
        return tuple(f'{name}: {p}' for name in ('simulator', 'observer', 'controller', 'plan')
                     for p in getattr(getattr(self, name), 'problems', ()) or ())


def load_flight(mission: str = 'section4', params_files: Iterable = (),
                overrides: Iterable[str] = (), strict: bool = True) -> Flight:
    """The :class:`Flight` of a mission from the installed parameter files (see
    :func:`flight_parameters`); ``strict``: the first bad value raises ConfigError."""
    return flight_from_parameters(mission, flight_parameters(mission, params_files, overrides),
                                  strict=strict)


def flight_from_parameters(mission: str, params: Dict[str, dict], strict: bool = True,
                           vehicle: Optional[Vehicle] = None) -> Flight:
    """The :class:`Flight` of ``{node: flat parameters}`` (as :func:`flight_parameters`
    gives them; a campaign changes some first); ``vehicle``: every config's vehicle instead
    of its ``vehicle_file``."""
    def config(node, cls):
        try:
            return cls.from_parameters(params[node], strict=strict, vehicle=vehicle)
        except ConfigError as exc:              # which node's parameter, as -p NODE:KEY names it
            raise ConfigError(f'{node}: {exc}') from None
    sim = config('simulator', SimulatorConfig)
    obs = config('observer', ObserverConfig)
    ctl = config('controller', ControllerConfig)
    plan = config('mission', MissionConfig) if 'mission' in params else None
    if ctl.feedback != sim.feedback:
        raise ConfigError(f'controller feedback {ctl.feedback!r} differs from the '
                          f"simulator's lockstep.feedback {sim.feedback!r}")
    if sim.pacing != 'lockstep':
        raise ConfigError('fast time flies in lockstep (pacing: lockstep)')
    return Flight(mission, sim, obs, ctl, plan)


@dataclasses.dataclass
class FlightResult:
    """One flight's record, one row per step (as trajectory.csv).

    Attributes
    ----------
    t : ndarray (n,)
        Step times [s].
    truth, estimate : ndarray (n, 11)
        True state and the step's estimate (NaN where none).
    command : ndarray (n, 3)
        The command stamped with the step (NaN where none).
    covariance : ndarray (n, 11, 11) or None
        The estimate's covariance (with ``covariance=True``).
    saturation : dict
        The simulator's saturated-step counts.
    legs : list of (t [s], name, yo)
        The mission's legs (``[]`` without a mission).
    modes : list of (t [s], mode)
        The controller's mode changes (``off``, ``transition``, ``blend``, ``feedback``).
    done : bool
        The mission ended (False without one).
    lost : str or None
        Why the flight stopped early: the plant left the model, or the controller could not
        answer (an estimate the observer found unhealthy is reset instead: ``resets``).
    wall_s, cpu_s : float
        Wall time and CPU time (this process) of the flight loop [s].
    rejected : dict
        Glide paths the controller or the observer refused, measurements the observer could
        not fuse (``measurement``) and the estimates published without one (``missing
        measurement``), the estimates the controller refused and answered with the safe
        command (``controller state``), by kind (and, navigating, position fixes).
    resets : int
        Times the observer's estimate was unhealthy and reset, as the observer node does
        (:class:`glider_estimator.health.GuardedFilter`): the flight goes on.
    nav : dict or None
        Navigating (3-D, ``navigation.enabled``): per-step arrays ``t``, ``pose`` (true
        north, east, down, roll, pitch, heading), ``position`` (estimated north, east),
        ``heading`` (estimated), ``heading_cmd``, ``turn`` (roll angle, rudder), ``current``
        (estimated north, east, valid) and ``true_current``; lists ``fixes`` (t, x, y),
        ``estimates`` (the navigator's DAC estimates), ``reached``, ``events``.
    """

    t: np.ndarray
    truth: np.ndarray
    estimate: np.ndarray
    command: np.ndarray
    covariance: Optional[np.ndarray]
    saturation: dict
    legs: List[tuple]
    modes: List[tuple]
    done: bool
    lost: Optional[str]
    wall_s: float
    cpu_s: float
    rejected: dict
    resets: int = 0
    nav: Optional[dict] = None

    @property
    def real_time_factor(self) -> float:
        """Simulated time / wall time of the loop (0 for a flight lost at its first step,
        which has no row)."""
        if not len(self.t):
            return 0.0
        return self.t[-1] / self.wall_s if self.wall_s > 0 else math.inf


def fly(flight: Flight, *, seed: Optional[int] = None, duration: Optional[float] = None,
        vehicle: Optional[Vehicle] = None, after: float = 0.0, out_dir=None,
        bag: Optional[str] = None, covariance: bool = False,
        on_measurement=None) -> FlightResult:
    """Fly ``flight`` in fast time (see the module docstring); deterministic per seed.

    Parameters
    ----------
    flight : Flight
    seed : int, optional
        The simulator's noise seed (default: the configured one).
    duration : float, optional
        Simulated time [s] (default: the simulator's ``duration``); a mission also ends
        the flight ``after`` seconds after it is done.
    vehicle : Vehicle, optional
        The vehicle file's vehicle for every core (default: each config's); the simulator
        applies its mismatch to it.
    out_dir : path, optional
        Write trajectory.csv and summary.json there.
    bag : path, optional
        Write an MCAP bag of the graph's topics to this file.
    covariance : bool
        Keep the estimate covariances in the result.
    on_measurement : callable, optional
        ``on_measurement(t_ns, name, values)`` for every sensor sample as it is measured,
        and ``(t_ns, 'position_fix', [x, variance])`` for every position fix (a campaign's
        metrics that need the sensor data, e.g. the Slocum dead reckoning).

    Raises
    ------
    ConfigError
        Without a duration, or when a core cannot be built on ``vehicle``.
    KeyboardInterrupt
        Interrupted: raised again once the outputs hold the flight so far (summary.json
        with ``interrupted: true``; the bag finished).
    """
    duration = flight.simulator.duration if duration is None else float(duration)
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError(f'duration must be > 0 s (got {duration})')
    sim = flight.simulator.build(vehicle=vehicle, seed=seed)
    rejected = {}

    def reject(kind, message=''):
        rejected[kind] = rejected.get(kind, 0) + 1
    # The observer node's health protocol: the same rejections, checks and resets.
    nav = flight.observer.build_navigator()
    guarded = flight.observer.build_guarded(vehicle=vehicle, on_reject=reject, nav=nav)
    obs = guarded.core
    ctl = flight.controller.build(vehicle=vehicle)
    steer = flight.controller.build_heading(vehicle=vehicle) if nav is not None else None
    assumed = obs.vehicle
    mission = flight.plan.build() if flight.plan is not None else None
    rp3 = flight.plan.rp3 if flight.plan is not None else math.nan
    lim = assumed.actuators
    b1, b3, b4 = lim.u1_max, lim.u3_max, lim.u4_max
    truth_feedback = flight.simulator.feedback == 'truth'
    writer = None
    if out_dir is not None:
        from glider_sim.trajectory import TrajectoryWriter
        writer = TrajectoryWriter(out_dir, flush_rows=1000, summary_period=1.0)
    recorder = _BagSink(bag, flight) if bag else None

    pending = []                            # the controller's next glide path (stamp, leg)
    legs = []

    def publish(leg, t_ns):
        """A new leg of the mission at ``t_ns``: recorded in ``legs``, its glide path to
        the observer at once and to the controller from the next step; True when it is the
        end (``done``)."""
        legs.append((t_ns / NS, leg[0], leg[1]))
        if leg[0] == 'surface':                 # the surface leg goes on at the climb angle
            return False
        pending[:] = [(t_ns, leg)]              # the controller's from the next state on
        if leg[0] in ('float', 'done'):         # at the surface: float there
            if recorder:
                recorder.glide_path(t_ns, 0.0, 0.0, rp3, mode=1)
            return leg[0] == 'done'
        if recorder:
            recorder.glide_path(t_ns, leg[2], leg[3], rp3)
        try:
            obs.set_glide(steady_glide(assumed, leg[2], speed=leg[3], rp3=rp3))
        except GliderError:
            rejected['observer glide path'] = rejected.get('observer glide path', 0) + 1
        return False

    def apply_path(leg):
        """The controller takes a leg's glide path (or floats)."""
        if leg[0] in ('float', 'done'):
            ctl.set_float()
            return
        try:
            ctl.set_glide_path(leg[2], leg[3], rp3)
            if steer is not None:
                steer.set_glide(leg[2], leg[3])
        except GliderError:
            rejected['controller glide path'] = rejected.get('controller glide path', 0) + 1

    n = int(round(duration * NS / sim.step_ns))
    T = np.full((n + 1, 11), math.nan)
    E = np.full((n + 1, 11), math.nan)
    U = np.full((n + 1, 3), math.nan)
    P = np.full((n + 1, 11, 11), math.nan) if covariance or writer else None
    if mission is not None:
        publish(mission.start(), 0)
    done_at = None
    after_ns = int(round(after * NS))
    end_ns = n * sim.step_ns
    lost = None
    modes = []
    mode_was = None
    mode = None
    u = np.zeros(3)
    hold = None
    waypoints = isinstance(mission, WaypointMission)
    if nav is not None:
        N = {key: np.full((n + 1, w), math.nan) for key, w in (
            ('pose', 6), ('position', 2), ('heading', 1), ('heading_cmd', 1), ('turn', 2),
            ('current', 3), ('true_current', 2))}
        nav_fixes = []
    turn = (0.0, 0.0)
    sample, measure, command = sim.sample, guarded.measurement, ctl.command
    # The nodes' checks of what a sensor message holds, in the frame the simulator stamps
    # it with (fast time's stamps are right and never repeated by construction): the
    # observer's, and the mission's of the depth.
    check = guarded.health.limits.measurement
    cfg_sim = flight.simulator
    frame = {name: cfg_sim.world_frame if SENSOR_FRAMES.get(name) == 'world' else
             cfg_sim.body_frame for name in SENSOR_QUANTITIES}
    if mission is not None:
        depth_limits = flight.plan.limits
        if vehicle is not None and vehicle is not flight.plan.vehicle:
            depth_limits = depth_limits.with_vehicle(vehicle)
    # The controller node's check of the state it answers (frame, physical ranges): one it
    # refuses gets the safe command, the mass hold kept, and a glide path waiting for its
    # step waits on for the next state it takes.
    state_limits = flight.controller.limits
    if vehicle is not None and vehicle is not flight.controller.vehicle:
        state_limits = state_limits.with_vehicle(vehicle)
    state_frame = cfg_sim.world_frame if truth_feedback else flight.observer.world_frame
    m = 0                                   # rows recorded
    start, cpu_start = time.perf_counter(), time.process_time()
    interrupted = None                      # the interrupt that stopped the flight
    try:
        while True:
            t_ns = sim.t_ns
            due = sim.sensors_due()
            incomplete = False
            try:
                for name in due:
                    values, variances = sample(name)
                    if recorder:
                        recorder.measurement(t_ns, name, values, variances)
                    if on_measurement is not None:
                        on_measurement(t_ns, name, values)
                    bad = check(name, SENSOR_QUANTITIES[name], frame[name], values, variances)
                    if bad is not None:     # refused before the filter (StepGate.refused)
                        reject(bad.kind)
                        incomplete = True
                    elif not measure(t_ns, name, values, variances):   # (the estimate checked)
                        incomplete = True
                    if mission is not None and name == 'depth' and done_at is None:
                        bad = depth_limits.measurement(name, SENSOR_QUANTITIES[name],
                                                       frame[name], values, variances)
                        if bad is not None:
                            reject(f'mission {bad.kind}')
                            continue
                        new = mission.update(float(values[0]))
                        if new is not None and publish(new, t_ns):
                            done_at = t_ns + after_ns
            except ValueError as exc:       # a sample or fix the observer cannot take at all
                lost = f'observer: {exc}'
                break
            if recorder:
                recorder.step(t_ns, len(due))
            found = sim.position_fix()
            if found is not None:
                guarded.add_fix((t_ns, *found))
                if on_measurement is not None:
                    on_measurement(t_ns, 'position_fix', np.array(found, dtype=float))
                if recorder:
                    recorder.fix(t_ns, *found)
                if nav is not None:
                    nav_fixes.append((t_ns / NS, found[0], found[1]))
            state = sim.state
            T[m] = state
            if recorder:
                recorder.truth(t_ns, state)
            if due:                                     # the step's (last) estimate, checked
                if incomplete:      # as the node's StepGate counts a refused measurement
                    reject('missing measurement')
                x, Px = guarded.estimate(t_ns)
                E[m] = x
                if P is not None:
                    P[m] = Px
                if nav is not None:
                    N['position'][m] = nav.step(t_ns, x)
                    N['heading'][m] = nav.heading if nav.heading is not None else math.nan
                    N['current'][m] = (*nav.current, nav.current_valid)
                    if steer is not None:
                        steer.set_current(nav.current, nav.current_valid)
                if recorder:            # (navigating, the odometry is the navigator's pose)
                    recorder.estimate(t_ns, x, Px, obs.velocity(),
                                      nav.pose() if nav is not None else None)
            if nav is not None:
                pos, _ = sim.pose()
                N['pose'][m] = (*pos, *sim.euler())
                N['true_current'][m] = sim.current_at(pos[2])
            m += 1
            if due or truth_feedback:                   # answered by one command stamped t
                feedback = state if truth_feedback else x
                refused = state_limits.state(state_frame, feedback,
                                             None if truth_feedback else Px)
                if refused is not None:
                    reject('controller state')
                    ctl.skip(t_ns)
                    u = SAFE_COMMAND
                else:
                    if pending and t_ns > pending[0][0]:    # the new leg's path
                        apply_path(pending.pop()[1])
                    try:
                        u, mode = command(t_ns, feedback)
                    except ValueError as exc:
                        lost = f'controller: {exc}'
                        break
                    if mode != mode_was:
                        modes.append((t_ns / NS, mode))
                        mode_was = mode
                hold = ctl.hold                 # the command's mass hold (floating), or None
                # Clipped to the limits, as the observer node does (np.clip's values, on floats).
                u1, u3, u4 = u.tolist()
                obs.set_input(t_ns, np.array([min(max(u1, -b1), b1), min(max(u3, -b3), b3),
                                              min(max(u4, -b4), b4)]), hold)
                U[m - 1] = u
                if steer is not None:
                    steer.active = mode in ('feedback', 'blend')
                    if refused or mode in ('off', 'float') or nav.heading is None:
                        turn = (0.0, 0.0)
                        N['heading_cmd'][m - 1] = math.nan
                    else:
                        out = steer.command(nav.heading, nav.heading_rate)
                        turn = (out.roll_angle, out.rudder)
                        N['heading_cmd'][m - 1] = out.heading_cmd
                    N['turn'][m - 1] = turn
                if recorder:
                    recorder.command(t_ns, u, hold)
            if waypoints and due and done_at is None:
                # The mission takes the step's navigation after the controller answered: its
                # course and legs reach the controller from the next step on.
                new = mission.navigate(t_ns, *nav.position, nav.fixes, nav.current,
                                       nav.current_valid, nav.position_var)
                steer.set_course(mission.course)
                if new is not None and publish(new, t_ns):
                    done_at = t_ns + after_ns
            if t_ns >= end_ns or (done_at is not None and t_ns >= done_at):
                break
            sim.set_command(u)
            sim.set_mass_hold(hold)
            if steer is not None:
                sim.set_turn(*turn)
            try:
                sim.advance()
            except PlantDivergedError as exc:           # the simulator node stops the run
                lost = str(exc)
                break
    except KeyboardInterrupt as exc:    # Ctrl-C (the CLI's SIGTERM too): what was flown is written
        interrupted = exc
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    t = np.arange(m) * (sim.step_ns / NS)
    result = FlightResult(t=t, truth=T[:m], estimate=E[:m], command=U[:m],
                          covariance=P[:m] if covariance else None,
                          saturation=dict(sim.saturation_counts), legs=legs, modes=modes,
                          done=bool(legs) and legs[-1][1] == 'done', lost=lost, wall_s=wall,
                          cpu_s=cpu, rejected=rejected, resets=guarded.health.resets)
    if nav is not None:
        result.nav = {key: value[:m] for key, value in N.items()}
        result.nav.update(t=t, fixes=nav_fixes, estimates=list(nav.estimates),
                          reached=list(mission.reached) if waypoints else [],
                          events=list(mission.events) if waypoints else [],
                          no_way=mission.no_way if waypoints else 0,
                          track_lost=steer.track_lost if steer is not None else 0)
    if writer is not None:
        for j in range(m):
            est = E[j] if not np.isnan(E[j, 0]) else None
            writer.row(j * sim.step_ns, T[j], est, P[j] if est is not None else None,
                       U[j] if not np.isnan(U[j, 0]) else None)
        writer.extra = {'wall_time': wall,
                        'real_time_factor': result.real_time_factor,
                        'mission': flight.mission, 'saturation_steps': result.saturation,
                        'lost': lost, 'observer_resets': result.resets, 'fast_time': True}
        if interrupted is not None:
            writer.extra['interrupted'] = True
        writer.close()
    if recorder:
        recorder.finish()
    if interrupted is not None:
        raise interrupted               # as it came (its signal: the CLI's exit status)
    return result


class _BagSink:
    """The graph's topics of a fast-time flight into an MCAP bag (glider_bag's writer,
    messages serialized with rclpy.serialization; log time = the stamp)."""

    def __init__(self, path, flight):
        from glider_msgs.msg import GlidePath, PositionFix, StepMeasurements
        from rclpy.serialization import serialize_message
        from rosgraph_msgs.msg import Clock

        from glider_bag.writer import BagWriter
        from glider_ros import conversions as conv
        from glider_ros.odometry import odometry_to_msg
        from glider_ros.qos import CLOCK_QOS, DATA_QOS, LATCHED_QOS
        self.conv, self.serialize, self.odometry = conv, serialize_message, odometry_to_msg
        self.Clock, self.Step, self.Fix, self.Path = Clock, StepMeasurements, PositionFix, \
            GlidePath
        self.sim, self.obs, self.ctl = flight.simulator, flight.observer, flight.controller
        self.writer = BagWriter(str(path))
        ns = '/glider/'
        topics = [('/clock', 'rosgraph_msgs/msg/Clock', CLOCK_QOS),
                  (ns + 'lockstep/step', 'glider_msgs/msg/StepMeasurements', DATA_QOS),
                  (ns + 'sensors/position_fix', 'glider_msgs/msg/PositionFix', DATA_QOS),
                  (ns + 'truth/state', 'glider_msgs/msg/GliderState', DATA_QOS),
                  (ns + 'estimate/state', 'glider_msgs/msg/GliderState', DATA_QOS),
                  (ns + 'estimate/velocity', 'geometry_msgs/msg/TwistWithCovarianceStamped',
                   DATA_QOS),
                  (ns + 'estimate/odometry', 'nav_msgs/msg/Odometry', DATA_QOS),
                  (ns + 'control/command', 'glider_msgs/msg/ActuatorCommand', DATA_QOS),
                  (ns + 'control/glide_path', 'glider_msgs/msg/GlidePath', LATCHED_QOS)]
        for name, (cls, _, _) in conv.SENSOR_MESSAGES.items():
            topics.append((ns + f'sensors/{name}',
                           f'glider_msgs/msg/{cls.__name__}', DATA_QOS))
        for topic, type_name, qos in topics:
            self.writer.add_topic(topic, type_name, [qos])
        self.ns = ns
        self._clock = None

    def _write(self, topic, msg, t_ns):
        self.writer.write(topic, self.serialize(msg), t_ns)

    def _tick(self, t_ns):
        if self._clock != t_ns:
            self._clock = t_ns
            self._write('/clock', self.Clock(clock=self.conv.ns_to_time(t_ns)), t_ns)

    def measurement(self, t_ns, name, values, variances):
        self._tick(t_ns)
        frame = self.sim.world_frame if name == 'depth' else self.sim.body_frame
        self._write(self.ns + f'sensors/{name}',
                    self.conv.measurement_to_msg(name, values, variances, t_ns, frame), t_ns)

    def step(self, t_ns, count):
        self._tick(t_ns)
        if count and self.sim.feedback == 'estimate':
            msg = self.Step(measurements=count)
            msg.header.stamp = self.conv.ns_to_time(t_ns)
            self._write(self.ns + 'lockstep/step', msg, t_ns)

    def fix(self, t_ns, x, *rest):
        if len(rest) == 2:
            y, var = rest
            msg = self.Fix(x=float(x), y=float(y), variance=float(var), variance_y=float(var))
        else:
            var, = rest
            msg = self.Fix(x=float(x), variance=float(var))
        msg.header.stamp, msg.header.frame_id = self.conv.ns_to_time(t_ns), self.sim.world_frame
        self._write(self.ns + 'sensors/position_fix', msg, t_ns)

    def truth(self, t_ns, s):
        self._write(self.ns + 'truth/state',
                    self.conv.state_to_msg(s, t_ns, self.sim.world_frame), t_ns)

    def estimate(self, t_ns, x, P, velocity, horizontal=None):
        self._write(self.ns + 'estimate/state',
                    self.conv.state_to_msg(x, t_ns, self.obs.world_frame, P), t_ns)
        v, Pv = velocity
        self._write(self.ns + 'estimate/velocity',
                    self.conv.velocity_to_msg(v, Pv, t_ns, self.obs.body_frame), t_ns)
        self._write(self.ns + 'estimate/odometry', self.odometry(
            x, P, v, Pv, t_ns, self.obs.world_frame, self.obs.body_frame, horizontal), t_ns)

    def command(self, t_ns, u, hold=None):
        self._write(self.ns + 'control/command',
                    self.conv.command_to_msg(u, t_ns, self.ctl.body_frame, hold=hold), t_ns)

    def glide_path(self, t_ns, xi, v, rp3, mode=0):
        msg = self.conv.glide_path_to_msg(xi, v, rp3, t_ns)
        msg.mode = mode
        self._write(self.ns + 'control/glide_path', msg, t_ns)

    def finish(self):
        return self.writer.finish()
