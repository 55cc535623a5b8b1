"""A DDS domain of one's own: for test sessions and benchmarks that start ROS processes on a
shared machine (nothing imports rclpy).

Each session picks a ``ROS_DOMAIN_ID`` from its process id, skipping domains that a local
participant already uses, and discovers on localhost only, so that two runs on one machine
neither see nor disturb each other. Its processes use the Fast DDS timing of
share/glider_bringup/config/fastdds.xml (:data:`DDS_PROFILES`; the file says why).
"""

import os
import socket
from typing import Callable, Mapping, Optional

# DDS domains the sessions may use. 0 (everybody's default) is left alone; the upper bound
# keeps Fast DDS's UDP ports (7400 + 250 * domain + ...) below the Linux ephemeral range.
MIN_DOMAIN_ID = 1
MAX_DOMAIN_ID = 101
#: Environment variable that forces the domain of a session.
DOMAIN_ENV = 'GLIDER_TEST_DOMAIN_ID'
#: Settings that would let a session's processes discover (or be discovered by) other hosts
#: or domains, or change the DDS set-up from outside; removed from its environment.
CLEARED_ROS_VARS = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER',
                    'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def domain_from_seed(seed: int) -> int:
    """Map any integer (e.g. a pid) onto MIN_DOMAIN_ID..MAX_DOMAIN_ID."""
    return MIN_DOMAIN_ID + seed % (MAX_DOMAIN_ID - MIN_DOMAIN_ID + 1)


def next_domain(domain_id: int, step: int = 1) -> int:
    """The domain ``step`` places after ``domain_id``, wrapping inside the range."""
    return domain_from_seed(domain_id - MIN_DOMAIN_ID + step)


def other_domain(domain_id: int) -> int:
    """A domain different from ``domain_id`` and far from it (for isolation tests)."""
    return next_domain(domain_id, (MAX_DOMAIN_ID - MIN_DOMAIN_ID + 1) // 2)


def domain_port_free(domain_id: int) -> bool:
    """True if no local DDS participant seems to use ``domain_id``.

    Probes the unicast metatraffic port of participant 0 of that domain (RTPS port
    mapping: 7400 + 250 * domain + 10), which the first participant on a host binds.
    """
    port = 7400 + 250 * domain_id + 10
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(('0.0.0.0', port))
        except OSError:
            return False
    return True


def choose_domain_id(seed: int, environ: Mapping[str, str] = os.environ,
                     is_free: Callable[[int], bool] = domain_port_free) -> int:
    """Domain id for one session.

    ``$GLIDER_TEST_DOMAIN_ID`` wins if set (must be an integer in 0..232). Otherwise start
    from the seed (e.g. the process id) and take the first domain that ``is_free``, so two
    sessions on one machine use different domains.
    """
    forced = environ.get(DOMAIN_ENV)
    if forced not in (None, ''):
        try:
            value = int(forced)
        except ValueError:
            raise ValueError(f'{DOMAIN_ENV}={forced!r} is not an integer') from None
        if not 0 <= value <= 232:
            raise ValueError(f'{DOMAIN_ENV}={value} is outside 0..232')
        return value
    first = domain_from_seed(seed)
    candidate = first
    for step in range(MAX_DOMAIN_ID - MIN_DOMAIN_ID + 1):
        candidate = next_domain(first, step)
        if is_free(candidate):
            return candidate
    return first


#: The Fast DDS profiles file of a session (installed as share/glider_bringup/config).
DDS_PROFILES = ('glider_bringup', 'config', 'fastdds.xml')
#: The variables naming it (Fast DDS 2.x reads the first, 3.x the second).
DDS_PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def dds_profiles_file() -> Optional[str]:
    """The installed :data:`DDS_PROFILES` file, or None when glider_bringup is not installed."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory(DDS_PROFILES[0]), *DDS_PROFILES[1:])
    except (ImportError, LookupError, ValueError):
        return None
    return path if os.path.isfile(path) else None


def isolated_ros_env(domain_id: int, base: Optional[Mapping[str, str]] = None) -> dict:
    """Environment for the ROS processes of a session: own domain, localhost discovery, the
    session's Fast DDS timing (:func:`dds_profiles_file`)."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    for name in CLEARED_ROS_VARS:
        env.pop(name, None)
    profiles = dds_profiles_file()
    if profiles is not None:
        env.update({name: profiles for name in DDS_PROFILE_VARS})
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env
