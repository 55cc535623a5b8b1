"""Yo (sawtooth) missions: dive to a depth, climb, repeat; ROS-free.

A plan is a plain mapping (a YAML file or the mission node's parameters)::

    dive_angle: -30.0     # [deg], < 0
    climb_angle: 30.0     # [deg], > 0
    speed: 0.3            # [m/s]
    rp3: .nan             # [m] NaN: the vehicle's nominal
    top_depth: 2.0        # [m] turn to dive here
    bottom_depth: 30.0    # [m] turn to climb here
    yos: 3                # number of dive-climb cycles, >= 1
    surface: true         # after the last climb, go on up to surface_depth (GPS fix)
    surface_depth: 0.3    # [m]

Run ``python -m glider_control.mission PLAN.yaml [--vehicle FILE]`` to check a plan (a yo
plan, or a waypoint plan of :mod:`glider_control.waypoints`): it prints the legs, or one
line naming the problem and exits with code 2.
"""

import dataclasses
import math
import sys

import yaml

from glider_dynamics import GliderError, steady_glide


class MissionPlanError(ValueError):
    """A yo plan is invalid (the message names the field)."""


PLAN_DEFAULTS = dict(dive_angle=-30.0, climb_angle=30.0, speed=0.3, rp3=math.nan,
                     top_depth=2.0, bottom_depth=30.0, yos=3, surface=True,
                     surface_depth=0.3)


def plan_number(name: str, value, error: type, finite: bool = True) -> float:
    """A plan's number ``value`` (of ``name``, which the messages give) as a float; raise
    ``error(message)`` (a plan error class) when it is not a number, an integer too large
    for a float, or (``finite``) not finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f'{name} must be a number (got {value!r})')
    try:
        number = float(value)
    except OverflowError:               # an integer beyond the floats
        raise error(f'{name} must be finite (got an integer too large for a float)') from None
    if finite and not math.isfinite(number):
        raise error(f'{name} must be finite (got {value!r})')
    return number


def checked_glide(solve, vehicle, what: str, speed: float, error: type):
    """The steady glide ``solve()`` of a plan's leg, checked: ``error(message)`` (a plan
    error class) when it has no solution or breaks the vehicle's actuator limits; ``what``
    names the leg's angle in the message, ``speed`` [m/s] its speed."""
    try:
        eq = solve()
    except GliderError as exc:
        raise error(f'{what}: {exc}') from exc
    except ArithmeticError:             # speed: 1.0e+300 (its square overflows)
        raise error(f'{what} at {speed:g} m/s: no glide (the model overflows: the speed is '
                    'far out of range)') from None
    bad = eq.limit_violations(vehicle)
    if bad:
        raise error(f'{what} at {speed:g} m/s is outside the actuator limits: '
                    + '; '.join(bad))
    return eq


@dataclasses.dataclass(frozen=True)
class YoPlan:
    """A validated yo plan; see the module docstring for the fields and units."""

    dive_angle: float = -30.0
    climb_angle: float = 30.0
    speed: float = 0.3
    rp3: float = math.nan
    top_depth: float = 2.0
    bottom_depth: float = 30.0
    yos: int = 3
    surface: bool = True
    surface_depth: float = 0.3

    @classmethod
    def from_mapping(cls, data, vehicle):
        """Validate a mapping against ``vehicle``; raise :class:`MissionPlanError`."""
        if not isinstance(data, dict):
            raise MissionPlanError('a yo plan must be a mapping')
        for key in data:
            if key not in PLAN_DEFAULTS:
                raise MissionPlanError(f'unknown plan key {key!r}')
        values = dict(PLAN_DEFAULTS, **data)
        for key in ('dive_angle', 'climb_angle', 'speed', 'rp3', 'top_depth', 'bottom_depth',
                    'surface_depth'):
            values[key] = plan_number(key, values[key], MissionPlanError, finite=key != 'rp3')
        yos = values['yos']
        if isinstance(yos, bool) or not isinstance(yos, int) or yos < 1:
            raise MissionPlanError(f'yos must be a whole number >= 1 (got {yos!r})')
        if not isinstance(values['surface'], bool):
            raise MissionPlanError(f"surface must be true or false (got {values['surface']!r})")
        if values['top_depth'] < 0.0:
            raise MissionPlanError(f"top_depth must be >= 0 m (got {values['top_depth']})")
        if not values['top_depth'] < values['bottom_depth']:
            raise MissionPlanError(
                f"depth limits inverted: top_depth {values['top_depth']} m must be above "
                f"(less than) bottom_depth {values['bottom_depth']} m")
        if values['surface'] and not 0.0 <= values['surface_depth'] < values['top_depth']:
            raise MissionPlanError('surface_depth must be >= 0 and above top_depth')
        if not values['dive_angle'] < 0.0 < values['climb_angle']:
            raise MissionPlanError('dive_angle must be < 0 deg and climb_angle > 0 deg')
        if not values['speed'] > 0.0:
            raise MissionPlanError(f"speed must be > 0 m/s (got {values['speed']})")
        plan = cls(**values)
        for name in ('dive_angle', 'climb_angle'):
            checked_glide(lambda: plan.glide(name, vehicle), vehicle,
                          f'{name} {values[name]:g} deg', plan.speed, MissionPlanError)
        return plan

    @classmethod
    def from_yaml(cls, path, vehicle):
        """Load and validate a plan file; raise :class:`MissionPlanError`."""
        try:
            with open(path, encoding='utf-8') as stream:
                data = yaml.safe_load(stream)
        except OSError as exc:
            raise MissionPlanError(f'cannot read plan {path}: {exc.strerror}') from exc
        except UnicodeDecodeError as exc:
            raise MissionPlanError(f'plan {path} is not UTF-8 text: {exc.reason} at byte '
                                   f'{exc.start}') from exc
        except yaml.YAMLError as exc:
            raise MissionPlanError(f'plan {path} is not valid YAML: '
                                   + ' '.join(str(exc).split())) from exc
        return cls.from_mapping(data, vehicle)

    def glide(self, name, vehicle):
        """Equilibrium of leg ``'dive_angle'`` or ``'climb_angle'``."""
        return steady_glide(vehicle, math.radians(getattr(self, name)), speed=self.speed,
                            rp3=None if math.isnan(self.rp3) else self.rp3)

    @property
    def leg_count(self) -> int:
        """How many legs: a dive and a climb per yo, and the climb to the surface."""
        return 2 * self.yos + bool(self.surface)

    def leg(self, index: int):
        """Leg ``index`` (0-based) of :meth:`legs`: ``(name, yo)``, computed (not listed: a
        plan of ``yos: 9223372036854775807`` is as small as one of 3)."""
        if not 0 <= index < self.leg_count:
            raise IndexError(f'leg {index} of {self.leg_count}')
        if index == 2 * self.yos:
            return ('surface', self.yos)
        return ('dive' if index % 2 == 0 else 'climb', index // 2 + 1)

    def legs(self):
        """The leg sequence: ``[('dive', 1), ('climb', 1), ..., ('surface', yos)]``."""
        return [self.leg(i) for i in range(self.leg_count)]


#: The plan checker lists at most this many legs (the first ones and the last three).
MAX_LISTED = 40


def load_plan(path, vehicle):
    """A :class:`YoPlan` or, for a file with ``waypoints``, a
    :class:`~glider_control.waypoints.WaypointPlan`; raise :class:`MissionPlanError` or
    :class:`~glider_control.waypoints.WaypointPlanError`."""
    from glider_control.waypoints import WaypointPlan
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        data = None                     # YoPlan.from_yaml names the problem
    if isinstance(data, dict) and 'waypoints' in data:
        return WaypointPlan.from_yaml(path, vehicle)
    return YoPlan.from_yaml(path, vehicle)


class MissionCore:
    """Leg sequencing from measured depth.

    ``start()`` gives the first leg; ``update(depth)`` returns the new leg when a depth
    limit is crossed (else None). A leg is ``(name, yo, xi [rad], speed [m/s], rp3 [m])``;
    names ``dive``, ``climb``, ``surface`` (the last climb, on to the surface) and
    ``done``.
    """

    def __init__(self, plan):
        self.plan = plan
        self.index = -1

    def _leg(self):
        if self.index >= self.plan.leg_count:
            return ('done', self.plan.yos, math.nan, math.nan, math.nan)
        name, yo = self.plan.leg(self.index)
        angle = self.plan.dive_angle if name == 'dive' else self.plan.climb_angle
        return (name, yo, math.radians(angle), self.plan.speed, self.plan.rp3)

    @property
    def leg(self):
        """The current leg (None before start)."""
        return None if self.index < 0 else self._leg()

    def start(self):
        """Begin with the first dive."""
        self.index = 0
        return self._leg()

    def update(self, depth):
        """The next leg if ``depth`` [m] ends the current one, else None."""
        if self.index < 0 or self.index >= self.plan.leg_count:
            return None
        name, _ = self.plan.leg(self.index)
        plan = self.plan
        ended = ((name == 'dive' and depth >= plan.bottom_depth)
                 or (name == 'climb' and depth <= plan.top_depth)
                 or (name == 'surface' and depth <= plan.surface_depth))
        if not ended:
            return None
        self.index += 1
        return self._leg()


def main(argv=None):
    """Check a plan file: print its legs, or one error line and exit code 2."""
    import argparse

    class Parser(argparse.ArgumentParser):
        def error(self, message):
            print(f'mission: error: {message}', file=sys.stderr)
            sys.exit(2)

    parser = Parser(prog='python -m glider_control.mission', description='Check a yo plan.')
    parser.add_argument('plan', help='plan YAML file')
    parser.add_argument('--vehicle', help='vehicle YAML file or shipped name (default: ROGUE)')
    args = parser.parse_args(argv)
    from glider_control.waypoints import WaypointPlan, WaypointPlanError, _vehicle
    try:
        vehicle = _vehicle(args.vehicle)
        plan = load_plan(args.plan, vehicle)
    except (MissionPlanError, WaypointPlanError, GliderError) as exc:
        print(f'mission: error: {exc}', file=sys.stderr)
        return 2
    if isinstance(plan, WaypointPlan):
        for line in plan.legs():
            print(line)
        return 0
    shown = range(plan.leg_count) if plan.leg_count <= MAX_LISTED else \
        list(range(MAX_LISTED - 3)) + [None] + list(range(plan.leg_count - 3, plan.leg_count))
    for index in shown:
        if index is None:
            print(f'... ({plan.leg_count} legs in all)')
            continue
        name, yo = plan.leg(index)
        print(f'yo {yo}: {name}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
