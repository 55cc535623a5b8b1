"""Messages recorded with another definition of their type, translated by field name into
the installed one (for ``replay``).

A bag keeps the definition each message was serialized with. When a type has changed since
(``glider_msgs/ActuatorCommand`` gained ``mass_mode``, ``rp1`` and ``rp3``), its recorded
bytes do not deserialize as the installed type. :class:`Translator` decodes them with the
recorded definition (mcap_ros2, no ROS types needed) and builds the installed message field
by field: a field the bag lacks keeps the installed default, one the installed type lacks
is dropped, and a field whose value the installed type cannot take makes the message
untranslatable (:class:`MigrationError`).
"""

import importlib
import re
from typing import Any, Dict, List, Tuple

from glider_bag.definitions import SEPARATOR, top_level_fields
from glider_bag.reader import decoder_for

_BOUNDS = re.compile(r'\[[^\]]*\]$|<=\d+$')


class MigrationError(ValueError):
    """A recorded message that cannot be translated into the installed type."""


def _normal(type_name: str) -> str:
    return type_name.replace('/msg/', '/')


def structure(definition: str) -> Dict[str, List[Tuple[str, str]]]:
    """``{type: [(field type, name)]}`` of every message of a ``ros2msg`` definition (the
    first under ``''``): what decides whether two definitions serialize alike (comments and
    constants left out)."""
    sections = definition.split('\n' + SEPARATOR)
    result = {'': [(_normal(t), n) for t, n in top_level_fields(sections[0])]}
    for section in sections[1:]:
        head, _, text = section.partition('\n')
        result[_normal(head.replace('MSG:', '', 1).strip())] = [
            (_normal(t), n) for t, n in top_level_fields(text)]
    return result


def _message_class(base: str):
    package, name = _normal(base).split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def _element(field_type: str) -> Tuple[str, bool]:
    """``(base type, is an array)`` of a rosidl field type such as ``sequence<pkg/T, 4>``,
    ``pkg/T[3]`` or ``double``."""
    if field_type.startswith('sequence<'):
        return field_type[len('sequence<'):-1].split(',')[0].strip(), True
    base = _BOUNDS.sub('', field_type)
    return base, base != field_type and field_type.endswith(']')


_FLOATS = frozenset(('float', 'double', 'long double'))
_INTS = frozenset(('int8', 'uint8', 'int16', 'uint16', 'int32', 'uint32', 'int64', 'uint64',
                   'octet', 'byte'))


def _primitive(base: str, value):
    """``value`` as the installed primitive ``base`` takes it (rclpy checks field types only
    when serializing), or TypeError."""
    base = base.split('<=')[0]
    if base in _FLOATS and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if base in _INTS and isinstance(value, int) and not isinstance(value, bool):
        return value
    if base == 'boolean' and isinstance(value, bool):
        return value
    if base in ('string', 'wstring') and isinstance(value, str):
        return value
    if base in _FLOATS | _INTS | {'boolean', 'string', 'wstring'}:
        raise TypeError(f'a {type(value).__name__}, not a {base}')
    return value


def convert(recorded: Any, cls, path: str = ''):
    """The installed message ``cls`` from a decoded ``recorded`` one, field by field.

    Raises
    ------
    MigrationError
        When a field's recorded value does not fit the installed field (naming it).
    """
    msg = cls()
    present = set(getattr(recorded, '__slots__', ()))
    for name, field_type in cls.get_fields_and_field_types().items():
        if name not in present:
            continue
        value = getattr(recorded, name)
        base, array = _element(field_type)
        try:
            if '/' in base:
                sub = _message_class(base)
                value = ([convert(v, sub, f'{path}{name}[{i}].') for i, v in enumerate(value)]
                         if array else convert(value, sub, f'{path}{name}.'))
            elif array and not isinstance(value, (bytes, bytearray)):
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

    def __init__(self, topic, cls, installed_definition: str):
        self.cls = cls
        self._decode = decoder_for(topic)
        old = dict((n, t) for t, n in structure(topic.definition)[''])
        new = dict((n, t) for t, n in structure(installed_definition)[''])
        #: Installed fields the recording lacks (left at their defaults), and recorded
        #: fields the installed type lacks (dropped).
        self.added = [n for n in new if n not in old]
        self.dropped = [n for n in old if n not in new]

    def __call__(self, data: bytes):
        try:
            recorded = self._decode(data)
        except Exception as exc:        # mcap_ros2 raises several kinds on bad bytes
            raise MigrationError(f'not decodable with the recorded definition: '
                                 f'{type(exc).__name__}: {exc}') from None
        return convert(recorded, self.cls)

    def describe(self) -> str:
        """One phrase: what the translation fills in and drops."""
        parts = []
        if self.added:
            parts.append('not in the bag, left at their defaults: ' + ', '.join(self.added))
        if self.dropped:
            parts.append('dropped: ' + ', '.join(self.dropped))
        return '; '.join(parts) or 'the same fields, another layout'


def needs_translation(recorded_definition: str, installed_definition: str) -> bool:
    """True when the recorded definition serializes otherwise than the installed one (an
    empty recorded definition, of a bag without schemas, is taken as the installed one)."""
    if not recorded_definition.strip():
        return False
    return structure(recorded_definition) != structure(installed_definition)
