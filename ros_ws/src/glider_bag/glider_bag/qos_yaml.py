"""``offered_qos_profiles`` as rosbag2 (Jazzy, metadata version 9) writes it (ROS-free).

An MCAP channel written by rosbag2 carries the QoS profiles its publishers offered, as a
YAML sequence in its ``offered_qos_profiles`` metadata, policies by name and durations as
``sec``/``nsec``::

    - history: unknown
      depth: 0
      reliability: reliable
      durability: transient_local
      deadline:
        sec: 9223372036
        nsec: 854775807
      lifespan:
        sec: 9223372036
        nsec: 854775807
      liveliness: automatic
      liveliness_lease_duration:
        sec: 9223372036
        nsec: 854775807
      avoid_ros_namespace_conventions: false

(``unknown`` history and depth 0 are what discovery reports of a remote publisher; the
durations are rmw's "infinite".) A profile here is a dict with those keys, durations in
integer nanoseconds; :func:`profile_from_qos` makes one from an rclpy ``QoSProfile``.
"""

import yaml

NS = 1_000_000_000
#: rmw's RMW_DURATION_INFINITE: INT64_MAX nanoseconds.
INFINITE_NS = 2 ** 63 - 1
#: rmw enum values and the names rosbag2 gives them (rmw_qos_*_policy_to_str).
HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
               4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
              4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
              5: 'best_available'}
POLICIES = {'history': HISTORY, 'reliability': RELIABILITY, 'durability': DURABILITY,
            'liveliness': LIVELINESS}
DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
        'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


class QosFormatError(ValueError):
    """offered_qos_profiles text that is not a sequence of QoS profiles."""


def _policy_name(kind, value):
    names = POLICIES[kind]
    if isinstance(value, str):
        value = value.lower()
        if value not in names.values():
            raise QosFormatError(f'unknown {kind} policy {value!r}')
        return value
    return names.get(int(value), 'unknown')


def _nanoseconds(value):
    if isinstance(value, dict):
        return int(value['sec']) * NS + int(value['nsec'])
    return int(getattr(value, 'nanoseconds', value))


def profile_from_qos(qos):
    """Profile dict of an rclpy ``QoSProfile`` (or anything with its attributes)."""
    return {
        'history': _policy_name('history', qos.history),
        'depth': int(qos.depth),
        'reliability': _policy_name('reliability', qos.reliability),
        'durability': _policy_name('durability', qos.durability),
        'deadline': _nanoseconds(qos.deadline),
        'lifespan': _nanoseconds(qos.lifespan),
        'liveliness': _policy_name('liveliness', qos.liveliness),
        'liveliness_lease_duration': _nanoseconds(qos.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def normalize(profile):
    """A complete profile dict from a partial one (names or rmw numbers; durations in ns
    or ``{sec, nsec}``); missing policies are rmw's defaults as discovery reports them."""
    out = {'history': 'unknown', 'depth': 0, 'reliability': 'unknown',
           'durability': 'unknown', 'deadline': INFINITE_NS, 'lifespan': INFINITE_NS,
           'liveliness': 'automatic', 'liveliness_lease_duration': INFINITE_NS,
           'avoid_ros_namespace_conventions': False}
    for key, value in profile.items():
        if key in POLICIES:
            out[key] = _policy_name(key, value)
        elif key in DURATIONS:
            out[key] = _nanoseconds(value)
        elif key == 'depth':
            out[key] = int(value)
        elif key == 'avoid_ros_namespace_conventions':
            out[key] = bool(value)
    return out


def dump_profiles(profiles):
    """The ``offered_qos_profiles`` YAML text of a list of profiles (dicts or rclpy
    QoSProfiles), laid out as yaml-cpp writes it."""
    profiles = [normalize(p if isinstance(p, dict) else profile_from_qos(p)) for p in profiles]
    if not profiles:
        return '[]'
    lines = []
    for p in profiles:
        first = True
        for key in KEYS:
            lead = '- ' if first else '  '
            first = False
            value = p[key]
            if key in DURATIONS:
                lines.append(f'{lead}{key}:')
                lines.append(f'    sec: {value // NS}')
                lines.append(f'    nsec: {value % NS}')
            elif isinstance(value, bool):
                lines.append(f'{lead}{key}: {"true" if value else "false"}')
            else:
                lines.append(f'{lead}{key}: {value}')
    return '\n'.join(lines)


def load_profiles(text):
    """Profiles of an ``offered_qos_profiles`` text: rosbag2's string form (version 9) or
    its older numeric form; empty text gives [].

    Raises
    ------
    QosFormatError
    """
    if not text or not text.strip():
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise QosFormatError(f'offered_qos_profiles is not YAML: {exc}') from None
    if data is None:
        return []
    if not isinstance(data, list) or not all(isinstance(p, dict) for p in data):
        raise QosFormatError('offered_qos_profiles is not a sequence of profiles')
    try:
        return [normalize(p) for p in data]
    except (KeyError, TypeError, ValueError) as exc:
        raise QosFormatError(f'bad QoS profile in offered_qos_profiles: {exc}') from None


def adapted_request(profiles):
    """``(reliability, durability)`` a subscriber (or a replaying publisher) should use to
    match every offer, as rosbag2 adapts: reliable only when all offers are reliable,
    transient_local only when all are; (reliable, volatile) without offers."""
    if not profiles:
        return 'reliable', 'volatile'
    # The same rule as the nodes' adaptive inputs (one home: glider_ros.input_qos).
    from glider_ros.input_qos import choose
    return choose([(p['reliability'], p['durability']) for p in profiles])
