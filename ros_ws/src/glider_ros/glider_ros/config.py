"""Parameter schemas and their validation, shared by the config objects of the cores (no rclpy).

Each core has a frozen config dataclass (``SimulatorConfig``, ``ObserverConfig``,
``ControllerConfig``, ``MissionConfig``) whose ``from_parameters(mapping, strict=False)``
is the one place for defaults, validation and fallbacks. Its parameters are a tuple of
:class:`Param` (the flat ROS names the nodes declare, ``sensors.pitch.rate``, with their
defaults and descriptions), read through a :class:`ParameterReader`:

- non-strict (nodes): a bad value is replaced by its default and the problem is recorded as
  one line (the node rejects and counts each);
- strict (command lines, campaigns): the first problem raises :class:`ConfigError`, whose
  message names the key.

Keys that are not in the schema are problems too, except the parameters rclpy declares by
itself (:data:`ROS_PARAMETERS`).
"""

import dataclasses
import math
import sys
from typing import Any, Callable, Mapping, Optional, Sequence

#: Parameters that rclpy declares on every node (found in parameter files, never ours).
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')


class ConfigError(ValueError):
    """A parameter value is invalid (the message names the key)."""


@dataclasses.dataclass(frozen=True)
class Param:
    """One parameter: its flat name, default (whose type is the parameter's type),
    description and optional check (``check(value)`` returns an error string or None)."""

    name: str
    default: Any
    description: str = ''
    check: Optional[Callable[[Any], Optional[str]]] = None


# -- checks -----------------------------------------------------------------------------------
def _number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def positive(value) -> Optional[str]:
    """Check: a finite number > 0."""
    if not (_number(value) and math.isfinite(value) and value > 0):
        return 'must be a finite number > 0'
    return None


def non_negative(value) -> Optional[str]:
    """Check: a finite number >= 0."""
    if not (_number(value) and math.isfinite(value) and value >= 0):
        return 'must be a finite number >= 0'
    return None


def finite(value) -> Optional[str]:
    """Check: a finite number."""
    if not (_number(value) and math.isfinite(value)):
        return 'must be a finite number'
    return None


#: Nanoseconds per second: the project's times are integer nanoseconds in an int64.
NS = 1_000_000_000
#: Longest time [s] whose nanoseconds fit the int64 of every time (t_ns, rcl durations and
#: timers): 9223372036 s (292 years). A longer time span, period or timeout is not a time.
MAX_TIME = (2**63 - 1) // NS
#: Latest simulated time [s]: a /clock (builtin_interfaces/Time) carries its seconds in an
#: int32, so no simulated time, step or run duration can go beyond 2**31 - 1 s (68 years).
MAX_STAMP_TIME = 2**31 - 1


def time_span(value) -> Optional[str]:
    """Check: a time span [s] >= 0 whose nanoseconds fit an int64 (<= :data:`MAX_TIME`)."""
    if non_negative(value) is not None or value > MAX_TIME:
        return f'must be a time in 0..{MAX_TIME} s (its nanoseconds fit an int64)'
    return None


def period(value) -> Optional[str]:
    """Check: a period or timeout [s] of at least 1 ns whose nanoseconds fit an int64
    (a shorter one rounds to 0 ns: no period; a longer one is not a time)."""
    if positive(value) is not None or value > MAX_TIME or round(value * NS) < 1:
        return f'must be a time in 1e-09..{MAX_TIME} s (whole nanoseconds in an int64)'
    return None


def stamp_time(value) -> Optional[str]:
    """Check: a simulated time [s] >= 0 that a /clock stamp can carry (its seconds are an
    int32 of builtin_interfaces/Time: <= :data:`MAX_STAMP_TIME`)."""
    if non_negative(value) is not None or value > MAX_STAMP_TIME:
        return (f'must be a time in 0..{MAX_STAMP_TIME} s (a /clock stamp\'s seconds are '
                'an int32)')
    return None


def stamp_period(value) -> Optional[str]:
    """Check: a simulated period [s] of whole nanoseconds, at least 1 ns and at most
    :data:`MAX_STAMP_TIME` (one step must still be a /clock stamp)."""
    if period(value) is not None or value > MAX_STAMP_TIME:
        return (f'must be a time in 1e-09..{MAX_STAMP_TIME} s (whole nanoseconds; a /clock '
                'stamp\'s seconds are an int32)')
    return None


#: Largest standard deviation: its square, the variance, is still a finite float.
MAX_STD = math.sqrt(sys.float_info.max)


def std(value) -> Optional[str]:
    """Check: a standard deviation > 0 whose square, the variance the filters use, is a
    finite float > 0 (at most :data:`MAX_STD`, about 1.3e154; 1e300 squared overflows)."""
    if positive(value) is not None or not 0.0 < value * value <= sys.float_info.max:
        return f'must be a number > 0 whose square is finite and > 0 (at most {MAX_STD:.3g})'
    return None


def noise(value) -> Optional[str]:
    """Check: a noise level (std, density) >= 0 whose square, the variance the filters
    use, is a finite float (at most :data:`MAX_STD`)."""
    if non_negative(value) is not None or not value * value <= sys.float_info.max:
        return f'must be a number >= 0 whose square is finite (at most {MAX_STD:.3g})'
    return None


def one_of(*choices) -> Callable[[Any], Optional[str]]:
    """Check: one of ``choices``."""
    def check(value):
        return None if value in choices else f'must be one of {", ".join(choices)}'
    return check


def number_list(n: int, minimum: Optional[float] = None, inclusive: bool = True,
                each: Optional[Callable[[float], bool]] = None,
                what: str = '') -> Callable[[Any], Optional[str]]:
    """Check: ``n`` finite numbers, each ``>= minimum`` (``> minimum`` when not
    ``inclusive``) when a minimum is given, and, when ``each`` is given, each one for which
    ``each(v)`` is true (else the error ``must be <n> <what>``: e.g. a std whose square is
    finite). The one list check of every config."""
    bound = '' if minimum is None else f' {">=" if inclusive else ">"} {minimum:g}'

    def check(value):
        ok = (isinstance(value, (list, tuple)) and len(value) == n
              and all(_number(v) and math.isfinite(v) for v in value))
        if ok and minimum is not None:
            ok = all(v >= minimum if inclusive else v > minimum for v in value)
        if not ok:
            return f'must be {n} finite numbers{bound}'
        if each is not None and not all(each(v) for v in value):
            return f'must be {n} {what}'
        return None
    return check


# -- types ------------------------------------------------------------------------------------
def coerce(value, default):
    """``value`` in the type of ``default`` (an integer for a float is taken, as ROS does
    for parameter files written by hand), or raise TypeError."""
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
    elif isinstance(default, int):
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif isinstance(default, float):
        if _number(value):
            return float(value)
    elif isinstance(default, str):
        if isinstance(value, str):
            return value
    elif isinstance(default, (list, tuple)):
        if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
            value = list(value)
            if all(isinstance(v, str) for v in default):
                if all(isinstance(v, str) for v in value):
                    return value
            elif all(_number(v) for v in value):
                return [float(v) for v in value]
    else:
        return value
    if isinstance(default, (list, tuple)):
        kind = 'a list of strings' if default and isinstance(default[0], str) \
            else 'a list of numbers'
    else:
        kind = {bool: 'true or false', int: 'a whole number', float: 'a number',
                str: 'a string'}[type(default)]
    raise TypeError(f'must be {kind}')


def unknown_parameters(schema: Sequence[Param], mapping: Mapping[str, Any]) -> list:
    """The keys of the flat ``mapping`` that are not parameters of ``schema``, in their
    order (rclpy's own :data:`ROS_PARAMETERS` and ``qos_overrides.*`` are known)."""
    names = {p.name for p in schema}
    return [key for key in mapping if key not in names and key not in ROS_PARAMETERS
            and not key.startswith('qos_overrides.')]


class ParameterReader:
    """Reads a flat mapping of parameters against a schema (see the module docstring).

    Parameters
    ----------
    schema : sequence of Param
    mapping : mapping of str to value
        Flat names (``a.b``) as the nodes declare them; missing keys take their defaults.
    strict : bool
        Raise :class:`ConfigError` on the first problem instead of recording it.

    Attributes
    ----------
    problems : list of str
        One line per problem (non-strict), e.g. ``"step=-1.0: must be a finite number > 0;
        using the default 0.1"``.
    fallbacks : dict
        ``{name: value used}`` of each parameter that fell back (:meth:`fallback`,
        :meth:`replace`): what a node writes back, so that ``ros2 param get`` shows the
        value it runs with.
    """

    def __init__(self, schema: Sequence[Param], mapping: Mapping[str, Any], strict=False):
        self.strict = bool(strict)
        self.problems = []
        self.schema = {p.name: p for p in schema}
        self._values = {}
        self.fallbacks = {}
        for key in unknown_parameters(schema, mapping):
            self.problem(f'unknown parameter {key!r}' + ('' if self.strict else '; ignored'))
        for p in schema:
            value = mapping.get(p.name, p.default)
            self._values[p.name] = self._check(p, value)

    def _check(self, p, value):
        try:
            value = coerce(value, p.default)
        except TypeError as exc:
            return self.fallback(p.name, value, str(exc))
        error = p.check(value) if p.check is not None else None
        if error:
            return self.fallback(p.name, value, error)
        return value

    def __getitem__(self, name):
        return self._values[name]

    def problem(self, message: str):
        """Record a problem (raise :class:`ConfigError` when strict)."""
        if self.strict:
            raise ConfigError(message)
        self.problems.append(message)

    def fallback(self, name: str, value, error: str, fallback=dataclasses.MISSING,
                 using: Optional[str] = None):
        """``name`` has the bad ``value`` (``error``): record it and return ``fallback``
        (default: the parameter's default); ``using`` says what is used instead."""
        default = self.schema[name].default if fallback is dataclasses.MISSING else fallback
        if self.strict:
            raise ConfigError(f'{name}={value!r}: {error}')
        self.problems.append(f'{name}={value!r}: {error}; '
                             + (using or f'using the default {default!r}'))
        self.replace(name, default)
        return default

    def replace(self, name: str, value) -> None:
        """``name`` is used with ``value`` instead of the value given (a fallback whose
        problem :meth:`problem` reports, e.g. for several parameters at once)."""
        self._values[name] = value
        self.fallbacks[name] = value

    def default(self, name: str):
        """The schema default of ``name``."""
        return self.schema[name].default


def load_vehicle_parameter(reader: ParameterReader, key='vehicle_file', role='assuming'):
    """The vehicle of ``reader[key]`` (a file, or a shipped vehicle's name such as
    ``slocum``; empty: ROGUE); a file that cannot be loaded is a
    problem (ROGUE is used) or, strict, a :class:`ConfigError` naming the key."""
    from glider_dynamics import GliderError, load_vehicle
    from glider_dynamics.vehicle import SHIPPED_VEHICLES, shipped_vehicle
    path = reader[key]
    try:
        if path in SHIPPED_VEHICLES:            # a shipped vehicle's name: 'slocum'
            return shipped_vehicle(path)
        return load_vehicle(path or None)
    except GliderError as exc:
        reader.problem(f'{key}: {exc}' + ('' if reader.strict else f'; {role} ROGUE'))
        return load_vehicle(None)


def nan_to_none(value: float) -> Optional[float]:
    """None for a NaN (the parameters' "not given"), else the value."""
    return None if value is None or not math.isfinite(value) else float(value)


def schema_defaults(schema: Sequence[Param]) -> dict:
    """``{name: default}`` of a schema."""
    return {p.name: p.default for p in schema}
