"""ROS parameter files read without ROS (no rclpy): one node's parameters, flattened.

``node_parameters(paths, node)`` gives what ``--params-file`` would give the node: the
``ros__parameters`` of every section of the files whose name matches the node (``/**``,
``/**/<node>``, ``/<ns>/<node>``, with rcl's wildcards: ``*`` one name, ``**`` any
number; the namespace defaults to the graph's ``/glider``), flattened as ``a.b`` (the
names ``-p a.b:=v`` sets), later sections and later files winning; then ``k:=v``
overrides, whose values are YAML as on the ROS command line.
The fast-time runner, the in-process tests and the benchmarks build the cores from the same
files the nodes are launched with.
"""

import os
from pathlib import Path
from typing import Iterable, Union

import re

import yaml

from glider_ros.config import ConfigError


class _Loader(yaml.SafeLoader):
    """YAML as rcl reads parameters: also ``1e-05`` is a number (YAML 1.1 wants a dot)."""


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$'),
    list('-+0123456789'))


def _load(text):
    return yaml.load(text, Loader=_Loader)


#: The namespace of the node graph.
NAMESPACE = '/glider'


class ParameterFileError(ConfigError):
    """A parameter file cannot be read, or is not a ROS parameter file (message names it)."""


def _flatten(tree, prefix='', out=None):
    out = {} if out is None else out
    for key, value in tree.items():
        if isinstance(value, dict):
            _flatten(value, f'{prefix}{key}.', out)
        else:
            out[prefix + str(key)] = value
    return out


def _match(pattern, name):
    """rcl's node-name matching: ``*`` one token, ``**`` any number of tokens."""
    p = [t for t in pattern.strip('/').split('/') if t]
    n = [t for t in name.strip('/').split('/') if t]

    def go(i, j):
        if i == len(p):
            return j == len(n)
        if p[i] == '**':
            return any(go(i + 1, k) for k in range(j, len(n) + 1))
        if j < len(n) and (p[i] == '*' or p[i] == n[j]):
            return go(i + 1, j + 1)
        return False
    return go(0, 0)


def read_file(path: Union[str, Path]) -> dict:
    """The top-level mapping of a parameter file; raise :class:`ParameterFileError`."""
    try:
        text = Path(path).read_text(encoding='utf-8')
    except FileNotFoundError as exc:
        raise ParameterFileError(f'parameter file {path}: no such file') from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterFileError(f'parameter file {path}: cannot be read ({exc})') from exc
    try:
        data = _load(text)
    except yaml.YAMLError as exc:
        raise ParameterFileError(f'parameter file {path} is not valid YAML: '
                                 + ' '.join(str(exc).split())) from exc
    if data is None:
        return {}
    if not isinstance(data, dict) or not all(
            isinstance(v, dict) and isinstance(v.get('ros__parameters', {}), dict)
            for v in data.values()):
        raise ParameterFileError(f'parameter file {path}: not a ROS parameter file (node '
                                 'names mapping to ros__parameters)')
    return data


def parse_override(item: str):
    """``(key, value)`` of a ``key:=value`` override (the value parsed as YAML)."""
    key, sep, text = item.partition(':=')
    if not sep or not key:
        raise ConfigError(f'override {item!r}: expected key:=value')
    try:
        value = _load(text) if text.strip() else ''
    except yaml.YAMLError as exc:
        raise ConfigError(f'override {item!r}: the value is not valid YAML') from exc
    return key.strip(), value


def node_parameters(paths: Union[str, Path, Iterable[Union[str, Path]]], node: str,
                    overrides: Iterable[str] = (), namespace: str = NAMESPACE) -> dict:
    """The parameters of ``node`` in the ROS parameter files ``paths`` (see the module
    docstring), then the ``k:=v`` ``overrides``; {} when nothing applies.

    Parameters
    ----------
    paths : path or sequence of paths
        Parameter files, in the order ``--params-file`` would be given.
    node : str
        The node name.
    overrides : sequence of str
        ``key:=value`` items, as ``-p`` takes them.
    namespace : str
        The node's namespace (default ``/glider``, where the graph runs).

    Raises
    ------
    ParameterFileError
        For a file that cannot be read or is not a parameter file; ConfigError for a bad
        override.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    fqn = f'{namespace.rstrip("/")}/{node}'
    out = {}
    for path in paths:
        for name, section in read_file(path).items():
            if _match(str(name), fqn):
                _flatten(section.get('ros__parameters') or {}, out=out)
    for item in overrides:
        key, value = parse_override(item)
        out[key] = value
    return out


#: The ``--ros-args`` flags that take a value, besides ``-p``/``--param`` and
#: ``--params-file`` (rcl's arguments; ``--log-level`` and the like).
_FLAGS_WITH_VALUE = ('-r', '--remap', '-e', '--enclave', '--log-level', '--log-file-name',
                     '--log-config-file')


def ros_arguments(args: Iterable[str]) -> tuple:
    """The parameter files and ``k:=v`` overrides of a command line's ``--ros-args`` parts.

    Parameters
    ----------
    args : sequence of str
        A command line as ``rclpy.init`` takes it (``sys.argv``).

    Returns
    -------
    (list of str, list of str)
        The ``--params-file`` paths and the ``-p``/``--param`` items, in their order.
    """
    files, overrides = [], []
    args = list(args)
    inside, i = False, 0
    while i < len(args):
        arg = args[i]
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif inside and i + 1 < len(args) and arg in ('-p', '--param', '--params-file'):
            (files if arg == '--params-file' else overrides).append(args[i + 1])
            i += 1
        elif inside and arg in _FLAGS_WITH_VALUE:
            i += 1
        i += 1
    return files, overrides


def addressed_parameters(paths: Iterable[Union[str, Path]], fqn: str) -> dict:
    """The parameters the files ``paths`` give the node ``fqn`` by its name: in sections
    whose pattern ends in the node's own name (``/**/observer``, ``/glider/observer``), not
    in wildcard sections (``/**``), which address every node and so hold names meant for
    some only. ``{flat name: path}``; files that cannot be read are left out (the node
    reports them at start: :func:`params_file_problem`)."""
    node = fqn.rstrip('/').rsplit('/', 1)[-1]
    out = {}
    for path in paths:
        try:
            sections = read_file(path)
        except ParameterFileError:
            continue
        for name, section in sections.items():
            if str(name).rstrip('/').rsplit('/', 1)[-1] == node and _match(str(name), fqn):
                for key in _flatten(section.get('ros__parameters') or {}):
                    out.setdefault(key, str(path))
    return out


def params_file_problem(path: str) -> str:
    """What is wrong with a ``--params-file`` that rcl could not parse, in a few words:
    missing, unreadable, not UTF-8 text, or malformed."""
    if not os.path.exists(path):
        return f'parameters file {path} not found'
    try:
        with open(path, 'rb') as stream:
            data = stream.read()
    except OSError as exc:
        return f'parameters file {path} cannot be read ({exc.strerror})'
    try:
        data.decode('utf-8')
    except UnicodeDecodeError as exc:
        return f'parameters file {path} is not UTF-8 text ({exc.reason} at byte {exc.start})'
    return f'malformed parameters file {path}'
