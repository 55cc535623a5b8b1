"""A parameter given on the command line that no node declares (rclpy ignores it without a
word): rejected, logged and counted at start, and the node runs on."""

import pytest

from glider_ros.param_files import addressed_parameters, ros_arguments
from ros_testing import REPO_ROOT

SRC = REPO_ROOT / 'ros_ws' / 'src'


def test_ros_arguments_are_the_files_and_overrides_of_the_ros_args_parts():
    args = ['prog', 'x', '-p', 'not:=ros', '--ros-args', '-r', '__ns:=/glider',
            '--params-file', 'a.yaml', '-p', 'k:=1', '--log-level', 'debug',
            '--param', 'j.k:=[1, 2]', '--', '--params-file', 'not.yaml',
            '--ros-args', '--params-file', 'b.yaml', '-e', '/enclave']
    assert ros_arguments(args) == (['a.yaml', 'b.yaml'], ['k:=1', 'j.k:=[1, 2]'])
    assert ros_arguments(['prog']) == ([], [])
    assert ros_arguments(['prog', '--ros-args', '-p']) == ([], [])     # rcl refuses it


def test_addressed_parameters_are_those_of_sections_naming_the_node(tmp_path):
    """``/**/observer`` and ``/glider/observer`` name the node; ``/**`` addresses every
    node, so its names are not checked; ``/other/observer`` is another node."""
    a = tmp_path / 'a.yaml'
    a.write_text('/**:\n  ros__parameters:\n    anything: 1\n'
                 '/**/observer:\n  ros__parameters:\n    model: linear\n'
                 '    lockstep:\n      wait_timeout: 2.0\n'
                 '/other/observer:\n  ros__parameters:\n    elsewhere: 1\n'
                 '/glider/*:\n  ros__parameters:\n    wild: 1\n')
    b = tmp_path / 'b.yaml'
    b.write_text('/glider/observer:\n  ros__parameters:\n    depht_std: 0.1\n')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('/**:\n  ros__parameters:\n    period: [0.1\n')
    assert addressed_parameters([a, broken, b], '/glider/observer') == {
        'model': str(a), 'lockstep.wait_timeout': str(a), 'depht_std': str(b)}
    assert addressed_parameters([a], '/glider/controller') == {}


def _node(cls, args):
    """``cls`` built in a context of its own initialised with ``args``; the rejections it
    logs are recorded (``said``)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    context = Context()
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = cls(context=context)
    node.said = []
    reject = node.rejections.reject

    def recorded(kind, message):
        node.said.append((kind, message))
        reject(kind, message)
    node.rejections.reject = recorded
    return node, context


def _observer():
    from glider_estimator.observer_node import ObserverNode
    return ObserverNode


def test_a_misspelt_parameter_is_rejected_and_the_node_runs_on(
        tmp_path, ros_workspace, ros_domain_id):
    """A typo in a ``--params-file`` section of the node, and a ``-p`` name no node has:
    one rejected-parameter line each, naming it (and the file), counted; the names the
    node has, ``use_sim_time`` and ``qos_overrides.*`` are not."""
    from glider_ros.node_tools import report_unknown_parameters
    params = tmp_path / 'observer.yaml'
    params.write_text('/**:\n  ros__parameters:\n    use_sim_time: true\n    shared: 1\n'
                      '/**/observer:\n  ros__parameters:\n    model: linear\n'
                      '    depht_std: 0.1\n'
                      '    qos_overrides:\n      /glider/x:\n        publisher:\n'
                      '          depth: 5\n')
    args = ['observer', '--ros-args', '-r', '__ns:=/glider', '--params-file', str(params),
            '-p', 'lockstep.wait_timeout:=3.0', '-p', 'wait_timout:=3.0']
    node, context = _node(_observer(), args)
    try:
        report_unknown_parameters([node], args)
        assert node.said == [
            ('parameter', f'depht_std (in {params}) is not a parameter of /glider/observer: '
                          'ignored'),
            ('parameter', 'wait_timout (given with -p) is not a parameter of '
                          '/glider/observer: ignored')]
        assert node.rejections.counts['parameter'] == 2
        assert node.get_parameter('model').value == 'linear'
        assert node.get_parameter('lockstep.wait_timeout').value == 3.0
    finally:
        node.destroy_node()
        context.try_shutdown()


def _shipped():
    from glider_bag.recorder_node import RecorderNode
    from glider_control.controller_node import ControllerNode
    from glider_control.mission_node import MissionNode
    from glider_estimator.flight_observer_node import FlightObserverNode
    from glider_sim.simulator_node import SimulatorNode
    return {'simulator': SimulatorNode, 'observer': _observer(), 'controller': ControllerNode,
            'mission': MissionNode, 'flight_observer': FlightObserverNode,
            'recorder': RecorderNode}


SHIPPED = sorted(str(p.relative_to(SRC)) for p in SRC.glob('*/config/*.yaml')
                 if p.name != 'live_view.yaml')


@pytest.mark.parametrize('path', SHIPPED)
def test_the_shipped_parameter_files_name_only_parameters_of_their_nodes(
        path, ros_workspace, ros_domain_id, tmp_path, monkeypatch):
    """Each node a shipped file addresses, started with it: no parameter of the file is
    unknown to it (a false alarm, or a file that says what no node reads). (In a folder
    of its own: the recorder opens its bag where it starts.)"""
    monkeypatch.chdir(tmp_path)
    from glider_ros.node_tools import report_unknown_parameters
    from glider_ros.param_files import read_file
    classes = _shipped()
    names = [str(s).rstrip('/').rsplit('/', 1)[-1] for s in read_file(SRC / path)]
    assert names and set(names) <= set(classes), names
    for name in names:
        args = [name, '--ros-args', '-r', '__ns:=/glider', '-r', f'__node:={name}',
                '--params-file', str(SRC / path)]
        node, context = _node(classes[name], args)
        try:
            report_unknown_parameters([node], args)
            assert node.said == [], (name, node.said)
        finally:
            node.destroy_node()
            context.try_shutdown()


def _controller():
    from glider_control.controller_node import ControllerNode
    return ControllerNode


def _simulator():
    from glider_sim.simulator_node import SimulatorNode
    return SimulatorNode


@pytest.mark.parametrize('cls, given, shown', [
    # step / substep beyond MAX_SUBSTEPS RK4 steps: the default substep
    (_simulator, ['substep:=1e-7'], {'substep': 0.02}),
    # no LQR design for this R: the default design parameters
    (_controller, ['lqr.R:=[1e300, 1e300, 1e300]'], {'lqr.R': None}),
    # the initial float needs the surface: no initial float
    (_observer, ['initial.float:=true'], {'initial.float': False}),
    # no glide at 80 deg within the travel: the 30 deg dive at 0.3 m/s (it showed 80)
    (_observer, ['glide_path.angle:=80.0'], {'glide_path.angle': -30.0}),
    # no steady glide at 1 deg: the simulator starts on the 30 deg dive (it showed 1, 5)
    (_simulator, ['initial.glide_angle:=1.0', 'initial.y:=5.0'],
     {'initial.glide_angle': -30.0, 'initial.y': 0.0}),
], ids=['simulator-substep', 'controller-lqr', 'observer-initial-float',
        'observer-glide-path', 'simulator-initial-glide'])
def test_a_parameter_a_config_fell_back_on_reads_the_value_flown(
        cls, given, shown, ros_workspace, ros_domain_id):
    """A value each check alone takes, but the config refuses with another parameter (after
    the declaration): the problem is rejected as before, and the parameter now reads the
    value the node runs with (``ros2 param get``), as a value the declaration rejected
    does; it showed the value given. (None: the schema's default.)"""
    cls = cls()
    args = [cls.__name__, '--ros-args', '-r', '__ns:=/glider']
    for item in given:
        args += ['-p', item]
    node, context = _node(cls, args)
    try:
        assert node.rejections.counts['parameter'] == 1, node.rejections.counts
        for name, value in shown.items():
            if value is None:
                value = next(p.default for p in type(node.config).SCHEMA if p.name == name)
            assert node.get_parameter(name).value == pytest.approx(value), name
        # still read-only after start-up
        from rclpy.parameter import Parameter
        name = next(iter(shown))
        assert not node.set_parameters([Parameter(name, value=node.get_parameter(
            name).value)])[0].successful
    finally:
        node.destroy_node()
        context.try_shutdown()
