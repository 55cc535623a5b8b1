"""Input validation at one boundary, shared by the nodes (no rclpy).

Every message a node takes goes through these checks in its message -> array step, before
anything reaches a core:

- **values**: finite, variances > 0, and within the physical bounds of the vehicle file
  (:class:`~glider_dynamics.vehicle.Envelope`: depth range, speed range; actuator limits:
  moving-mass travel, ballast range), each range widened by ``validation.margin`` of its
  width for measurement noise (:class:`InputLimits`);
- **stamps**: within a window of the node's clock (simulated time under ``use_sim_time``:
  /clock), no more than ``validation.max_future`` ahead and ``validation.max_age`` behind;
  a stamp older than the node's start (late-joiner history of a restarted node) is ignored,
  not fused (:class:`StampWindow`);
- **duplicates**: a second message of one source with the stamp of the last one is
  rejected, the first kept (:class:`DuplicateStamps`);
- **frames**: ``header.frame_id`` is the REP-105 frame the simulator uses for that input
  (``map_ned`` for depth, fixes and states, ``base_link_frd`` for the body sensors and
  commands; the ``world_frame`` and ``body_frame`` parameters);
- **glide paths**: one validator for the observer and the controller
  (:func:`glide_path_equilibrium`): speed in the envelope, r_p3 within its travel, the
  glide feasible (condition (41)) and inside the actuator limits.

Every numeric failure (``OverflowError``, ``LinAlgError``, non-finite results) is a
:class:`RejectedInput` (a ``ValueError``), never an exception out of a callback
(:func:`numeric`). A check returns None or a :class:`Rejection` (kind and one-line message)
for the node to count and log; the parameters are in :data:`VALIDATION_SCHEMA`, read into
each node's config by :meth:`InputLimits.from_reader`.
"""

import collections
import contextlib
import dataclasses
import functools
import math
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from glider_ros.config import Param, ParameterReader, non_negative, time_span

NS = 1_000_000_000

VALIDATION_SCHEMA = (
    Param('validation.max_future', 0.5, 'inputs stamped more than this ahead of the node '
          "clock are rejected [s] (at least a few steps: /clock and the data race)",
          time_span),
    Param('validation.max_age', 5.0, 'inputs stamped more than this behind the node clock '
          'are rejected [s]; older than the node start: ignored as late-joiner history',
          time_span),
    Param('validation.margin', 0.1, 'measured values may lie beyond the physical ranges by '
          'this fraction of each range (noise)', non_negative),
)

#: The frame of each sensor's messages: ``world`` (map_ned) or ``body`` (base_link_frd).
SENSOR_FRAMES = {'depth': 'world', 'density': 'world'}
#: The measured quantity of each value of a sensor's message (names of InputLimits.ranges).
SENSOR_QUANTITIES = {'pitch': ('theta',), 'moving_mass': ('rp1', 'rp3'), 'ballast': ('mb',),
                     'depth': ('z',), 'heading': ('heading',), 'roll': ('roll',)}
#: The sensors of the planar model, in their fusing order (the 3-D simulator adds heading
#: and roll).
PLANAR_SENSORS = ('pitch', 'moving_mass', 'ballast', 'depth')
#: States held unwrapped: the pitch of a vehicle that loops goes on past +-pi, as the model's
#: does (the attitude of theta and theta + 2 pi is the same). A state or an estimate has no
#: range on them (:attr:`InputLimits.state_ranges`); their sensors read them wrapped to
#: +-pi, and a measurement is checked against the range.
UNWRAPPED_STATES = frozenset(('theta',))
#: Standard deviations by which a measured or estimated value may lie beyond its physical
#: range (a Gaussian lies beyond 5 sigma once in 1.7 million samples).
NOISE_SIGMAS = 5.0
#: Errors of numerical code that are a rejection of the input that caused them.
NUMERIC_ERRORS = (ArithmeticError, np.linalg.LinAlgError, ValueError)


class RejectedInput(ValueError):
    """An input failed validation; ``kind`` names the check (``'glide path'``, ...)."""

    def __init__(self, message: str, kind: str = 'input'):
        super().__init__(message)
        self.kind = kind


@dataclasses.dataclass(frozen=True)
class Rejection:
    """A failed check: ``kind`` (the count's key) and a one-line ``message``. ``ignore``:
    not an error (late-joiner history), counted apart from the rejections. ``arrived``: a
    measurement refused for what it holds (or that could not be read) whose stamp is one
    the node takes: a lockstep observer counts it as arrived for its step
    (:meth:`glider_estimator.lockstep.StepGate.refused`), as nothing else of that sensor
    and stamp will come."""

    kind: str
    message: str
    ignore: bool = False
    arrived: bool = False


@contextlib.contextmanager
def numeric(what: str, kind: str = 'input'):
    """Turn any numeric failure inside the block (``OverflowError``, ``LinAlgError``, a
    ``ValueError`` of scipy on non-finite input, ...) into :class:`RejectedInput` naming
    ``what``. Results that are merely non-finite are the caller's to check."""
    try:
        yield
    except RejectedInput:
        raise
    except NUMERIC_ERRORS as exc:
        raise RejectedInput(f'{what}: {type(exc).__name__}: {exc}', kind) from exc


def all_finite(values) -> bool:
    """True when every entry of ``values`` is a finite number."""
    try:
        return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))
    except (TypeError, ValueError):
        return False


# -- bounds -------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class InputLimits:
    """The bounds and window a node checks its inputs against (see the module docstring).

    Attributes
    ----------
    max_future_ns, max_age_ns : int
        Stamp window about the node's clock [ns]; 0 turns that side off.
    margin : float
        Fraction of each physical range that measurements may lie beyond it.
    body_frame, world_frame : str
        Expected ``frame_id`` of body-frame and world-frame inputs.
    ranges : dict
        ``{state name: (low, high)}`` of the measured quantities, margin included [SI].
    speed_max : float
        Largest glide speed of the vehicle's envelope [m/s] (glide paths: no margin).
    """

    max_future_ns: int = NS // 2
    max_age_ns: int = 5 * NS
    margin: float = 0.1
    body_frame: str = 'base_link_frd'
    world_frame: str = 'map_ned'
    ranges: Dict[str, Tuple[float, float]] = dataclasses.field(default_factory=dict)
    speed_max: float = math.inf

    @classmethod
    def for_vehicle(cls, vehicle, max_future: float = 0.5, max_age: float = 5.0,
                    margin: float = 0.1, body_frame: str = 'base_link_frd',
                    world_frame: str = 'map_ned') -> 'InputLimits':
        """The limits of ``vehicle`` (its envelope and actuator limits); times in [s]."""
        lim, env = vehicle.actuators, vehicle.envelope
        raw = {'z': (0.0, env.depth_max), 'theta': (-math.pi, math.pi),
               'rp1': (lim.rp1_min, lim.rp1_max), 'rp3': (lim.rp3_min, lim.rp3_max),
               'mb': (lim.mb_min, lim.mb_max), 'speed': (0.0, env.speed_max),
               'roll': (-math.pi, math.pi)}
        ranges = {k: (lo - margin * (hi - lo), hi + margin * (hi - lo))
                  for k, (lo, hi) in raw.items()}
        return cls(max_future_ns=int(round(max_future * NS)), max_age_ns=int(round(max_age * NS)),
                   margin=float(margin), body_frame=body_frame, world_frame=world_frame,
                   ranges=ranges, speed_max=env.speed_max)

    @classmethod
    def from_reader(cls, reader: ParameterReader, vehicle, body_frame: str = 'base_link_frd',
                    world_frame: str = 'map_ned') -> 'InputLimits':
        """The limits from the ``validation.*`` parameters of a config's reader (its schema
        includes :data:`VALIDATION_SCHEMA`) and the vehicle."""
        return cls.for_vehicle(vehicle, reader['validation.max_future'],
                               reader['validation.max_age'], reader['validation.margin'],
                               body_frame, world_frame)

    @functools.cached_property
    def state_ranges(self) -> Dict[str, Tuple[float, float]]:
        """The ranges of a state or an estimate: :attr:`ranges` but the unwrapped angles
        (:data:`UNWRAPPED_STATES`); computed once (the controller checks every state)."""
        return {k: v for k, v in self.ranges.items() if k not in UNWRAPPED_STATES}

    def with_vehicle(self, vehicle) -> 'InputLimits':
        """These settings (window, margin, frames) with the ranges of another ``vehicle``."""
        own = InputLimits.for_vehicle(vehicle, margin=self.margin)
        return dataclasses.replace(self, ranges=own.ranges, speed_max=own.speed_max)

    # -- checks ---------------------------------------------------------------------------
    def frame(self, what: str, frame_id: str, expected: str) -> Optional[Rejection]:
        """A :class:`Rejection` (kind ``frame``) when ``frame_id`` is not ``expected``."""
        if frame_id != expected:
            return Rejection('frame', f'{what} in frame {frame_id!r}, expected {expected!r}')
        return None

    def sensor_frame(self, sensor: str) -> str:
        """The expected frame of ``sensor``'s messages."""
        return self.world_frame if SENSOR_FRAMES.get(sensor) == 'world' else self.body_frame

    def in_range(self, what: str, names: Sequence[str], values,
                 stds: Optional[Sequence[float]] = None,
                 ranges: Optional[Dict[str, Tuple[float, float]]] = None
                 ) -> Optional[Rejection]:
        """A :class:`Rejection` (kind ``out of range``) for the first value outside its
        range, widened by :data:`NOISE_SIGMAS` times the value's standard deviation ``stds``
        when given (a noisy measurement, or an estimate, of a quantity at the end of its
        range lies beyond it half of the time: the Slocum's r_p3 travels 2 mm against a
        1 mm sensor noise); names without a range are only checked to be finite.
        ``ranges`` replaces :attr:`ranges` (a state's: :attr:`state_ranges`)."""
        ranges = self.ranges if ranges is None else ranges
        for k, (name, value) in enumerate(zip(names, values)):
            value = float(value)
            if not math.isfinite(value):
                return Rejection('measurement', f'{what}: {name}={value} is not finite')
            bounds = ranges.get(name)
            if bounds is None:
                continue
            lo, hi = bounds
            if stds is not None:
                widen = NOISE_SIGMAS * float(stds[k])
                lo, hi = lo - widen, hi + widen
            if not lo <= value <= hi:
                noise = '' if stds is None else f' (+- {NOISE_SIGMAS:g} sigma)'
                return Rejection('out of range', f'{what}: {name}={value:.6g} outside the '
                                 f'physical range [{bounds[0]:.6g}, {bounds[1]:.6g}]{noise} '
                                 'of the vehicle file')
        return None

    def measurement(self, sensor: str, names: Sequence[str], frame_id: str, values,
                    variances) -> Optional[Rejection]:
        """Frame, finite values in their ranges, finite variances > 0 of one sensor
        message (``names``: the measured state of each value)."""
        if self._measurement_ok(sensor, names, frame_id, values, variances):
            return None
        bad = self.frame(sensor, frame_id, self.sensor_frame(sensor))
        if bad:
            return bad
        variances = [float(v) for v in variances]
        if not all(math.isfinite(v) and v > 0.0 for v in variances):
            return Rejection('measurement', f'{sensor}: variance must be finite and > 0 '
                                            f'(got {variances})')
        return self.in_range(sensor, names, values, [math.sqrt(v) for v in variances])

    def _measurement_ok(self, sensor, names, frame_id, values, variances) -> bool:
        """True when :meth:`measurement` finds nothing: the same checks in one pass, for
        the sensor messages of every step (its itemised checks then name a problem)."""
        if frame_id != self.sensor_frame(sensor):
            return False
        ranges = self.ranges
        for name, value, var in zip(names, values, variances):
            value, var = float(value), float(var)
            if not (0.0 < var < math.inf and -math.inf < value < math.inf):
                return False
            bounds = ranges.get(name)
            if bounds is not None:
                widen = NOISE_SIGMAS * math.sqrt(var)
                if not bounds[0] - widen <= value <= bounds[1] + widen:
                    return False
        return len(names) == len(values) == len(variances)

    def state(self, frame_id: str, s, P=None) -> Optional[Rejection]:
        """Frame and physical bounds of a GliderState (11 entries: x, z, theta, omega2, v1,
        v3, rp1, rp3, pp1, pp3, mb), speed included, the pitch unwrapped (no range); an
        estimate's covariance ``P`` (its diagonal, variances [unit^2], must be >= 0) widens
        the bounds as in :meth:`in_range`."""
        bad = self.frame('state', frame_id, self.world_frame)
        if bad:
            return bad
        s = [float(v) for v in s]
        if not all(math.isfinite(v) for v in s):
            return Rejection('state', f'state has non-finite values: {s}')
        names = ('x', 'z', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'rp3', 'pp1', 'pp3', 'mb')
        stds = None
        if P is not None:
            variances = [float(P[k][k]) for k in range(len(names))]
            negative = [f'{n}={v:.6g}' for n, v in zip(names, variances) if not v >= 0.0]
            if negative:
                return Rejection('state', 'state: covariance has negative variances '
                                          f'({", ".join(negative)})')
            stds = [math.sqrt(v) for v in variances]
        bad = self.in_range('state', names, s, stds, self.state_ranges)
        if bad:
            return Rejection('state', bad.message)
        speed = math.hypot(s[4], s[5])
        top = self.ranges.get('speed', (0.0, math.inf))[1]
        if not speed <= top:
            return Rejection('state', f'state: speed {speed:.6g} m/s above the vehicle\'s '
                                      f'{top:.6g} m/s')
        return None


# -- glide paths ----------------------------------------------------------------------------
def glide_path_equilibrium(vehicle, xi: float, speed: float, rp3: Optional[float],
                           limits: Optional[InputLimits] = None):
    """The steady glide of a commanded path, validated: the one glide-path check of the
    observer and the controller.

    Parameters
    ----------
    vehicle : Vehicle
    xi : float
        Glide angle [rad], |xi| < pi/2.
    speed : float
        Speed [m/s], in (0, envelope.speed_max].
    rp3 : float or None
        Vertical moving-mass position [m] within its travel (None or NaN: nominal).
    limits : InputLimits, optional
        For the speed bound (default: the vehicle's envelope).

    Returns
    -------
    GlideEquilibrium

    Raises
    ------
    RejectedInput
        Naming the failed check: a non-finite value, a speed or r_p3 outside its range,
        condition (41), the actuator limits, or a numeric failure.
    """
    from glider_dynamics import GliderError, steady_glide
    lim = vehicle.actuators
    speed_max = vehicle.envelope.speed_max if limits is None else limits.speed_max
    if rp3 is not None and math.isnan(rp3):
        rp3 = None
    values = [xi, speed] + ([] if rp3 is None else [rp3])
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
        raise RejectedInput(f'glide path has non-finite values: {values}', 'glide path')
    if not abs(xi) < math.pi / 2:
        raise RejectedInput(f'glide angle {math.degrees(xi):.6g} deg: must lie strictly '
                            'between -90 and 90 deg', 'glide path')
    if not 0.0 < speed <= speed_max:
        raise RejectedInput(f'speed {speed:.6g} m/s outside (0, {speed_max:g}] m/s (the '
                            "vehicle's envelope.speed_max)", 'glide path')
    if not speed * speed > 0.0:
        raise RejectedInput(f'speed {speed:.6g} m/s: its square underflows to 0, and the '
                            'linearization is undefined at zero speed', 'glide path')
    if rp3 is not None and not lim.rp3_min <= rp3 <= lim.rp3_max:
        raise RejectedInput(f'rp3 {rp3:.6g} m outside the travel [{lim.rp3_min}, '
                            f'{lim.rp3_max}] m', 'glide path')
    with numeric('glide path', 'glide path'):
        try:
            eq = steady_glide(vehicle, xi, speed=speed, rp3=rp3)
        except GliderError as exc:
            raise RejectedInput(str(exc), 'glide path') from exc
    fields = dataclasses.astuple(eq)
    if not all_finite(fields):
        raise RejectedInput(f'glide path: the equilibrium is not finite ({eq})', 'glide path')
    bad = eq.limit_violations(vehicle)
    if bad:
        raise RejectedInput('glide path outside the actuator limits: ' + '; '.join(bad),
                            'glide path')
    return eq


# -- stamps ---------------------------------------------------------------------------------
#: The kind of :class:`StampWindow`'s rejection of a stamp that came before the clock ran.
BEFORE_CLOCK = 'before clock'


class StampWindow:
    """Stamps within a window of the node's clock; late-joiner history is ignored.

    ``check(t_ns, now_ns)`` with ``now_ns`` the node's clock (0 under ``use_sim_time``
    before /clock is heard):

    - clock not running yet (``now_ns <= 0``): stamps up to ``max_future`` are taken (a
      run starts at 0); later ones are ignored (``before clock``: the history a restarted
      node receives before its first /clock, which cannot be told from a future stamp);
    - ahead of the clock by more than ``max_future``: rejected (``future stamp``);
    - older than the node's start (the clock at the first check with a running clock, or
      the earliest stamp taken before it ran: a node that took the run's first step before
      its first /clock was there from the start): ignored (``history``: what a restarted
      node receives of its topics' transient-local history once its clock runs); with
      ``all_history`` False only when it is also behind the clock by more than ``max_age``
      (a node whose inputs may lag its clock from the start);
    - else behind the clock by more than ``max_age``: rejected (``old stamp``).

    A side of the window whose bound is 0 is not checked.
    """

    def __init__(self, max_future_ns: int, max_age_ns: int, all_history: bool = True):
        self.max_future_ns = int(max_future_ns)
        self.max_age_ns = int(max_age_ns)
        self.all_history = bool(all_history)
        self.start_ns: Optional[int] = None
        self._early_ns: Optional[int] = None    # the earliest stamp taken before the clock ran

    def before_start(self, t_ns: int) -> bool:
        """True when ``t_ns`` is before the node's start (known once its clock ran): what a
        node with ``all_history`` False takes of a restarted node's history."""
        return self.start_ns is not None and t_ns < self.start_ns

    def check(self, what: str, t_ns: int, now_ns: int) -> Optional[Rejection]:
        """None when ``t_ns`` is inside the window, else a :class:`Rejection`."""
        if now_ns <= 0:
            if self.max_future_ns and t_ns > self.max_future_ns:
                return Rejection(BEFORE_CLOCK, f'{what} stamped {t_ns / NS:.3f} s before '
                                 "the node's clock runs (no /clock yet): held until it runs, "
                                 'then taken or ignored as late-joiner history', ignore=True)
            if self.start_ns is None and (self._early_ns is None or t_ns < self._early_ns):
                self._early_ns = t_ns
            return None
        if self.start_ns is None:
            # The early stamps count only when the clock starts near them (a node of the
            # run's first step), not for a restarted node's history of a young run.
            early = self._early_ns
            self.start_ns = now_ns if early is None or now_ns - early > max(
                self.max_future_ns, 0) else min(now_ns, early)
        if self.max_future_ns and t_ns > now_ns + self.max_future_ns:
            return Rejection('future stamp', f'{what} stamped {t_ns / NS:.3f} s is '
                             f'{(t_ns - now_ns) / NS:.3f} s ahead of the clock '
                             f'({now_ns / NS:.3f} s; at most {self.max_future_ns / NS:g} s)')
        if t_ns < self.start_ns and (self.all_history or (
                self.max_age_ns and t_ns < now_ns - self.max_age_ns)):
            return Rejection('history', f'{what} stamped {t_ns / NS:.3f} s, before this '
                             f'node started ({self.start_ns / NS:.3f} s): late-joiner '
                             'history', ignore=True)
        if self.max_age_ns and t_ns < now_ns - self.max_age_ns:
            return Rejection('old stamp', f'{what} stamped {t_ns / NS:.3f} s is '
                             f'{(now_ns - t_ns) / NS:.3f} s behind the clock '
                             f'({now_ns / NS:.3f} s; at most {self.max_age_ns / NS:g} s)')
        return None


class ClockWait:
    """The inputs that came before the node's clock ran (:data:`BEFORE_CLOCK`), the newest
    ``depth`` of them, kept to be judged again once it runs.

    rclpy's time source takes /clock best effort: a tick sent before the node's subscription
    matched is lost, so a lockstep step's inputs (reliable) can come before the node's
    clock runs. Taken again once the clock runs, they are inside the window (the clock
    started at their step) or late-joiner history (a restarted node's clock starts later).
    """

    def __init__(self, depth: int = 64):
        self._held: collections.deque = collections.deque(maxlen=int(depth))

    def keep(self, rejection: Optional[Rejection], callback: Callable[..., Any],
             *args) -> Optional[Rejection]:
        """Hold ``callback(*args)`` when ``rejection`` is :data:`BEFORE_CLOCK`; returns
        ``rejection`` (so that it is counted as before)."""
        if rejection is not None and rejection.kind == BEFORE_CLOCK:
            self._held.append((callback, args))
        return rejection

    def __len__(self) -> int:
        return len(self._held)

    def release(self) -> List[Tuple[Callable[..., Any], tuple]]:
        """The held ``(callback, args)`` in arrival order; none are held after."""
        held = list(self._held)
        self._held.clear()
        return held


def absurd_command(actuators, u, hold, factor: float) -> Optional[Rejection]:
    """A ``command`` :class:`Rejection` for a command no controller of the vehicle gives:
    ``u`` (u1, u3, u4) [N, N, kg/s] beyond ``factor`` times the actuator limits, or a mass
    ``hold`` (rp1, rp3) [m] (None: no hold) beyond ``factor`` times the moving mass's
    travel; None for a command within them. The simulator and the observer judge a command
    by it before its stamp (a hold of 1e6 m ended the simulated run, and took the
    observer's model of the mass out of its travel)."""
    lim = actuators
    bounds = np.array([lim.u1_max, lim.u3_max, lim.u4_max])
    if np.any(np.abs(np.asarray(u, dtype=float)) > bounds * factor):
        return Rejection('command', f'absurd command {np.asarray(u, dtype=float).tolist()} '
                                    f'(more than {factor:g} x the limits)')
    if hold is not None and (
            abs(hold[0]) > factor * max(abs(lim.rp1_min), abs(lim.rp1_max))
            or abs(hold[1]) > factor * max(abs(lim.rp3_min), abs(lim.rp3_max))):
        return Rejection('command', f'absurd mass hold {list(hold)} (more than {factor:g} x '
                                    'the travel)')
    return None


def hold_in_travel(vehicle, hold) -> Tuple[float, float]:
    """The mass hold ``(rp1, rp3)`` [m] within the vehicle's travel (``rp1_min`` to
    ``rp1_max``, ``rp3_min`` to ``rp3_max``), as its servo holds it: a servo cannot drive the
    mass beyond its stops (a target of 1e6 m drove the simulated plant out of the model).
    The simulator flies a hold so, and the observer models it so.

    Raises
    ------
    ValueError
        If ``hold`` is not two finite numbers.
    """
    rp1, rp3 = (float(v) for v in hold)
    if not (math.isfinite(rp1) and math.isfinite(rp3)):
        raise ValueError(f'a mass hold must be two finite numbers (got {rp1}, {rp3})')
    lim = vehicle.actuators
    return min(max(rp1, lim.rp1_min), lim.rp1_max), min(max(rp3, lim.rp3_min), lim.rp3_max)


def not_finite(sensor: str, values, variances) -> Optional[Rejection]:
    """A ``measurement`` :class:`Rejection` for a non-finite value, or a variance that is not
    finite and > 0, of one sensor message."""
    if not all(map(math.isfinite, values)):
        return Rejection('measurement', f'{sensor}: non-finite value '
                                        f'{[float(v) for v in values]}')
    if not all(math.isfinite(v) and v > 0.0 for v in variances):
        return Rejection('measurement', f'{sensor}: variance must be finite and > 0 '
                                        f'(got {[float(v) for v in variances]})')
    return None


def _same_content(a: Optional[tuple], b: Optional[tuple]) -> bool:
    """``a == b`` for nested tuples of numbers, where NaN equals NaN (a message refused for
    a NaN and sent again is the same message)."""
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same_content(x, y) for x, y in zip(a, b))
    return a == b or (a != a and b != b)


class DuplicateStamps:
    """The first message judged of each source's last stamp: a second message with that
    stamp is a ``duplicate`` (the first message is kept: a duplicate never replaces it,
    whether the first was taken or refused, so a lockstep step counts one message per
    sensor). The same stamp with the same content is a ``repeat`` (a lockstep step asked
    again after a stall): ignored, not an error, and counted when it first came."""

    def __init__(self):
        self._last: Dict[str, Tuple[int, Optional[tuple], bool]] = {}
        self._stray: Dict[str, Tuple[int, tuple]] = {}

    def check(self, source: str, t_ns: int, content: Optional[tuple] = None
              ) -> Optional[Rejection]:
        """A :class:`Rejection` when ``t_ns`` is the last stamp judged from ``source``: kind
        ``repeat`` (ignored) when ``content`` is given and equals that message's (NaN equal
        to NaN), else ``duplicate``."""
        last = self._last.get(source)
        if last is None or last[0] != t_ns:
            return None
        if content is not None and _same_content(content, last[1]):
            return self._repeat(source, t_ns, last[2])
        return Rejection('duplicate', f'{source} stamped {t_ns / NS:.3f} s again: the '
                                      'first one is kept')

    @staticmethod
    def _repeat(source, t_ns, refused):
        before = ', refused before' if refused else ''
        return Rejection('repeat', f'{source} stamped {t_ns / NS:.3f} s again, the same '
                                   f'message{before} (a step asked again)', ignore=True)

    def taken(self, source: str, t_ns: int, content: Optional[tuple] = None,
              refused: bool = False):
        """``source``'s message stamped ``t_ns`` (with ``content``) passed every check, or
        (``refused``) was refused for what it holds."""
        self._last[source] = (t_ns, content, refused)

    def stray(self, source: str, t_ns: int, content: tuple):
        """``source``'s message stamped ``t_ns`` outside the window was refused for what it
        holds: it takes no stamp (the message the stamp's step will bring is judged as the
        first), and the same message again while its stamp is still outside is a repeat
        (:meth:`stray_again`)."""
        self._stray[source] = (t_ns, content)

    def stray_again(self, source: str, t_ns: int, content: tuple) -> Optional[Rejection]:
        """A ``repeat`` (ignored) when this is the last :meth:`stray` message of
        ``source``."""
        stray = self._stray.get(source)
        if stray is not None and stray[0] == t_ns and _same_content(content, stray[1]):
            return self._repeat(source, t_ns, True)
        return None

    def forget(self, before: Optional[int] = None):
        """Start afresh (after a re-initialisation): every record, or those stamped before
        ``before`` [ns] (the records of the step being fused stay, so that the step asked
        again is still known)."""
        if before is None:
            self._last.clear()
            self._stray.clear()
            return
        for records in (self._last, self._stray):
            for source in [k for k, v in records.items() if v[0] < before]:
                del records[source]


class InputGuard:
    """The checks of one node's inputs: repeats, the stamp window, then frame and values,
    then duplicates (a measurement's non-finite values are judged whatever its stamp). The
    first message of a sensor's stamp is judged, taken or refused for what it holds; the
    same message again is a ``repeat``; another good one a ``duplicate``, and another bad
    one is refused for what it holds but is not ``arrived`` (its stamp had its message).

    Parameters
    ----------
    limits : InputLimits
    all_history : bool
        Ignore every input older than the node's start (see :class:`StampWindow`).
    """

    def __init__(self, limits: InputLimits, all_history: bool = True):
        self.limits = limits
        self.window = StampWindow(limits.max_future_ns, limits.max_age_ns, all_history)
        self.duplicates = DuplicateStamps()

    def measurement(self, sensor: str, names: Sequence[str], frame_id: str, t_ns: int,
                    values, variances, now_ns: int) -> Optional[Rejection]:
        """Check one sensor message (``names``: the measured quantity of each value): a
        repeat of the sensor's last stamp; a non-finite value or variance, whatever the
        stamp (as a command's content is judged before its stamp); the window; frame and
        ranges; a duplicate. A refusal for what the message holds is ``arrived`` when the
        stamp is inside the window and had no message of the sensor before."""
        def refusal(in_window):
            bad = not_finite(sensor, values, variances)
            if bad is None and in_window:
                bad = self.limits.measurement(sensor, names, frame_id, values, variances)
            return bad
        return self._judge(sensor, t_ns, (frame_id, tuple(values), tuple(variances)),
                           now_ns, refusal)

    def unreadable(self, sensor: str, kind: str, message: str, t_ns: int,
                   now_ns: int) -> Rejection:
        """A message of ``sensor`` stamped ``t_ns`` that could not be read into a
        measurement (``message`` says why; a standard message's conversion failed): a
        ``repeat`` of the sensor's last stamp, else a rejection of ``kind``, ``arrived`` as
        a refusal in :meth:`measurement` is."""
        return self._judge(sensor, t_ns, ('unreadable', message), now_ns,
                           lambda in_window: Rejection(kind, message))

    def _judge(self, sensor: str, t_ns: int, content: tuple, now_ns: int,
               refusal: Callable[[bool], Optional[Rejection]]) -> Optional[Rejection]:
        """The rule of :meth:`measurement` for one message of ``sensor`` with ``content``;
        ``refusal(in_window)`` is what the message holds wrong (None: nothing), the frame
        and ranges judged only with its stamp inside the window."""
        second = self.duplicates.check(sensor, t_ns, content)
        if second is not None and second.ignore:
            return second                               # a repeat
        window = self.window.check(sensor, t_ns, now_ns)
        if window is not None and window.kind == BEFORE_CLOCK:
            return window                               # held, judged when the clock runs
        if window is not None and second is None:
            again = self.duplicates.stray_again(sensor, t_ns, content)
            if again is not None:
                return again
        bad = refusal(window is None)
        if bad is None and window is not None:
            return window                               # not taken: history, old, future
        if second is not None:
            return second if bad is None else bad       # the first one is kept
        if window is not None:                          # refused, and a stray stamp
            self.duplicates.stray(sensor, t_ns, content)
            return bad
        self.duplicates.taken(sensor, t_ns, content, refused=bad is not None)
        return None if bad is None else dataclasses.replace(bad, arrived=True)

    def stamped(self, what: str, frame_id: Optional[str], expected: Optional[str], t_ns: int,
                now_ns: int, source: Optional[str] = None) -> Optional[Rejection]:
        """Window and frame (when ``expected`` is given) of any stamped input; with a
        ``source``, duplicates too."""
        bad = self.window.check(what, t_ns, now_ns)
        if bad is None and expected is not None:
            bad = self.limits.frame(what, frame_id, expected)
        if bad is None and source is not None:
            bad = self.duplicates.check(source, t_ns)
            if bad is None:
                self.duplicates.taken(source, t_ns)
        return bad
