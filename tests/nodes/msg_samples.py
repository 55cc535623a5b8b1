"""Sample glider_msgs messages for the round-trip tests (used by msg_echo.py/msg_check.py).

The list of interfaces comes from the ament index (what rosidl actually generated), so a
type added to glider_msgs is exercised automatically, and fill() fails loudly on a field
type it does not know.
"""

import importlib
import math

from ament_index_python import get_resource

PACKAGE = 'glider_msgs'
COVARIANCE_SIZE = 11 * 11


def interfaces(package=PACKAGE):
    """(messages, services): sorted type names registered by rosidl for ``package``."""
    content, _ = get_resource('rosidl_interfaces', package)
    messages, services = set(), set()
    for line in content.splitlines():
        kind, _, filename = line.strip().partition('/')
        name = filename.rsplit('.', 1)[0]
        if kind == 'msg':
            messages.add(name)
        elif kind == 'srv':
            services.add(name)
    return sorted(messages), sorted(services)


def message_class(name, package=PACKAGE):
    return getattr(importlib.import_module(f'{package}.msg'), name)


def service_class(name, package=PACKAGE):
    return getattr(importlib.import_module(f'{package}.srv'), name)


def topic_suffix(name):
    """CamelCase type name -> snake_case topic name."""
    out = []
    for i, ch in enumerate(name):
        if ch.isupper() and i:
            out.append('_')
        out.append(ch.lower())
    return ''.join(out)


def fill(msg, seed):
    """Set every field of ``msg`` to a distinct, non-default value derived from ``seed``."""
    for k, (field, ftype) in enumerate(msg.get_fields_and_field_types().items(), 1):
        value = seed + k * 0.125
        if ftype == 'double':
            setattr(msg, field, value if k % 2 else -value)
        elif ftype == 'sequence<double>':
            n = COVARIANCE_SIZE if field == 'covariance' else 5
            setattr(msg, field, [value + i / 7.0 for i in range(n)])
        elif ftype in ('uint32', 'int32', 'uint64', 'int64'):
            setattr(msg, field, 7 + k + int(seed))
        elif ftype in ('uint8', 'octet'):
            setattr(msg, field, (7 + k + int(seed)) % 256)
        elif ftype == 'boolean':
            setattr(msg, field, True)
        elif ftype == 'string':
            setattr(msg, field, f'{field} {seed} \u00b0')
        elif ftype == 'std_msgs/Header':
            msg.header.stamp.sec = 1000 + int(seed)
            msg.header.stamp.nanosec = 123456789
            msg.header.frame_id = f'frame_{int(seed)}'
        elif '/' in ftype:
            fill(getattr(msg, field), seed + k)
        else:
            raise TypeError(f'{type(msg).__name__}.{field}: no sample value for type {ftype}')
    return msg


def all_finite(msg):
    """True if every float field (recursively) is finite."""
    for field, ftype in msg.get_fields_and_field_types().items():
        value = getattr(msg, field)
        if ftype == 'double' and not math.isfinite(value):
            return False
        if ftype == 'sequence<double>' and not all(math.isfinite(v) for v in value):
            return False
        if '/' in ftype and hasattr(value, 'get_fields_and_field_types') \
                and not all_finite(value):
            return False
    return True
