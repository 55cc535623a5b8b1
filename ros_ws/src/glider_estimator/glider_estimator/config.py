"""The observer's configuration: its parameters, their defaults and checks, and the one
construction path of :class:`~glider_estimator.core.GlideObserver` (no rclpy).

``ObserverConfig.from_parameters(mapping)`` reads the flat parameters of the ``observer``
node (:data:`SCHEMA`), loads the vehicle file and solves the initial glide path;
``build()`` returns the filter.
"""

import dataclasses
import math
from typing import Any, Callable, Mapping, Optional, Tuple

from glider_dynamics import STATE_NAMES, GlideEquilibrium, GliderError, Vehicle, steady_glide
from glider_dynamics.surface import HullSurface, SurfaceGliderModel, floating_state
from glider_estimator.core import GlideObserver
from glider_estimator.health import HEALTH_SCHEMA, EstimatorHealth, GuardedFilter
from glider_estimator.navigation import NavigationConfig, Navigator
from glider_ros.config import (
    MAX_STD, ConfigError, Param, ParameterReader, finite, load_vehicle_parameter, nan_to_none,
    noise, number_list, one_of, period, positive, std)
from glider_ros.validation import (
    VALIDATION_SCHEMA, InputLimits, RejectedInput, glide_path_equilibrium)
from glider_ros.watch import WATCH_SCHEMA


def _noises(n: int):
    """Check: ``n`` noise levels, each a number >= 0 whose square (the variance the filter
    uses) is finite (:func:`glider_ros.config.noise`)."""
    return number_list(n, 0.0, each=lambda v: noise(v) is None,
                       what=f'numbers >= 0 whose squares are finite (at most {MAX_STD:.3g})')


SCHEMA = (
    Param('vehicle_file', '', 'assumed vehicle YAML (empty: ROGUE)'),
    Param('glide_path.angle', -30.0, 'initial glide path angle [deg]', finite),
    Param('glide_path.speed', 0.3, 'initial glide path speed [m/s]', positive),
    Param('glide_path.rp3', math.nan, 'initial glide path r_p3 [m] (NaN: nominal)'),
    Param('input_noise', [0.001, 0.001, 1e-5], 'std of applied minus commanded (u1, u3, u4)',
          _noises(3)),
    Param('noise_period', 0.1, 'hold period of the input errors [s]', period),
    Param('state_noise', [0.0] * len(STATE_NAMES),
          'extra white process noise per state (x, z, theta, omega2, v1, v3, rp1, rp3, pp1, '
          'pp3, mb), a std growth [SI/sqrt(s)]: model uncertainty',
          _noises(len(STATE_NAMES))),
    Param('model', 'linear', 'linear: KF on the linearization about the glide path; '
          'extended: relinearized about the estimate at each prediction',
          one_of('linear', 'extended')),
    Param('initial.x', 0.0, 'initial horizontal position [m] (e.g. a GPS fix)', finite),
    Param('initial.x_std', 1.0, 'its standard deviation [m]', std),
    Param('lockstep.wait_for_commands', False,
          'hold newer measurements until every estimate is answered'),
    Param('lockstep.wait_timeout', 2.0,
          'wall time to wait for the answers before going on [s]', period),
    Param('command_reject_factor', 100.0,
          'commands beyond this multiple of the limits are rejected', positive),
    Param('max_command_delay', 1.0,
          'older commands are rejected; newer late ones apply from now [s]', positive),
    Param('body_frame', 'base_link_frd', 'body frame id'),
    Param('world_frame', 'map_ned', 'inertial frame id'),
    Param('initial.y', 0.0, 'navigation: initial east position [m]', finite),
    Param('initial.float', False, 'start from rest at the surface, most buoyant (needs '
          'surface.enabled)'),
    Param('surface.enabled', False, 'the extended model has the sea surface (the hull '
          'loses buoyancy above z = hull_radius)'),
    Param('surface.hull_radius', 0.1, 'radius of the hull cross-section [m]', positive),
    Param('surface.waterplane', False, 'the buoyancy acts at the centre of the submerged part '
          '(the waterplane\'s restoring moment; docs/navigation.md)'),
    Param('navigation.enabled', False, 'dead-reckon x, y from the heading, take (x, y) fixes, '
          'estimate the depth-averaged current (sensors/heading, sensors/roll)'),
    Param('navigation.heading_accel', 0.005, 'heading filter: std of the heading '
          'acceleration [rad/s^2/sqrt(Hz)]', std),
    Param('navigation.fix_max_depth', 1.0, 'a fix while the estimated depth is deeper is '
          'rejected [m]', positive),
    Param('navigation.surface_depth', 0.5, 'at the surface above this depth [m]', positive),
    Param('navigation.dive_depth', 2.0, 'a dive goes deeper than this [m]', positive),
    Param('navigation.min_dive_time', 120.0, 'shortest time between fixes for a current '
          'estimate from a dive [s]', positive),
    Param('navigation.speed_std', 0.005, 'error of the dead-reckoned speed through the water '
          '[m/s] (in the current covariance)', noise),
    Param('navigation.current_drift', 1e-4, 'random walk of the current [m/s/sqrt(s)]',
          noise),
    Param('navigation.surface_min_time', 60.0, 'shortest span of surface fixes for the first '
          'current estimate [s]', positive),
    Param('navigation.use_current', True, 'dead-reckon with the current estimate'),
) + VALIDATION_SCHEMA + HEALTH_SCHEMA + WATCH_SCHEMA


@dataclasses.dataclass(frozen=True)
class ObserverConfig:
    """Everything the observer needs, validated; :meth:`from_parameters` makes one and
    :meth:`build` the filter. Units as in :data:`SCHEMA` (angles here in radians)."""

    vehicle: Vehicle
    glide: GlideEquilibrium             # the initial glide path (linearization)
    glide_path: Tuple[float, float, Optional[float]] = (-math.pi / 6, 0.3, None)
    input_noise: Tuple[float, float, float] = (0.001, 0.001, 1e-5)
    noise_period: float = 0.1
    state_noise: Tuple[float, ...] = (0.0,) * len(STATE_NAMES)
    model: str = 'linear'
    x0: float = 0.0
    x_std: float = 1.0
    wait_for_commands: bool = False
    wait_timeout: float = 2.0
    command_reject_factor: float = 100.0
    max_command_delay: float = 1.0
    body_frame: str = 'base_link_frd'
    world_frame: str = 'map_ned'
    limits: InputLimits = InputLimits()     # the input checks (glider_ros.validation)
    max_variance: float = 1.0e4             # health (glider_estimator.health)
    reinit_gap: float = 10.0
    peer_timeout: float = 1.0
    surface: Optional[HullSurface] = None
    initial_float: bool = False
    navigation: NavigationConfig = NavigationConfig()
    problems: Tuple[str, ...] = ()
    #: ``(name, value used)`` of each parameter that fell back (the node writes them back).
    fallbacks: Tuple[Tuple[str, Any], ...] = ()

    SCHEMA = SCHEMA

    @classmethod
    def from_parameters(cls, mapping: Mapping = None, *, strict: bool = False,
                        vehicle: Optional[Vehicle] = None) -> 'ObserverConfig':
        """Validate the ``observer`` node's flat parameters (missing keys: defaults);
        ``strict``: raise :class:`~glider_ros.config.ConfigError` instead of falling back;
        ``vehicle``: use it instead of loading ``vehicle_file``."""
        r = ParameterReader(SCHEMA, mapping or {}, strict)
        if vehicle is None:
            vehicle = load_vehicle_parameter(r)
        path = (math.radians(r['glide_path.angle']), r['glide_path.speed'],
                nan_to_none(r['glide_path.rp3']))
        try:
            eq = glide_path_equilibrium(vehicle, *path)
        except RejectedInput as exc:
            r.problem(f'glide path (glide_path.angle={r["glide_path.angle"]!r}, '
                      f'glide_path.speed={r["glide_path.speed"]!r}, '
                      f'glide_path.rp3={r["glide_path.rp3"]!r}): {exc}; using the 30 deg '
                      'dive at 0.3 m/s')
            path = (-math.pi / 6, 0.3, None)
            eq = steady_glide(vehicle, path[0], speed=path[1])
            for key in ('glide_path.angle', 'glide_path.speed', 'glide_path.rp3'):
                r.replace(key, r.default(key))      # (the node shows the path used)
        surface = (HullSurface(r['surface.hull_radius'], waterplane=r['surface.waterplane'])
                   if r['surface.enabled'] else None)
        initial_float = r['initial.float']
        if initial_float and surface is None:
            initial_float = r.fallback('initial.float', True, 'needs surface.enabled', False,
                                       'starting on the glide path')
        nav = NavigationConfig(
            enabled=r['navigation.enabled'], heading_accel=r['navigation.heading_accel'],
            fix_max_depth=r['navigation.fix_max_depth'],
            surface_depth=r['navigation.surface_depth'], dive_depth=r['navigation.dive_depth'],
            min_dive_time=r['navigation.min_dive_time'], speed_std=r['navigation.speed_std'],
            current_drift=r['navigation.current_drift'],
            surface_min_time=r['navigation.surface_min_time'],
            use_current=r['navigation.use_current'], x0=r['initial.x'], y0=r['initial.y'],
            position_std=r['initial.x_std'])
        return cls(vehicle=vehicle, glide=eq, glide_path=path, surface=surface,
                   initial_float=initial_float, navigation=nav,
                   input_noise=tuple(r['input_noise']), noise_period=r['noise_period'],
                   state_noise=tuple(r['state_noise']), model=r['model'], x0=r['initial.x'],
                   x_std=r['initial.x_std'], wait_for_commands=r['lockstep.wait_for_commands'],
                   wait_timeout=r['lockstep.wait_timeout'],
                   command_reject_factor=r['command_reject_factor'],
                   max_command_delay=r['max_command_delay'], body_frame=r['body_frame'],
                   world_frame=r['world_frame'],
                   limits=InputLimits.from_reader(r, vehicle, r['body_frame'],
                                                  r['world_frame']),
                   max_variance=r['health.max_variance'], reinit_gap=r['health.reinit_gap'],
                   peer_timeout=r['diagnostics.peer_timeout'], problems=tuple(r.problems),
                   fallbacks=tuple(r.fallbacks.items()))

    def build(self, vehicle: Optional[Vehicle] = None) -> GlideObserver:
        """The filter, about the initial glide path: on the configured vehicle, or on
        ``vehicle`` (the glide path solved again for it)."""
        eq = self.glide
        if vehicle is None:
            vehicle = self.vehicle
        else:
            try:
                eq = steady_glide(vehicle, self.glide_path[0], speed=self.glide_path[1],
                                  rp3=self.glide_path[2])
            except GliderError as exc:
                raise ConfigError(f'glide_path on {vehicle.name}: {exc}') from exc
        plant = (SurfaceGliderModel(vehicle, self.surface, min_step=min(0.1, self.noise_period))
                 if self.surface is not None else None)
        x0 = (floating_state(vehicle, self.surface, x=self.x0) if self.initial_float
              else eq.state(x=self.x0))
        return GlideObserver(vehicle, eq, input_noise=self.input_noise,
                             noise_period=self.noise_period, x0=x0,
                             p0_std={'x': self.x_std}, model=self.model,
                             state_noise=dict(zip(STATE_NAMES, self.state_noise)), plant=plant)

    def build_guarded(self, vehicle: Optional[Vehicle] = None,
                      on_reset: Optional[Callable[[int, str, str, bool], None]] = None,
                      on_reject: Optional[Callable[[str, str], None]] = None,
                      nav: Optional[Navigator] = None,
                      on_fix: Optional[Callable[[tuple, str], None]] = None) -> GuardedFilter:
        """The filter (:meth:`build`) behind its health checks and resets, as the observer
        node and fast time run it.

        Parameters
        ----------
        vehicle : Vehicle, optional
            Fly the filter on this vehicle (as :meth:`build`); the health ranges are then
            its own, with the configured validation settings.
        on_reset, on_reject, on_fix : callable, optional
            As :class:`glider_estimator.health.GuardedFilter` takes them.
        nav : Navigator, optional
            The navigator (:meth:`build_navigator`) that takes heading, roll and the
            position fixes.

        Returns
        -------
        GuardedFilter
            Its ``core`` is the filter, its ``health`` the checks.
        """
        core = self.build(vehicle)
        limits = self.limits
        if vehicle is not None and vehicle is not self.vehicle:      # its own ranges
            limits = limits.with_vehicle(vehicle)
        return GuardedFilter(core, EstimatorHealth(limits, core.P, self.max_variance),
                             self.x0, self.reinit_gap, on_reset, on_reject, nav, on_fix)

    def build_navigator(self) -> Optional[Navigator]:
        """The navigator (:mod:`glider_estimator.navigation`), or None when
        ``navigation.enabled`` is false."""
        return self.navigation.build() if self.navigation.enabled else None
