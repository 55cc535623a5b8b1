"""``compose``: several glider nodes in one process, on one executor (like ROS 2's
``composed.py`` demo).

Usage::

    ros2 run glider_bringup compose WHAT [WHAT ...] [-p NODE:NAME:=VALUE ...] \\
        [--ros-args ...]

``WHAT`` is a node (simulator, observer, controller, monitor, mission, recorder, live_view,
flight_observer) or a group: ``onboard`` (observer and controller, the nodes that fly on the
vehicle; add ``mission`` for a mission) or ``all`` (every node of the graph: simulator,
observer, controller, monitor, mission, recorder). The nodes are built in that order, whatever the
order given, and spin on one executor (glider_ros.node_tools.spin): messages between them
stay in the process (no DDS transport, no other process to wake), each callback runs to
the end before the next, and a node that ends (``end_run``: the simulator after its
``duration``, the mission when it is complete) ends the process once every node has
handled what was already delivered to it (each gets ``drain_on_stop``, so the monitor still
takes the last step's estimate and command, as it would with the nodes in processes of
their own); each node's ``on_shutdown`` then runs (the monitor writes its files, the
recorder closes its bag).

Parameters: ``--ros-args`` applies to every node of the process, as to any process:
``-r __ns:=/glider``, ``-p use_sim_time:=true``, and ``--params-file FILE``, whose
``/**/<node>`` sections reach their nodes only. A ``-p NAME:=VALUE`` after ``--ros-args``
would set NAME on *every* node; give a per-node value before ``--ros-args`` as
``-p NODE:NAME:=VALUE`` (the value in YAML, as ``-p`` takes it), which becomes a parameter
override of that node (rclpy's ``parameter_overrides``), applied after the files::

    ros2 run glider_bringup compose all -p simulator:duration:=120.0 \\
        -p monitor:out_dir:=runs/x --ros-args -r __ns:=/glider -p use_sim_time:=true \\
        --params-file simulator.yaml --params-file observer.yaml ...

Usage errors: one line on stderr, exit status 2.
"""

import functools
import importlib
import sys
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from glider_bringup.layout import GROUPS, NODES


class ComposeError(ValueError):
    """Bad usage of ``compose``."""


def parse_args(argv: Sequence[str]) -> Tuple[List[str], Dict[str, Dict[str, object]]]:
    """``(node names in build order, {node: {NAME: value}})`` from the arguments before
    ``--ros-args``. Raises :class:`ComposeError` on bad usage."""
    argv = list(argv)
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    wanted, overrides = set(), {}
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg in ('-h', '--help'):
            print(__doc__)
            raise SystemExit(0)
        if arg == '-p':
            if i + 1 >= len(argv):
                raise ComposeError('-p needs NODE:NAME:=VALUE')
            node, name, value = _override(argv[i + 1])
            overrides.setdefault(node, {})[name] = value
            i += 2
            continue
        if arg.startswith('-'):
            raise ComposeError(f"unknown option '{arg}' (see --help)")
        if arg in GROUPS:
            wanted.update(GROUPS[arg])
        elif arg in NODES:
            wanted.add(arg)
        else:
            raise ComposeError(f"unknown node or group '{arg}' (nodes: {', '.join(NODES)}; "
                               f"groups: {', '.join(GROUPS)})")
        i += 1
    if not wanted:
        raise ComposeError('nothing to compose: name nodes or a group (onboard, all)')
    stray = sorted(set(overrides) - wanted)
    if stray:
        raise ComposeError(f"-p for {', '.join(stray)}, which is not composed here")
    return [name for name in NODES if name in wanted], overrides


def _override(text: str) -> Tuple[str, str, object]:
    node, sep, rest = text.partition(':')
    name, eq, raw = rest.partition(':=')
    if not sep or not eq or not name or node not in NODES:
        hint = (' (a -p NAME:=VALUE for every node goes after --ros-args)'
                if ':=' in text and node not in NODES else '')
        raise ComposeError(f"-p {text}: expected NODE:NAME:=VALUE with NODE one of "
                           f"{', '.join(NODES)}{hint}")
    import yaml
    try:
        value = yaml.safe_load(raw) if raw.strip() else ''
    except yaml.YAMLError as exc:
        raise ComposeError(f'-p {text}: the value is not YAML ({exc.problem})') from None
    return node, name, _parameter_value(text, value)


def _parameter_value(text: str, value):
    """A value a ROS parameter can hold (as ``-p`` would read it)."""
    if value is None:
        return ''           # `-p name:=` is an empty string
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, list) and value:
        kinds = {type(v) for v in value}
        if kinds <= {int, float}:
            return [float(v) for v in value] if float in kinds else value
        if kinds in ({bool}, {str}):
            return value
    raise ComposeError(f'-p {text}: a parameter is a bool, number, string or a non-empty '
                       'list of one of them')


#: How long, at most, every node of a composed process goes on handling what was already
#: delivered to it once the process stops [s wall] (glider_ros.node_tools.spin's
#: ``drain_on_stop``): in processes of their own the others would still take the last step.
COMPOSED_DRAIN = 2.0


def node_factories(names: Sequence[str], overrides: Dict[str, Dict[str, object]]):
    """One factory per node (``factory(startup_errors=...)`` builds it), with its overrides
    as rclpy ``parameter_overrides`` and ``drain_on_stop`` at least :data:`COMPOSED_DRAIN`."""
    from rclpy.parameter import Parameter
    factories = []
    for name in names:
        module, cls = NODES[name][2].split(':')
        node_class = getattr(importlib.import_module(module), cls)
        params = [Parameter(key, value=value) for key, value in overrides.get(name, {}).items()]
        factories.append(functools.partial(_composed, node_class, params))
    return factories


def _composed(node_class, params, startup_errors=(), **node_options):
    node = node_class(startup_errors=startup_errors, **node_options,
                      **({'parameter_overrides': params} if params else {}))
    # rclpy ignores an override the node does not declare without a word, as it does a
    # name on the command line (glider_ros.node_tools.report_unknown_parameters, which
    # sees the --ros-args block only): a misspelt -p NODE:NAME is rejected the same way.
    for p in params:
        if not p.name.startswith('qos_overrides.') and not node.has_parameter(p.name):
            fqn = node.get_fully_qualified_name()
            node.rejections.reject('parameter', f'{p.name} (given with -p {node.get_name()}:'
                                   f'{p.name}) is not a parameter of {fqn}: ignored')
    node.drain_on_stop = max(getattr(node, 'drain_on_stop', 0.0), COMPOSED_DRAIN)
    return node


def main(args: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run glider_bringup compose``."""
    argv = list(sys.argv if args is None else args)
    prog = Path(argv[0]).name if argv else 'compose'
    try:
        names, overrides = parse_args(argv[1:])
    except ComposeError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    from glider_ros.node_tools import spin
    # Only the --ros-args blocks go to rclpy (which would read NODE:NAME:=VALUE outside
    # them as a remap rule of the deprecated syntax).
    ros = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    return spin(node_factories(names, overrides), argv[:1] + ros)
