"""Waypoint (goto) missions: yos along the course to each waypoint, surfacing for GPS fixes
every few yos; ROS-free.

A plan is a YAML mapping::

    origin: {lat: 41.50, lon: -70.70}   # needed for lat/lon waypoints (flat-earth, below)
    start_at_surface: true      # begin floating: fixes (and the surface drift) first
    surface:
      depth: 0.5                # [m] the last climb of a surfacing ends here: then float
      time: 300.0               # [s] at the surface after the first fix, before diving
      max_time: 1800.0          # [s] dive anyway when no fix came by then
    defaults:                   # of every waypoint, each may override them
      capture_radius: 50.0      # [m]
      top_depth: 5.0            # [m] the yo band
      bottom_depth: 100.0       # [m]
      dive_angle: -26.0         # [deg], < 0
      climb_angle: 26.0         # [deg], > 0
      speed: 0.35               # [m/s]
      surface_every: 2          # yos between surfacings, >= 1
    waypoints:
      - {name: A, x: 1000.0, y: 0.0}        # local map_ned metres (north, east)
      - {name: B, lat: 41.51, lon: -70.69}  # or latitude and longitude [deg]

**Projection.** lat/lon become local metres by a flat-earth (equirectangular) projection
about the origin: ``x = R (lat - lat0)``, ``y = R cos(lat0) (lon - lon0)`` with ``R =
6 371 008.8 m`` (mean Earth radius) and angles in radians. Every waypoint must be within
:data:`MAX_RANGE` (100 km) of the origin. The projected distance from the origin is off the
great-circle distance by up to 0.3 % at 100 km at latitude 45 deg, 0.5 % at 60 deg and 1.8 %
at 80 deg; near a pole the projection breaks down (the pole is one point at every
longitude), and a lat/lon waypoint whose error exceeds :data:`MAX_PROJECTION_ERROR` (2 %) is
rejected.

**Sequencing** (:class:`WaypointMission`): the depth samples turn the yos (dive until
``bottom_depth``, climb until ``top_depth``; after ``surface_every`` yos the climb goes on
to ``surface.depth`` and the glider floats); the navigation estimate (position, fixes) ends
the float (``surface.time`` after the first fix) and reaches the waypoints (within the
capture radius by three standard deviations of the estimated position: the next one's leg
starts; after the last the glider surfaces and floats:
``done``).

**Course** (over the ground; the heading controller adds the crab angle for the current).
Line following (``follow``, the default): the leg's bearing ``chi_leg`` (from the previous
waypoint, or the start, to this one) less a bounded intercept angle from the cross-track
distance ``e`` (positive to starboard of the track line), ``chi = chi_leg - clip(atan(e /
L), +-max_intercept)`` with the look-ahead ``L`` (:data:`LOOK_AHEAD`, 150 m) and
:data:`MAX_INTERCEPT` (30 deg), as a glider's goto with line following does: small offsets
decay along the leg with the distance constant ``L``. Once the estimated position is past
the waypoint along the leg (or the leg has no length) the course is the bearing to the
waypoint (homing). ``follow=False``: always homing (the course is the bearing from the
estimated position to the waypoint, which never steers back to the line).

Progress: leg, distance to go, cross-track, speed made good and ETA (from the current
estimate and the glide's horizontal speed). A current that the glider cannot
beat on a leg is reported as ``cannot make way`` (counted in ``no_way``).

Run ``python -m glider_control.waypoints PLAN.yaml [--vehicle FILE]`` to check a plan: it
prints the legs, or one line naming the problem and exits with code 2.
"""

import dataclasses
import math
import sys
from typing import List, Optional, Tuple

import yaml

from glider_control.mission import checked_glide, plan_number
from glider_dynamics import GliderError, load_vehicle, steady_glide

#: Mean Earth radius [m] of the flat-earth projection.
EARTH_RADIUS = 6_371_008.8
#: Largest distance of a waypoint from the origin [m].
MAX_RANGE = 100_000.0
#: Largest relative error of a lat/lon waypoint's projected distance from the origin against
#: the great-circle distance (near a pole the flat-earth projection breaks down).
MAX_PROJECTION_ERROR = 0.02
WAYPOINT_DEFAULTS = dict(capture_radius=50.0, top_depth=5.0, bottom_depth=100.0,
                         dive_angle=-26.0, climb_angle=26.0, speed=0.35, surface_every=2)
#: A waypoint is reached when the estimated distance plus this many standard deviations of
#: the estimated position is within the capture radius (the true position is then inside it
#: with about 95 % probability, not only the dead reckoning's).
CAPTURE_SIGMAS = 3.0
#: Line following: the look-ahead distance [m] of the intercept course and its largest
#: intercept angle [rad] (the module docstring; docs/navigation.md gives the reasons).
LOOK_AHEAD = 150.0
MAX_INTERCEPT = math.radians(30.0)
SURFACE_DEFAULTS = dict(depth=0.5, time=300.0, max_time=1800.0)
PLAN_KEYS = ('origin', 'start_at_surface', 'surface', 'defaults', 'waypoints')


class WaypointPlanError(ValueError):
    """A waypoint plan is invalid (the message names the field)."""


def project(lat: float, lon: float, lat0: float, lon0: float) -> Tuple[float, float]:
    """Local (north, east) [m] of (lat, lon) [deg] about the origin (lat0, lon0) [deg]."""
    x = EARTH_RADIUS * math.radians(lat - lat0)
    y = EARTH_RADIUS * math.cos(math.radians(lat0)) * math.radians(
        math.remainder(lon - lon0, 360.0))
    return x, y


def great_circle(lat: float, lon: float, lat0: float, lon0: float) -> float:
    """Great-circle distance [m] of (lat, lon) from (lat0, lon0) [deg] (haversine, on the
    sphere of :data:`EARTH_RADIUS`)."""
    p, p0 = math.radians(lat), math.radians(lat0)
    h = (math.sin(0.5 * (p - p0)) ** 2
         + math.cos(p) * math.cos(p0) * math.sin(0.5 * math.radians(lon - lon0)) ** 2)
    return 2.0 * EARTH_RADIUS * math.asin(min(1.0, math.sqrt(h)))


def unproject(x: float, y: float, lat0: float, lon0: float) -> Tuple[float, float]:
    """(lat, lon) [deg] of local (north, east) [m] (inverse of :func:`project`)."""
    lat = lat0 + math.degrees(x / EARTH_RADIUS)
    lon = lon0 + math.degrees(y / (EARTH_RADIUS * math.cos(math.radians(lat0))))
    return lat, lon


@dataclasses.dataclass(frozen=True)
class Waypoint:
    """One waypoint: position (north, east) [m] and the settings of the leg towards it
    (angles in degrees, as in the plan)."""

    name: str
    x: float
    y: float
    capture_radius: float = 50.0
    top_depth: float = 5.0
    bottom_depth: float = 100.0
    dive_angle: float = -26.0
    climb_angle: float = 26.0
    speed: float = 0.35
    surface_every: int = 2


def _number(where, key, value, finite=True):
    return plan_number(f'{where}: {key}', value, WaypointPlanError, finite)


@dataclasses.dataclass(frozen=True)
class WaypointPlan:
    """A validated waypoint plan (module docstring)."""

    waypoints: Tuple[Waypoint, ...]
    origin: Optional[Tuple[float, float]] = None
    start_at_surface: bool = True
    surface_depth: float = 0.5
    surface_time: float = 300.0
    surface_max_time: float = 1800.0

    @classmethod
    def from_mapping(cls, data, vehicle) -> 'WaypointPlan':
        """Validate a mapping against ``vehicle``; raise :class:`WaypointPlanError`."""
        if not isinstance(data, dict):
            raise WaypointPlanError('a waypoint plan must be a mapping')
        for key in data:
            if key not in PLAN_KEYS:
                raise WaypointPlanError(f'unknown plan key {key!r}')
        origin = None
        if data.get('origin') is not None:
            o = data['origin']
            if not isinstance(o, dict) or set(o) != {'lat', 'lon'}:
                raise WaypointPlanError('origin must be {lat: DEG, lon: DEG}')
            lat0, lon0 = _number('origin', 'lat', o['lat']), _number('origin', 'lon', o['lon'])
            if not (-90.0 < lat0 < 90.0 and -180.0 <= lon0 <= 180.0):
                raise WaypointPlanError(f'origin ({lat0}, {lon0}) is out of range (lat in '
                                        '(-90, 90), lon in [-180, 180])')
            origin = (lat0, lon0)
        start = data.get('start_at_surface', True)
        if not isinstance(start, bool):
            raise WaypointPlanError(f'start_at_surface must be true or false (got {start!r})')
        surface = dict(SURFACE_DEFAULTS, **_mapping(data.get('surface'), 'surface',
                                                    SURFACE_DEFAULTS))
        for key in SURFACE_DEFAULTS:
            surface[key] = _number('surface', key, surface[key])
            if surface[key] < 0.0 or (key != 'depth' and surface[key] == 0.0):
                raise WaypointPlanError(f'surface: {key} must be > 0 (got {surface[key]})')
        if surface['max_time'] < surface['time']:
            raise WaypointPlanError('surface: max_time must be >= time')
        defaults = dict(WAYPOINT_DEFAULTS, **_mapping(data.get('defaults'), 'defaults',
                                                      WAYPOINT_DEFAULTS))
        items = data.get('waypoints')
        if not isinstance(items, list) or not items:
            raise WaypointPlanError('waypoints must be a non-empty list')
        points, glides = [], {}
        for k, item in enumerate(items, 1):
            points.append(_waypoint(k, item, defaults, origin, surface['depth']))
        for wp in points:
            for name in ('dive_angle', 'climb_angle'):
                key = (getattr(wp, name), wp.speed)
                if key in glides:
                    continue
                glides[key] = checked_glide(
                    lambda: steady_glide(vehicle, math.radians(key[0]), speed=key[1]), vehicle,
                    f'waypoint {wp.name}: {name} {key[0]:g} deg', key[1], WaypointPlanError)
        return cls(tuple(points), origin, start, surface['depth'], surface['time'],
                   surface['max_time'])

    @classmethod
    def from_yaml(cls, path, vehicle) -> 'WaypointPlan':
        """Load and validate a plan file; raise :class:`WaypointPlanError`."""
        try:
            with open(path, encoding='utf-8') as stream:
                data = yaml.safe_load(stream)
        except OSError as exc:
            raise WaypointPlanError(f'cannot read plan {path}: {exc.strerror}') from exc
        except UnicodeDecodeError as exc:
            raise WaypointPlanError(f'plan {path} is not UTF-8 text: {exc.reason} at byte '
                                    f'{exc.start}') from exc
        except yaml.YAMLError as exc:
            raise WaypointPlanError(f'plan {path} is not valid YAML: '
                                    + ' '.join(str(exc).split())) from exc
        return cls.from_mapping(data, vehicle)

    def legs(self) -> List[str]:
        """One line per leg, for the checker."""
        out = []
        prev = (0.0, 0.0)
        for k, wp in enumerate(self.waypoints, 1):
            d = math.hypot(wp.x - prev[0], wp.y - prev[1])
            b = math.degrees(math.atan2(wp.y - prev[1], wp.x - prev[0])) % 360.0
            out.append(f'leg {k}: to {wp.name} ({wp.x:.1f}, {wp.y:.1f}) m, {d:.0f} m on '
                       f'{b:.1f} deg, yos {wp.top_depth:g}-{wp.bottom_depth:g} m at '
                       f'{wp.dive_angle:g}/{wp.climb_angle:g} deg, {wp.speed:g} m/s, surfacing '
                       f'every {wp.surface_every} yos, capture radius {wp.capture_radius:g} m')
            prev = (wp.x, wp.y)
        return out


def _mapping(value, where, allowed):
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise WaypointPlanError(f'{where} must be a mapping')
    for key in value:
        if key not in allowed:
            raise WaypointPlanError(f'{where}: unknown key {key!r}')
    return value


def _waypoint(k, item, defaults, origin, surface_depth):
    if not isinstance(item, dict):
        raise WaypointPlanError(f'waypoint {k} must be a mapping')
    name = str(item.get('name', k))
    where = f'waypoint {name}'
    allowed = set(WAYPOINT_DEFAULTS) | {'name', 'x', 'y', 'lat', 'lon'}
    for key in item:
        if key not in allowed:
            raise WaypointPlanError(f'{where}: unknown key {key!r}')
    local, geo = {'x', 'y'} & set(item), {'lat', 'lon'} & set(item)
    if local and geo or not (local == {'x', 'y'} or geo == {'lat', 'lon'}):
        raise WaypointPlanError(f'{where}: give x and y [m], or lat and lon [deg]')
    if geo:
        if origin is None:
            raise WaypointPlanError(f'{where}: lat/lon waypoints need an origin')
        lat, lon = _number(where, 'lat', item['lat']), _number(where, 'lon', item['lon'])
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise WaypointPlanError(f'{where}: ({lat}, {lon}) is out of range (lat in [-90, '
                                    '90], lon in [-180, 180])')
        x, y = project(lat, lon, *origin)
        true = great_circle(lat, lon, *origin)
        if abs(math.hypot(x, y) - true) > MAX_PROJECTION_ERROR * true:
            raise WaypointPlanError(
                f'{where}: ({lat}, {lon}) is {true / 1000:.1f} km from the origin, but '
                f'{math.hypot(x, y) / 1000:.1f} km in the flat-earth projection (near a pole): '
                'give x and y, or an origin nearer the waypoints')
    else:
        x, y = _number(where, 'x', item['x']), _number(where, 'y', item['y'])
    if math.hypot(x, y) > MAX_RANGE:
        raise WaypointPlanError(f'{where}: {math.hypot(x, y) / 1000:.1f} km from the origin, '
                                f'out of range (at most {MAX_RANGE / 1000:g} km)')
    values = dict(defaults)
    values.update({key: item[key] for key in WAYPOINT_DEFAULTS if key in item})
    for key in WAYPOINT_DEFAULTS:
        if key == 'surface_every':
            n = values[key]
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise WaypointPlanError(f'{where}: surface_every must be a whole number >= 1 '
                                        f'(got {n!r})')
            continue
        values[key] = _number(where, key, values[key])
    if not 0.0 < values['capture_radius'] <= MAX_RANGE:
        raise WaypointPlanError(f'{where}: capture_radius must be > 0 m and at most '
                                f'{MAX_RANGE / 1000:g} km (got {values["capture_radius"]:g} m)')
    if not surface_depth < values['top_depth'] < values['bottom_depth']:
        raise WaypointPlanError(f'{where}: need surface depth {surface_depth:g} m < top_depth '
                                f'{values["top_depth"]:g} m < bottom_depth '
                                f'{values["bottom_depth"]:g} m')
    if not values['dive_angle'] < 0.0 < values['climb_angle']:
        raise WaypointPlanError(f'{where}: dive_angle must be < 0 deg and climb_angle > 0 deg')
    if not values['speed'] > 0.0:
        raise WaypointPlanError(f'{where}: speed must be > 0 m/s')
    return Waypoint(name, x, y, **values)


@dataclasses.dataclass
class Progress:
    """Progress towards the current waypoint (see glider_msgs/MissionProgress)."""

    leg: int
    waypoint: str
    phase: str
    distance_to_go: float
    bearing: float
    cross_track: float
    speed_made_good: float
    eta: float


class WaypointMission:
    """The leg and yo sequencing of a :class:`WaypointPlan` (module docstring).

    ``start()`` gives the first leg; ``update(depth)`` the leg a depth sample starts (or
    None); ``navigate(t_ns, x, y, fixes, current, valid, position_var)`` the leg the
    navigation starts (the end of a float, a waypoint reached) or None, and updates
    :attr:`course`. A leg is
    ``(phase, yo, xi [rad], speed [m/s], rp3)`` with phase ``dive``, ``climb``, ``surface``
    (climbing on to the surface), ``float`` or ``done`` (floating after the last waypoint).
    """

    def __init__(self, plan: WaypointPlan, start: Tuple[float, float] = (0.0, 0.0),
                 follow: bool = True, look_ahead: float = LOOK_AHEAD,
                 max_intercept: float = MAX_INTERCEPT):
        if not (math.isfinite(look_ahead) and look_ahead > 0.0):
            raise ValueError(f'look_ahead must be > 0 m (got {look_ahead})')
        if not 0.0 < max_intercept <= math.pi / 2:
            raise ValueError(f'max_intercept must be in (0, pi/2] rad (got {max_intercept})')
        self.plan = plan
        self.follow = bool(follow)
        self.look_ahead, self.max_intercept = float(look_ahead), float(max_intercept)
        self.index = 0                              # the waypoint the leg goes to
        self.leg_start = tuple(start)
        self.phase = None
        self.yo = 0
        self._since_surface = 0
        self._surfaced_ns = None
        self._first_fix_ns = None
        self._fixes = 0
        self.course: Optional[float] = None
        self.reached = []                           # (t [s], name, x, y) estimated
        self.no_way = 0
        self._no_way_leg = None
        self.unreachable = 0                        # legs whose waypoint cannot be captured
        self._unreachable_leg = None
        self._fixes_seen = None                     # the fix count of the last estimate
        self.progress: Optional[Progress] = None
        self.events = []                            # (t [s], text) to log

    @property
    def waypoint(self) -> Optional[Waypoint]:
        """The waypoint of the current leg (None once done)."""
        return self.plan.waypoints[self.index] if self.index < len(self.plan.waypoints) \
            else None

    def _leg(self):
        wp = self.waypoint or self.plan.waypoints[-1]
        if self.phase in ('dive',):
            return ('dive', self.yo, math.radians(wp.dive_angle), wp.speed, math.nan)
        if self.phase in ('climb', 'surface'):
            return (self.phase, self.yo, math.radians(wp.climb_angle), wp.speed, math.nan)
        return (self.phase, self.yo, math.nan, math.nan, math.nan)

    def start(self):
        """The first leg: floating (``start_at_surface``) or the first dive."""
        if self.plan.start_at_surface:
            self.phase = 'float'
        else:
            self.phase, self.yo = 'dive', 1
        return self._leg()

    def update(self, depth: float):
        """The next leg if the depth sample [m] ends the current one, else None."""
        wp = self.waypoint or self.plan.waypoints[-1]
        if self.phase == 'dive' and depth >= wp.bottom_depth:
            self.phase = 'climb'
            return self._leg()
        if self.phase == 'climb' and depth <= wp.top_depth:
            if self._since_surface + 1 >= wp.surface_every or self.waypoint is None:
                self._since_surface += 1
                self.phase = 'surface'
                return self._leg()
            self._since_surface += 1
            self.phase, self.yo = 'dive', self.yo + 1
            return self._leg()
        if self.phase == 'surface' and depth <= self.plan.surface_depth:
            self.phase = 'float' if self.waypoint is not None else 'done'
            self._surfaced_ns = None
            self._first_fix_ns = None
            return self._leg()
        return None

    def navigate(self, t_ns: int, x: float, y: float, fixes: int = 0, current=(0.0, 0.0),
                 current_valid: bool = False, position_var: float = 0.0):
        """Take the navigation estimate at ``t_ns``: position (north, east) [m], the fix
        count, the current estimate [m/s] and the position's variance [m^2]. Returns the leg
        it starts, or None. A waypoint is reached when the estimated position is inside its
        capture radius by :data:`CAPTURE_SIGMAS` standard deviations (never on a variance
        that is NaN, negative or infinite). When that margin alone is not inside the capture
        radius at a fix (the best the estimate gets), the waypoint cannot be reached: said
        once per leg, counted in ``unreachable``."""
        t = t_ns / 1e9
        new = None
        wp = self.waypoint
        # A variance that is not a number >= 0 (NaN, negative) or infinite says nothing of
        # where the glider is: no waypoint is reached on it.
        margin = (CAPTURE_SIGMAS * math.sqrt(position_var) if position_var >= 0.0
                  else math.inf)
        if wp is not None and math.hypot(wp.x - x, wp.y - y) + margin <= wp.capture_radius:
            self.reached.append((t, wp.name, x, y))
            self.events.append((t, f'waypoint {wp.name} reached at ({x:.1f}, {y:.1f}) m'))
            self.leg_start = (wp.x, wp.y)
            self.index += 1
            wp = self.waypoint
            if wp is None:
                self.events.append((t, 'last waypoint reached: surfacing'))
                if self.phase == 'dive':        # climb now; the climb ends at the surface
                    self.phase = 'climb'
                    new = self._leg()
                elif self.phase == 'float':
                    self.phase = 'done'
                    new = self._leg()
        # At a fix: the count went up since the last estimate (the first one an estimate
        # gives, e.g. to a mission started late, may come long after its last fix).
        if wp is not None and self._fixes_seen is not None and fixes > self._fixes_seen \
                and math.isfinite(margin) \
                and margin >= wp.capture_radius and self._unreachable_leg != self.index:
            self._unreachable_leg = self.index
            self.unreachable += 1
            self.events.append((t, f'cannot reach {wp.name}: {CAPTURE_SIGMAS:g} sigma of the '
                                f'position at a fix ({margin:.1f} m) is not inside its capture '
                                f'radius {wp.capture_radius:g} m'))
        self._fixes_seen = fixes
        if self.phase == 'float':
            if self._surfaced_ns is None:
                self._surfaced_ns, self._fixes = t_ns, fixes
            elif fixes < self._fixes:       # a restarted observer counts from 0 again
                self._fixes = fixes
            if fixes > self._fixes and self._first_fix_ns is None:
                self._first_fix_ns = t_ns
            at = (t_ns - self._surfaced_ns) / 1e9
            first = self._first_fix_ns
            if (first is not None and (t_ns - first) / 1e9 >= self.plan.surface_time) \
                    or at >= self.plan.surface_max_time:
                if first is None:
                    self.events.append((t, f'no GPS fix in {at:.0f} s at the surface: diving'))
                self.phase, self.yo, self._since_surface = 'dive', self.yo + 1, 0
                new = self._leg()
        self._progress(t, x, y, current, current_valid)
        return new

    def _progress(self, t, x, y, current, valid):
        wp = self.waypoint
        if wp is None:
            self.course = None
            self.progress = Progress(len(self.plan.waypoints), '', self.phase or '', 0.0,
                                     math.nan, 0.0, 0.0, 0.0)
            return
        dx, dy = wp.x - x, wp.y - y
        dist = math.hypot(dx, dy)
        bearing = math.atan2(dy, dx)
        sx, sy = self.leg_start
        lx, ly = wp.x - sx, wp.y - sy
        norm = math.hypot(lx, ly)
        cross = ((x - sx) * ly - (y - sy) * lx) / norm if norm > 0 else 0.0
        cross = -cross                           # positive: starboard of the track
        u = wp.speed * math.cos(math.radians(wp.climb_angle))
        made_good = u
        if valid:
            cn, ce = current
            across = -cn * math.sin(bearing) + ce * math.cos(bearing)
            along = cn * math.cos(bearing) + ce * math.sin(bearing)
            ratio = max(-1.0, min(1.0, across / u))
            made_good = u * math.cos(math.asin(ratio)) + along
            if abs(across) >= u or made_good <= 0.02:
                made_good = min(made_good, 0.0)
                if self._no_way_leg != self.index:
                    self._no_way_leg = self.index
                    self.no_way += 1
                    self.events.append((t, f'cannot make way to {wp.name}: current '
                                        f'({cn:.3f}, {ce:.3f}) m/s against {u:.3f} m/s through '
                                        'the water'))
        course = bearing
        along_to_go = (dx * lx + dy * ly) / norm if norm > 0 else 0.0
        if self.follow and norm > 0 and along_to_go > 0.0:
            intercept = math.atan(cross / self.look_ahead)
            intercept = max(-self.max_intercept, min(self.max_intercept, intercept))
            course = math.remainder(math.atan2(ly, lx) - intercept, 2 * math.pi)
        self.course = course if self.phase in ('dive', 'climb', 'surface') else None
        eta = dist / made_good if made_good > 0.0 else math.inf
        self.progress = Progress(self.index + 1, wp.name, self.phase or '', dist, bearing,
                                 cross, made_good, eta)


def main(argv=None):
    """Check a waypoint plan: print its legs, or one error line and exit code 2."""
    import argparse

    class Parser(argparse.ArgumentParser):
        def error(self, message):
            print(f'waypoints: error: {message}', file=sys.stderr)
            sys.exit(2)

    parser = Parser(prog='python -m glider_control.waypoints',
                    description='Check a waypoint plan.')
    parser.add_argument('plan', help='plan YAML file')
    parser.add_argument('--vehicle', help='vehicle YAML file or shipped name (default: ROGUE)')
    args = parser.parse_args(argv)
    try:
        vehicle = _vehicle(args.vehicle)
        plan = WaypointPlan.from_yaml(args.plan, vehicle)
    except (WaypointPlanError, GliderError) as exc:
        print(f'waypoints: error: {exc}', file=sys.stderr)
        return 2
    for line in plan.legs():
        print(line)
    return 0


def _vehicle(name):
    if name and '/' not in name and not name.endswith('.yaml'):
        from glider_dynamics.vehicle import shipped_vehicle
        return shipped_vehicle(name)
    return load_vehicle(name)


if __name__ == '__main__':
    sys.exit(main())
