"""Message definitions as rosbag2 stores them in MCAP schemas (ROS-free; no rclpy needed).

A schema of encoding ``ros2msg`` holds the full text of the type's installed ``.msg`` file,
comments included (rosbag2 keeps the file as it is), followed by every type it depends on,
each once, depth first and in sorted order, introduced by a line of 80 ``=`` and a line
``MSG: pkg/Type``::

    <text of glider_msgs/msg/Pitch.msg>
    ================================================================================
    MSG: std_msgs/Header
    <text of std_msgs/msg/Header.msg>
    ================================================================================
    MSG: builtin_interfaces/Time
    <text of builtin_interfaces/msg/Time.msg>

The files are found like ``ament_index_cpp::get_package_share_directory`` finds them:
``<prefix>/share/<pkg>/msg/<Type>.msg`` for the first prefix on ``AMENT_PREFIX_PATH`` that
registers the package.
"""

import os
import re
import struct

SEPARATOR = '=' * 80 + '\n'
PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'))
#: Field types of a .msg text, as rosbag2 finds them ("foo_msgs/Bar" in "foo_msgs/Bar[] bar").
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE = re.compile(rf'^({_NAME})/(?:({_NAME})/)?({_NAME})$')
_MAX_DEPTH = 50


class DefinitionError(LookupError):
    """A message type name that is malformed or whose .msg file cannot be found."""


def split_type(type_name):
    """``(package, namespace, name)`` of ``pkg/msg/Type`` or ``pkg/Type`` (namespace msg).

    Raises
    ------
    DefinitionError
        For a name of another form.
    """
    match = _TYPE.match(type_name or '')
    if not match:
        raise DefinitionError(f"message type name not understood: '{type_name}' "
                              "(expected pkg/msg/Type)")
    package, namespace, name = match.groups()
    return package, namespace or 'msg', name


def package_share(package, ament_prefix_path=None):
    """``<prefix>/share/<package>`` of the first prefix that registers ``package``."""
    path = os.environ.get('AMENT_PREFIX_PATH', '') if ament_prefix_path is None \
        else ament_prefix_path
    for prefix in path.split(os.pathsep):
        if prefix and os.path.isfile(os.path.join(
                prefix, 'share', 'ament_index', 'resource_index', 'packages', package)):
            return os.path.join(prefix, 'share', package)
    raise DefinitionError(f"package '{package}' not found on AMENT_PREFIX_PATH")


def installed_msg_text(type_name, ament_prefix_path=None):
    """Text of the installed ``.msg`` file of ``type_name``."""
    package, namespace, name = split_type(type_name)
    path = os.path.join(package_share(package, ament_prefix_path), namespace, name + '.msg')
    try:
        with open(path, encoding='utf-8') as stream:
            return stream.read()
    except OSError as exc:
        raise DefinitionError(f'no .msg definition of {type_name} ({path}: '
                              f'{exc.strerror})') from None


def msg_dependencies(text, package):
    """Sorted non-primitive field types of a .msg text, as ``pkg/Type``; a type without a
    package is taken from ``package``."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in PRIMITIVE_TYPES:
            continue
        found.add(name if '/' in name else f'{package}/{name}')
    return sorted(found)


def message_definition(type_name, source=installed_msg_text):
    """Full ``ros2msg`` definition of ``type_name`` (e.g. ``glider_msgs/msg/Pitch``) with its
    dependencies appended, as rosbag2 writes it into an MCAP schema.

    Parameters
    ----------
    source : callable
        ``source(type_name) -> str``, the .msg text of a type (default: the installed file).

    Raises
    ------
    DefinitionError
        When a type name is malformed or a definition cannot be found.
    """
    seen = set()

    def expand(name, depth):
        if depth <= 0:
            raise DefinitionError(f'definition of {type_name} nests too deeply')
        text = source(name)
        result = text
        for dep in msg_dependencies(text, split_type(name)[0]):
            if dep not in seen:
                seen.add(dep)
                result += '\n' + SEPARATOR + f'MSG: {dep}\n' + expand(dep, depth - 1)
        return result

    return expand(type_name, _MAX_DEPTH)


def top_level_fields(definition):
    """``[(type, name)]`` of the fields of the first message of a definition (constants,
    comments and the appended dependencies left out)."""
    text = definition.split('\n' + SEPARATOR, 1)[0]
    fields = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        constant = len(tokens) > 2 and tokens[2].startswith('=')
        if len(tokens) < 2 or '=' in tokens[1] or constant:
            continue        # a constant (TYPE NAME=VALUE) or a malformed line
        fields.append((tokens[0], tokens[1]))
    return fields


def has_header(definition):
    """True when the message starts with a ``std_msgs/Header`` (so its stamp leads the CDR)."""
    fields = top_level_fields(definition)
    return bool(fields) and fields[0][0] in ('std_msgs/Header', 'std_msgs/msg/Header')


def cdr_header_stamp(data):
    """Header stamp [ns] of a CDR-serialized message that starts with a std_msgs/Header, or
    None when the data is too short or of an unknown encapsulation."""
    if len(data) < 12 or data[0] != 0:
        return None
    kind = data[1]
    if kind not in (0, 1, 6, 7):       # CDR / CDR2, big or little endian, plain structs
        return None
    sec, nanosec = struct.unpack_from('<iI' if kind & 1 else '>iI', data, 4)
    if sec < 0:
        return None
    return sec * 1_000_000_000 + nanosec
