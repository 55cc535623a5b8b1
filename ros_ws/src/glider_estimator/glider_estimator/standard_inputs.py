"""Standard ROS message inputs of the observer, as numbers (ROS-free).

A user's driver publishes ``sensor_msgs`` types, not ours. With the ``inputs.*``
parameters (:class:`InputsConfig`) the observer takes them instead of the native messages:

- ``inputs.attitude: imu`` -- ``sensor_msgs/Imu`` on ``sensors/imu``: its orientation
  quaternion gives the pitch (and roll and heading, :func:`imu_attitude`) with the
  variances of its ``orientation_covariance``;
- ``inputs.depth: pressure`` -- ``sensor_msgs/FluidPressure`` on ``sensors/pressure``:
  absolute pressure to depth with a water density (parameter, or the latest
  ``glider_msgs/WaterDensity`` on ``sensors/density``) and an atmospheric reference
  (:func:`pressure_to_depth`);
- ``inputs.fix: navsatfix`` -- ``sensor_msgs/NavSatFix`` on ``sensors/gps_fix`` (the topic
  of the Slocum import): latitude and longitude to the position x along the glide plane,
  by the flat-earth projection of :func:`glider_estimator.flight_analysis.local_en` about
  an origin (:func:`navsatfix_to_fix`).

Frames per REP-105: the observer's are ``map_ned`` (x north, y east, z down) and
``base_link_frd`` (x forward, y right, z down); angles are the ZYX (heading, pitch, roll)
Euler angles of base_link_frd in map_ned, pitch positive nose-up. ``sensor_msgs/Imu`` from
a ROS driver follows REP-103/REP-145 (``enu_flu``: the orientation of a forward-left-up
body in an east-north-up world), which is the default of ``inputs.imu_convention``;
``ned_frd`` takes a quaternion already in our frames.
"""

import dataclasses
import math
from typing import Any, Mapping, Optional, Sequence, Tuple

import numpy as np

from glider_dynamics.environment import G
from glider_estimator.flight_analysis import local_en
from glider_ros.config import Param, ParameterReader, finite, one_of, positive

#: Standard atmosphere at sea level [Pa]: the default atmospheric reference.
STANDARD_ATMOSPHERE = 101325.0
#: Closed ranges of a latitude and a longitude [deg] (``inputs.origin`` and a NavSatFix).
LATITUDE_RANGE, LONGITUDE_RANGE = (-90.0, 90.0), (-180.0, 360.0)

#: Open bounds of a water density [kg/m^3] (the parameter's and ``sensors/density``'s).
WATER_DENSITY_RANGE = (500.0, 2000.0)


def water_density(value) -> Optional[str]:
    """Check: a water density [kg/m^3], within :data:`WATER_DENSITY_RANGE`."""
    lo, hi = WATER_DENSITY_RANGE
    if positive(value) is not None or not lo < value < hi:
        return f'must be a water density in ({lo:g}, {hi:g}) kg/m^3'
    return None


SCHEMA = (
    Param('inputs.attitude', 'native', 'native: glider_msgs/Pitch on sensors/pitch; imu: '
          'sensor_msgs/Imu orientation on sensors/imu', one_of('native', 'imu')),
    Param('inputs.imu_convention', 'enu_flu', 'frames of the Imu orientation: enu_flu '
          '(REP-103, ROS drivers) or ned_frd (map_ned / base_link_frd)',
          one_of('enu_flu', 'ned_frd')),
    Param('inputs.attitude_std', 0.0017453292519943296,
          'attitude std [rad] where the Imu orientation covariance is unknown (a zero '
          'diagonal entry; all zero)', positive),
    Param('inputs.depth', 'native', 'native: glider_msgs/Depth on sensors/depth; pressure: '
          'sensor_msgs/FluidPressure on sensors/pressure', one_of('native', 'pressure')),
    Param('inputs.water_density', 1025.0, 'water density of the pressure-to-depth '
          'conversion [kg/m^3]', water_density),
    Param('inputs.density_topic', False, 'take the density from glider_msgs/WaterDensity on '
          'sensors/density once one arrives (until then inputs.water_density)'),
    Param('inputs.atmospheric_pressure', STANDARD_ATMOSPHERE,
          'absolute pressure at the surface [Pa], subtracted from the FluidPressure',
          finite),
    Param('inputs.depth_std', 0.01, 'depth std [m] when the FluidPressure variance is 0 '
          '(unknown)', positive),
    Param('inputs.fix', 'native', 'native: glider_msgs/PositionFix on sensors/position_fix; '
          'navsatfix: sensor_msgs/NavSatFix on sensors/gps_fix', one_of('native', 'navsatfix')),
    Param('inputs.origin', [math.nan, math.nan], 'latitude, longitude [deg] of the map_ned '
          'origin (NaN: the first fix)'),
    Param('inputs.plane_heading', 0.0, 'heading of the glide plane x axis [deg from north '
          'towards east]', finite),
    Param('inputs.fix_std', 2.0, 'fix std [m] when the NavSatFix covariance is unknown',
          positive),
)


class StandardInputError(ValueError):
    """A standard message that cannot be turned into a measurement (the message says why)."""


@dataclasses.dataclass(frozen=True)
class InputsConfig:
    """Which messages the observer takes, and their conversions (see :data:`SCHEMA`)."""

    attitude: str = 'native'
    imu_convention: str = 'enu_flu'
    attitude_std: float = 0.0017453292519943296
    depth: str = 'native'
    water_density: float = 1025.0
    density_topic: bool = False
    atmospheric_pressure: float = STANDARD_ATMOSPHERE
    depth_std: float = 0.01
    fix: str = 'native'
    origin: Optional[Tuple[float, float]] = None
    plane_heading: float = 0.0          # [rad]
    fix_std: float = 2.0
    problems: Tuple[str, ...] = ()
    #: ``(name, value used)`` of each parameter that fell back (the node writes them back).
    fallbacks: Tuple[Tuple[str, Any], ...] = ()

    SCHEMA = SCHEMA

    @classmethod
    def from_parameters(cls, mapping: Mapping = None, *, strict: bool = False
                        ) -> 'InputsConfig':
        """Validate the ``inputs.*`` parameters (missing keys: defaults; other keys of the
        observer are ignored here); ``strict`` raises :class:`ConfigError`."""
        mapping = {k: v for k, v in (mapping or {}).items() if k.startswith('inputs.')}
        r = ParameterReader(SCHEMA, mapping, strict)
        origin = r['inputs.origin']
        if not (isinstance(origin, (list, tuple)) and len(origin) == 2):
            origin = r.fallback('inputs.origin', origin, 'must be [latitude, longitude]')
        origin = [float(v) for v in origin]
        if all(map(math.isfinite, origin)):
            wrong = [f'{name} must be in [{lo:g}, {hi:g}] deg' for name, v, lo, hi in (
                ('latitude', origin[0], *LATITUDE_RANGE),
                ('longitude', origin[1], *LONGITUDE_RANGE))
                if not lo <= v <= hi]
            if wrong:
                r.fallback('inputs.origin', origin, ', '.join(wrong),
                           using='using the first fix')
                origin = None
            else:
                origin = tuple(origin)
        else:
            if any(map(math.isfinite, origin)):     # half an origin: a mistake
                r.fallback('inputs.origin', origin, 'give both coordinates, or NaN for both '
                           '(the first fix)', using='using the first fix')
            origin = None
        return cls(attitude=r['inputs.attitude'], imu_convention=r['inputs.imu_convention'],
                   attitude_std=r['inputs.attitude_std'], depth=r['inputs.depth'],
                   water_density=r['inputs.water_density'],
                   density_topic=bool(r['inputs.density_topic']),
                   atmospheric_pressure=r['inputs.atmospheric_pressure'],
                   depth_std=r['inputs.depth_std'], fix=r['inputs.fix'], origin=origin,
                   plane_heading=math.radians(r['inputs.plane_heading']),
                   fix_std=r['inputs.fix_std'], problems=tuple(r.problems),
                   fallbacks=tuple(r.fallbacks.items()))

    @property
    def replaced(self) -> set:
        """Native inputs that a standard one replaces (``pitch``, ``depth``,
        ``position_fix``)."""
        out = set()
        if self.attitude == 'imu':
            out.add('pitch')
        if self.depth == 'pressure':
            out.add('depth')
        if self.fix == 'navsatfix':
            out.add('position_fix')
        return out


# -- attitude ---------------------------------------------------------------------------------
#: R_ned_enu: NED components of an ENU vector (x <-> y swapped, z flipped).
_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: R_flu_frd: FLU components of an FRD vector (y and z flipped).
_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def quaternion_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(x, y, z, w)`` (ROS order).

    Raises
    ------
    StandardInputError
        On a non-finite quaternion or one whose norm is not within 10 % of 1 (a zero
        quaternion is what a driver without orientation often sends).
    """
    q = np.asarray(q, dtype=float)
    n = float(np.sqrt(np.sum(q * q))) if np.isfinite(q).all() else math.nan
    if not (math.isfinite(n) and abs(n - 1.0) < 0.1):
        raise StandardInputError(f'orientation quaternion {q.tolist()} is not a unit '
                                 'quaternion')
    x, y, z, w = q / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def ned_euler(q: Sequence[float], convention: str = 'enu_flu') -> Tuple[float, float, float]:
    """``(roll, pitch, heading)`` [rad] of base_link_frd in map_ned (ZYX Euler angles, pitch
    in [-pi/2, pi/2] positive nose-up, heading in [0, 2 pi) from north towards east) of
    the orientation quaternion ``q = (x, y, z, w)`` given in ``convention`` (``enu_flu``:
    a FLU body in an ENU world, REP-103; ``ned_frd``: ours)."""
    R = quaternion_matrix(q)
    if convention == 'enu_flu':
        R = _NED_ENU @ R @ _FLU_FRD
    elif convention != 'ned_frd':
        raise StandardInputError(f'unknown IMU convention {convention!r}')
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    heading = math.atan2(R[1, 0], R[0, 0]) % (2 * math.pi)
    return roll, pitch, heading


def imu_attitude(orientation: Sequence[float], covariance: Sequence[float],
                 convention: str = 'enu_flu', default_std: float = 0.0017453292519943296
                 ) -> Tuple[np.ndarray, np.ndarray]:
    """Roll, pitch and heading [rad] and their variances [rad^2] of a ``sensor_msgs/Imu``.

    Parameters
    ----------
    orientation : sequence of 4 float
        ``(x, y, z, w)``.
    covariance : sequence of 9 float
        ``orientation_covariance`` (row major, about x, y, z). Its diagonal is taken as
        the variances of roll, pitch and heading (what AHRS drivers report; the sign flips
        of ``enu_flu`` leave variances unchanged). A zero entry (all zero: the message's
        "unknown") is unknown: ``default_std`` ** 2 is used for it.
    convention : {'enu_flu', 'ned_frd'}
    default_std : float
        [rad].

    Raises
    ------
    StandardInputError
        When ``covariance[0]`` is -1 (the message has no orientation, sensor_msgs/Imu's
        convention), on a bad quaternion, or on negative or non-finite variances.
    """
    cov = np.asarray(covariance, dtype=float).reshape(-1)
    if cov.size != 9:
        raise StandardInputError(f'orientation_covariance has {cov.size} values, not 9')
    if cov[0] == -1.0:
        raise StandardInputError('the Imu message has no orientation '
                                 '(orientation_covariance[0] = -1)')
    angles = np.array(ned_euler(orientation, convention))
    var = cov[[0, 4, 8]]
    if not np.isfinite(var).all() or (var < 0).any():
        raise StandardInputError(f'orientation variances {var.tolist()} must be finite and '
                                 '>= 0')
    var = np.where(var > 0, var, default_std ** 2)     # a zero entry: that one unknown
    return angles, var


# -- depth ------------------------------------------------------------------------------------
def pressure_to_depth(pressure: float, variance: float, density: float,
                      atmospheric_pressure: float = STANDARD_ATMOSPHERE, g: float = G,
                      default_std: float = 0.01) -> Tuple[float, float]:
    """Depth [m] and its variance [m^2] of an absolute pressure (hydrostatic, uniform
    density): ``z = (p - p_atm) / (rho g)``.

    Parameters
    ----------
    pressure : float
        ``sensor_msgs/FluidPressure.fluid_pressure`` [Pa] (absolute).
    variance : float
        Its variance [Pa^2]; 0 is "unknown" (``default_std`` ** 2 is used).
    density : float
        Water density [kg/m^3].
    atmospheric_pressure : float
        The pressure at the surface [Pa] (default: the standard atmosphere).
    g : float
        [m/s^2].

    Raises
    ------
    StandardInputError
        On a non-finite pressure or a negative or non-finite variance.
    """
    p, var = float(pressure), float(variance)
    if not math.isfinite(p):
        raise StandardInputError(f'fluid_pressure {p} is not finite')
    if not (math.isfinite(var) and var >= 0.0):
        raise StandardInputError(f'pressure variance {var} must be finite and >= 0')
    scale = 1.0 / (float(density) * g)
    z = (p - atmospheric_pressure) * scale
    return z, (var * scale * scale if var > 0.0 else default_std ** 2)


# -- position fix -----------------------------------------------------------------------------
def navsatfix_to_fix(latitude: float, longitude: float, covariance: Sequence[float],
                     origin: Tuple[float, float], plane_heading: float = 0.0,
                     default_std: float = 2.0, covariance_known: bool = True,
                     diagonal_only: bool = False) -> Tuple[float, float, float, float]:
    """Position along the glide plane of a GPS fix.

    Parameters
    ----------
    latitude, longitude : float
        [deg].
    covariance : sequence of 9 float
        ``position_covariance`` [m^2], east-north-up row major (sensor_msgs/NavSatFix).
    origin : (float, float)
        Latitude and longitude [deg] of the map_ned origin.
    plane_heading : float
        Heading of the plane's x axis [rad from north towards east].
    covariance_known : bool
        False (``COVARIANCE_TYPE_UNKNOWN``): ``default_std`` [m] on each axis.
    diagonal_only : bool
        True (``COVARIANCE_TYPE_DIAGONAL_KNOWN``): only the diagonal of ``covariance`` is
        known; its other entries are not read.

    Returns
    -------
    x, variance, north, east : float
        x [m] along the plane, its variance [m^2], and the fix in map_ned [m] (the
        projection of :func:`glider_estimator.flight_analysis.local_en`).

    Raises
    ------
    StandardInputError
        For a latitude outside [-90, 90] deg or a longitude outside [-180, 360] deg (the
        range of ``inputs.origin``), or a variance along the plane that is not finite and
        > 0.
    """
    lat, lon = float(latitude), float(longitude)
    if not (LATITUDE_RANGE[0] <= lat <= LATITUDE_RANGE[1]            # (NaN too)
            and LONGITUDE_RANGE[0] <= lon <= LONGITUDE_RANGE[1]):
        raise StandardInputError(f'fix at latitude {lat}, longitude {lon} is not a position '
                                 '(latitude in [-90, 90], longitude in [-180, 360] deg)')
    east, north = local_en(lat, lon, origin[0], origin[1])
    east, north = float(east), float(north)
    # The unit vector of x in (east, north).
    u = np.array([math.sin(plane_heading), math.cos(plane_heading)])
    x = float(u @ [east, north])
    if covariance_known:
        C = np.asarray(covariance, dtype=float).reshape(3, 3)[:2, :2]
        if diagonal_only:
            C = np.diag(np.diag(C))
        var = float(u @ C @ u)
        if not (math.isfinite(var) and var > 0.0):
            raise StandardInputError(f'position variance along the plane {var} must be '
                                     'finite and > 0')
    else:
        var = default_std ** 2
    return x, var, north, east
