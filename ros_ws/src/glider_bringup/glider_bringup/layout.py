"""The glider nodes, and how a graph of them is laid out in processes (standard library
only).

A graph is a list of :class:`GraphNode` (a node of :data:`NODES`, its parameter files and
its ``-p`` overrides). :func:`node_specs` turns it into the launcher's specs for one of the
:data:`COMPOSE_MODES`:

``none``
    every node in a process of its own (``ros2 run PKG EXE --ros-args --params-file F
    -p NAME:=VALUE``), as they are deployed on a robot's computer one by one;
``onboard``
    the onboard nodes (:data:`ONBOARD`: observer, controller and mission, those of the
    graph) in one process, ``ros2 run glider_bringup compose observer controller ...``, the
    way they fly on the vehicle; the others in processes of their own;
``all``
    every node of the graph in one process.

A composed process gets every node's parameter files in one ``--ros-args`` block (each
file's ``/**/<node>`` section reaches its node only) and each node's overrides as
``-p NODE:NAME:=VALUE`` (see :mod:`glider_bringup.compose`), so that every node gets the
same parameters in each mode.
"""

from dataclasses import dataclass, field
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

from glider_bringup.launcher import NodeSpec

#: Node name -> (package, executable, node class as ``module:Class``), in the order in
#: which a composed process builds them.
NODES: Dict[str, Tuple[str, str, str]] = {
    'simulator': ('glider_sim', 'simulator', 'glider_sim.simulator_node:SimulatorNode'),
    'observer': ('glider_estimator', 'observer',
                 'glider_estimator.observer_node:ObserverNode'),
    'controller': ('glider_control', 'controller',
                   'glider_control.controller_node:ControllerNode'),
    'monitor': ('glider_sim', 'monitor', 'glider_sim.monitor_node:MonitorNode'),
    'mission': ('glider_control', 'mission', 'glider_control.mission_node:MissionNode'),
    'recorder': ('glider_bag', 'recorder', 'glider_bag.recorder_node:RecorderNode'),
    'live_view': ('glider_bag', 'live_view', 'glider_bag.live_view_node:LiveViewNode'),
    'flight_observer': ('glider_estimator', 'flight_observer',
                        'glider_estimator.flight_observer_node:FlightObserverNode'),
}
#: The nodes that fly on the vehicle.
ONBOARD = ('observer', 'controller', 'mission')
#: Groups of nodes that ``compose`` takes by name: ``all`` is the graph's nodes (the live
#: view, a viewer with a WebSocket server, only when named).
GROUPS = {'onboard': ('observer', 'controller'),
          'all': ('simulator', 'observer', 'controller', 'monitor', 'mission', 'recorder')}
COMPOSE_MODES = ('none', 'onboard', 'all')


@dataclass
class GraphNode:
    """One node of a graph: a name of :data:`NODES`, parameter files (in order) and
    overrides (``NAME -> VALUE`` as ``-p NAME:=VALUE`` gives them, YAML), applied after
    the files; ``env``: extra environment variables of its process."""

    name: str
    params_files: Sequence[str] = ()
    overrides: Mapping[str, str] = field(default_factory=dict)
    env: Optional[Mapping[str, str]] = None

    def __post_init__(self):
        if self.name not in NODES:
            raise ValueError(f'unknown node {self.name!r} (choose from {", ".join(NODES)})')


def separate_spec(node: GraphNode) -> NodeSpec:
    """The spec of ``node`` in a process of its own."""
    package, executable, _ = NODES[node.name]
    args = ['--ros-args']
    for path in node.params_files:
        args += ['--params-file', str(path)]
    for key, value in node.overrides.items():
        args += ['-p', f'{key}:={value}']
    return NodeSpec(package, executable, args, env=dict(node.env) if node.env else None)


def composed_spec(nodes: Sequence[GraphNode], name: str) -> NodeSpec:
    """The spec of one ``compose`` process holding ``nodes``, named ``name``."""
    args = [node.name for node in nodes]
    files: List[str] = []
    env: Dict[str, str] = {}
    for node in nodes:
        for key, value in node.overrides.items():
            args += ['-p', f'{node.name}:{key}:={value}']
        files += [str(path) for path in node.params_files]
        env.update(node.env or {})
    ros_args = ['--ros-args']
    for path in files:
        ros_args += ['--params-file', path]
    return NodeSpec('glider_bringup', 'compose', args + (ros_args if files else []),
                    name=name, env=env or None)


def node_specs(nodes: Sequence[GraphNode], compose: str = 'none') -> List[NodeSpec]:
    """The launcher specs of the graph ``nodes`` laid out as ``compose`` says (module
    docstring). ``none`` keeps the order of ``nodes``; ``onboard`` puts the onboard process
    where its first node was."""
    if compose not in COMPOSE_MODES:
        raise ValueError(f'compose must be one of {", ".join(COMPOSE_MODES)} '
                         f'(got {compose!r})')
    if compose == 'none':
        return [separate_spec(node) for node in nodes]
    if compose == 'all':
        return [composed_spec(_ordered(nodes), 'all')]
    onboard = [node for node in nodes if node.name in ONBOARD]
    specs: List[NodeSpec] = []
    for node in nodes:
        if node.name not in ONBOARD:
            specs.append(separate_spec(node))
        elif node is onboard[0]:
            specs.append(composed_spec(_ordered(onboard), 'onboard'))
    return specs


def process_of(specs: Sequence[NodeSpec], node: str) -> Optional[str]:
    """The name (launcher name: ``spec.name or spec.executable``) of the process in
    ``specs`` that runs ``node``; None when none does."""
    for spec in specs:
        if spec.package == 'glider_bringup' and spec.executable == 'compose':
            names = spec.args[:spec.args.index('--ros-args')] if '--ros-args' in spec.args \
                else spec.args
            if node in names:
                return spec.name or spec.default_name
        elif (spec.package, spec.executable) == NODES[node][:2]:
            return spec.name or spec.default_name
    return None


def _ordered(nodes: Sequence[GraphNode]) -> List[GraphNode]:
    order = list(NODES)
    return sorted(nodes, key=lambda node: order.index(node.name))
