"""Messages recorded with another definition of their type, translated by field name into
the installed one (for ``replay``).

A bag keeps the definition each message was serialized with. When a type has changed since
(``glider_msgs/ActuatorCommand`` gained ``mass_mode``, ``rp1`` and ``rp3``), its recorded
bytes do not deserialize as the installed type. :class:`Translator` decodes them with the
recorded definition (mcap_ros2, no ROS types needed) and builds the installed message field
by field: a field the bag lacks keeps the installed default, one the installed type lacks
is dropped, and a field whose recorded value the installed type cannot hold (another kind
of value, or out of its integer or float32 range) makes the message untranslatable
(:class:`MigrationError`), as does a message recorded where a number is installed or the
other way round.
"""

import contextlib
import functools
import importlib
import io
import math
from typing import Any, Dict, List, Optional, Tuple

from glider_bag.definitions import SEPARATOR, top_level_fields
from glider_bag.reader import decoder_for

_FLOAT32_MAX = 3.4028234663852886e38
_INT_RANGES = {'int8': (-2 ** 7, 2 ** 7 - 1), 'uint8': (0, 2 ** 8 - 1),
               'int16': (-2 ** 15, 2 ** 15 - 1), 'uint16': (0, 2 ** 16 - 1),
               'int32': (-2 ** 31, 2 ** 31 - 1), 'uint32': (0, 2 ** 32 - 1),
               'int64': (-2 ** 63, 2 ** 63 - 1), 'uint64': (0, 2 ** 64 - 1),
               'octet': (0, 255), 'byte': (0, 255), 'char': (0, 255)}
_FLOATS = ('float', 'double', 'long double')
_STRINGS = ('string', 'wstring')


class MigrationError(ValueError):
    """A recorded message that cannot be translated into the installed type."""


def _normal(type_name: str) -> str:
    return type_name.replace('/msg/', '/')


def structure(definition: str) -> Dict[str, List[Tuple[str, str]]]:
    """The fields of every message of a ``ros2msg`` definition.

    Parameters
    ----------
    definition : str
        The definition as an MCAP schema holds it (the type, then its dependencies).

    Returns
    -------
    dict
        ``{type: [(field type, name)]}``, the first message under ``''``: what decides
        whether two definitions serialize alike (comments and constants left out).
    """
    sections = definition.split('\n' + SEPARATOR)
    result = {'': [(_normal(t), n) for t, n in top_level_fields(sections[0])]}
    for section in sections[1:]:
        head, _, text = section.partition('\n')
        result[_normal(head.replace('MSG:', '', 1).strip())] = [
            (_normal(t), n) for t, n in top_level_fields(text)]
    return result


def needs_translation(recorded_definition: str, installed_definition: str,
                      encoding: str = 'ros2msg') -> bool:
    """Whether messages recorded with ``recorded_definition`` (schema ``encoding``) need a
    :class:`Translator` to be the installed type.

    Returns
    -------
    bool
        True when the fields differ from the installed definition's; False for the same
        fields, an empty recorded definition (a bag without schemas) or a schema that is
        not ``ros2msg`` (an IDL one: played as recorded, as before).
    """
    if encoding != 'ros2msg' or not recorded_definition.strip():
        return False
    return structure(recorded_definition) != structure(installed_definition)


def _message_class(base: str) -> type:
    package, name = _normal(base).split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


@functools.lru_cache(maxsize=None)
def _fields(cls: type) -> Tuple[Tuple[str, str, str, bool, Optional[type]], ...]:
    """``(name, rosidl type, base type, is an array, message class or None)`` per field."""
    fields = []
    for name, field_type in cls.get_fields_and_field_types().items():
        if field_type.startswith('sequence<'):
            base, array = field_type[len('sequence<'):-1].split(',')[0].strip(), True
        elif field_type.endswith(']'):
            base, array = field_type[:field_type.index('[')], True
        else:
            base, array = field_type, False
        base = base.split('<')[0]                   # string<256>: a bounded string
        fields.append((name, field_type, base, array,
                       _message_class(base) if '/' in base else None))
    return tuple(fields)


def _primitive(base: str, value: Any) -> Any:
    """``value`` as the installed primitive ``base`` holds it, or TypeError / ValueError
    (rclpy checks field types only when serializing, and wraps integers silently)."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if base in _FLOATS:
        if not number:
            raise TypeError(f'a {type(value).__name__}, not a {base}')
        value = float(value)
        if base == 'float' and math.isfinite(value) and abs(value) > _FLOAT32_MAX:
            raise ValueError('beyond the float32 range')
        return value
    if base in _INT_RANGES:
        if not (number and isinstance(value, int)):
            raise TypeError(f'a {type(value).__name__}, not a {base}')
        lo, hi = _INT_RANGES[base]
        if not lo <= value <= hi:
            raise ValueError(f'outside the {base} range [{lo}, {hi}]')
        return value
    if base == 'boolean' and not isinstance(value, bool):
        raise TypeError(f'a {type(value).__name__}, not a boolean')
    if base in _STRINGS and not isinstance(value, str):
        raise TypeError(f'a {type(value).__name__}, not a string')
    return value


def convert(recorded: Any, cls: type, path: str = '') -> Any:
    """The installed message ``cls`` from a decoded ``recorded`` one, field by field.

    Parameters
    ----------
    recorded : object
        A message decoded with its recorded definition (mcap_ros2's dynamic object).
    cls : type
        The installed message class.
    path : str
        The field path of ``recorded`` in the top message, for the errors (``'pose.'``).

    Returns
    -------
    object
        An instance of ``cls``: the recorded fields it has, the others at their defaults.

    Raises
    ------
    MigrationError
        When a field's recorded value does not fit the installed field (naming it).
    """
    if not hasattr(recorded, '__slots__'):
        raise MigrationError(f'field {path[:-1] or "?"}: recorded value {recorded!r:.60} is '
                             f'not a message ({cls.__module__.split(".")[0]}/'
                             f'{cls.__name__} installed)')
    msg = cls()
    present = set(recorded.__slots__)
    for name, field_type, base, array, sub in _fields(cls):
        if name not in present:
            continue
        value = getattr(recorded, name)
        try:
            if sub is not None:
                value = ([convert(v, sub, f'{path}{name}[{i}].') for i, v in enumerate(value)]
                         if array else convert(value, sub, f'{path}{name}.'))
            elif array and not isinstance(value, (bytes, bytearray)):
                if isinstance(value, str) or hasattr(value, '__slots__'):
                    raise TypeError(f'a {type(value).__name__}, not an array')
                value = [_primitive(base, v) for v in value]
            elif not array:
                value = _primitive(base, value)
            setattr(msg, name, value)
        except MigrationError:
            raise
        except (AssertionError, TypeError, ValueError, AttributeError) as exc:
            raise MigrationError(f'field {path}{name} ({field_type}): recorded value '
                                 f'{value!r:.60} does not fit ({exc or type(exc).__name__})'
                                 ) from None
    return msg


class Translator:
    """``translate(data) -> message`` of the installed type for the CDR ``data`` of a topic
    recorded with another definition.

    Parameters
    ----------
    topic : glider_bag.reader.TopicInfo
        The recorded topic (its type name and definition).
    cls : type
        The installed message class.
    installed_definition : str
        Its ``ros2msg`` definition (:func:`glider_bag.definitions.message_definition`).
    """

    def __init__(self, topic, cls: type, installed_definition: str):
        self.cls = cls
        # mcap_ros2's parser prints a line of its own on stderr before it raises on a
        # definition it cannot read: the caller says so, once, in its words.
        with contextlib.redirect_stderr(io.StringIO()):
            self._decode = decoder_for(topic)
        old, new = structure(topic.definition), structure(installed_definition)
        old_top = dict((n, t) for t, n in old[''])
        new_top = dict((n, t) for t, n in new[''])
        #: Installed fields the recording lacks (left at their defaults), recorded fields
        #: the installed type lacks (dropped), and those of another type.
        self.added = [n for n in new_top if n not in old_top]
        self.dropped = [n for n in old_top if n not in new_top]
        self.retyped = [n for n in new_top if n in old_top and old_top[n] != new_top[n]]
        #: Nested types whose fields changed.
        self.nested = sorted(k for k in new if k and k in old and old[k] != new[k])

    def __call__(self, data: bytes) -> Any:
        try:
            recorded = self._decode(data)
        except Exception as exc:        # mcap_ros2 raises several kinds on bad bytes
            raise MigrationError(f'not decodable with the recorded definition: '
                                 f'{type(exc).__name__}: {exc}') from None
        return convert(recorded, self.cls)

    def describe(self) -> str:
        """One phrase: what the translation fills in, drops and converts."""
        parts = []
        if self.added:
            parts.append('not in the bag, left at their defaults: ' + ', '.join(self.added))
        if self.dropped:
            parts.append('dropped: ' + ', '.join(self.dropped))
        if self.retyped:
            parts.append('of another type, converted where the values fit: '
                         + ', '.join(self.retyped))
        if self.nested:
            parts.append('changed nested types: ' + ', '.join(self.nested))
        return '; '.join(parts) or 'the same fields in another order'
