"""glider_bringup's composition: nodes in one process on one executor
(``ros2 run glider_bringup compose``), and how a graph is laid out in processes
(glider_bringup.layout). The demo's outputs in each layout are compared in
test_bag_demo.py."""

import subprocess

import pytest

from glider_bringup import compose
from glider_bringup.layout import GraphNode, node_specs, process_of
from ros_testing import REPO_ROOT, get_parameter, wait_for_node

COMPOSE = REPO_ROOT / 'ros_ws' / 'install' / 'glider_bringup' / 'lib' / 'glider_bringup' \
    / 'compose'


# --- pure: arguments and layouts --------------------------------------------------------

def test_groups_and_names_are_built_in_one_order():
    assert compose.parse_args(['onboard']) == (['observer', 'controller'], {})
    assert compose.parse_args(['mission', 'onboard'])[0] == ['observer', 'controller',
                                                             'mission']
    assert compose.parse_args(['all'])[0] == ['simulator', 'observer', 'controller',
                                              'monitor', 'mission', 'recorder']
    assert compose.parse_args(['controller', 'simulator', '--ros-args', '-p', 'x:=1'])[0] \
        == ['simulator', 'controller']


def test_per_node_overrides_are_yaml_values():
    _, overrides = compose.parse_args([
        'all', '-p', 'simulator:duration:=120', '-p', 'simulator:initial.ballast:=.nan',
        '-p', 'simulator:lockstep.ready_topics:=[estimate/state, recorder/ready]',
        '-p', 'controller:lqr.integral:=[1, 0.5]', '-p', 'monitor:out_dir:=runs/x',
        '-p', 'observer:lockstep.wait_for_commands:=false', '-p', 'recorder:prefix:='])
    sim = overrides['simulator']
    assert sim['duration'] == 120 and sim['initial.ballast'] != sim['initial.ballast']
    assert sim['lockstep.ready_topics'] == ['estimate/state', 'recorder/ready']
    assert overrides['controller'] == {'lqr.integral': [1.0, 0.5]}
    assert overrides['monitor'] == {'out_dir': 'runs/x'}
    assert overrides['observer'] == {'lockstep.wait_for_commands': False}
    assert overrides['recorder'] == {'prefix': ''}


@pytest.mark.parametrize('argv, message', [
    ([], 'nothing to compose'),
    (['pilot'], "unknown node or group 'pilot'"),
    (['onboard', '--frobnicate'], "unknown option '--frobnicate'"),
    (['onboard', '-p'], '-p needs NODE:NAME:=VALUE'),
    (['onboard', '-p', 'period:=0.2'], 'a -p NAME:=VALUE for every node goes after --ros-args'),
    (['onboard', '-p', 'controller:period'], 'expected NODE:NAME:=VALUE'),
    (['onboard', '-p', 'simulator:duration:=1.0'], 'simulator, which is not composed here'),
    (['onboard', '-p', 'controller:lqr.Q:=[1, a]'], 'a non-empty list of one of them'),
    (['onboard', '-p', 'controller:lqr.Q:=[]'], 'a non-empty list of one of them'),
])
def test_usage_errors(argv, message):
    with pytest.raises(compose.ComposeError, match=message.replace('.', r'\.')):
        compose.parse_args(argv)


def test_layouts_of_a_graph():
    nodes = [GraphNode('simulator', ['sim.yaml'], {'duration': '10.0'}),
             GraphNode('observer', ['obs.yaml', 'extra.yaml'], {'model': 'extended'}),
             GraphNode('controller', ['ctrl.yaml'], {}),
             GraphNode('monitor', [], {'out_dir': '/tmp/x'}),
             GraphNode('mission', ['mission.yaml'], {'plan_file': 'plan.yaml'})]
    separate = node_specs(nodes, 'none')
    assert [(s.package, s.executable) for s in separate] == [
        ('glider_sim', 'simulator'), ('glider_estimator', 'observer'),
        ('glider_control', 'controller'), ('glider_sim', 'monitor'),
        ('glider_control', 'mission')]
    assert separate[1].args == ['--ros-args', '--params-file', 'obs.yaml', '--params-file',
                                'extra.yaml', '-p', 'model:=extended']
    onboard = node_specs(nodes, 'onboard')
    assert [s.name or s.executable for s in onboard] == ['simulator', 'onboard', 'monitor']
    assert onboard[1].args == [
        'observer', 'controller', 'mission', '-p', 'observer:model:=extended',
        '-p', 'mission:plan_file:=plan.yaml', '--ros-args', '--params-file', 'obs.yaml',
        '--params-file', 'extra.yaml', '--params-file', 'ctrl.yaml',
        '--params-file', 'mission.yaml']
    (everything,) = node_specs(nodes, 'all')
    assert (everything.package, everything.executable, everything.name) == \
        ('glider_bringup', 'compose', 'all')
    assert everything.args[:5] == ['simulator', 'observer', 'controller', 'monitor', 'mission']
    assert '-p' in everything.args and 'simulator:duration:=10.0' in everything.args
    assert process_of(onboard, 'controller') == 'onboard'
    assert process_of(onboard, 'simulator') == 'simulator'
    assert process_of(onboard, 'recorder') is None
    assert process_of([everything], 'monitor') == 'all'
    with pytest.raises(ValueError, match='compose must be one of'):
        node_specs(nodes, 'some')
    with pytest.raises(ValueError, match="unknown node 'pilot'"):
        GraphNode('pilot')


# --- the executable ---------------------------------------------------------------------

def test_cli_usage_error_is_one_line_and_exit_2(ros_env, ros_workspace):
    result = subprocess.run([str(COMPOSE), 'onboard', '-p', 'period:=0.2'], env=ros_env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.count('\n') == 1 and result.stderr.startswith('compose: -p period')


def test_nodes_in_one_process_get_their_own_parameters(launch, ros_node, tmp_path):
    """Each node reads its own section of every file and its own overrides; a -p after
    --ros-args reaches every node of the process; no deprecated-remap warnings."""
    from glider_bringup.launcher import NodeSpec
    extra = tmp_path / 'extra.yaml'
    extra.write_text('/**/controller:\n  ros__parameters:\n    enable_time: 7.5\n'
                     '/**/observer:\n  ros__parameters:\n    model: extended\n')
    group = launch(NodeSpec('glider_bringup', 'compose', [
        'onboard', '-p', 'controller:period:=0.2', '-p', 'observer:model:=linear',
        '--ros-args', '--params-file', str(extra), '-p', 'use_sim_time:=true']), ns='/glider')
    probe = ros_node()
    for fqn in ('/glider/observer', '/glider/controller'):
        wait_for_node(probe, fqn, lambda: group.output('compose'))
    assert group.running() == ['compose']              # one process holds both
    value = get_parameter(probe, '/glider/controller', 'period')
    assert value.double_value == 0.2
    assert get_parameter(probe, '/glider/controller', 'enable_time').double_value == 7.5
    # The override wins over the file's section; the file's other node keeps its own.
    assert get_parameter(probe, '/glider/observer', 'model').string_value == 'linear'
    for fqn in ('/glider/observer', '/glider/controller'):
        assert get_parameter(probe, fqn, 'use_sim_time').bool_value is True
    assert 'deprecated' not in group.output('compose')
    assert group.stop()
    assert 'rejected' not in group.output('compose')


def test_a_node_that_ends_ends_the_process_after_its_peers_took_its_last_messages(
        launch, tmp_path):
    """The simulator ends the run (``end_run`` after its final step): in one process, the
    observer still fuses the final step, the controller answers it and the monitor takes
    both (as in processes of their own, which the launcher stops only after), writes its
    files, and the process exits 0 by itself."""
    import csv
    from glider_bringup.demo import config
    from glider_bringup.launcher import NodeSpec
    out = tmp_path / 'run'
    group = launch(NodeSpec('glider_bringup', 'compose', [
        'simulator', 'observer', 'controller', 'monitor', '-p', 'simulator:duration:=3.0',
        '-p', 'simulator:lockstep.ready_topics:=[estimate/state, truth/state]',
        '-p', 'observer:lockstep.wait_for_commands:=true', '-p', f'monitor:out_dir:={out}',
        '--ros-args', '--params-file', config('glider_sim', 'simulator.yaml'),
        '--params-file', config('glider_estimator', 'observer.yaml'),
        '--params-file', config('glider_control', 'controller.yaml')]),
        ns='/glider', sim_time=True)
    assert group.wait_for_exit('compose', timeout=120) == 0, group.output('compose')
    with open(out / 'trajectory.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    assert [r['t'] for r in rows[-2:]] == ['2.900000000', '3.000000000']
    assert len(rows) == 31
    assert all(r['u1'] != 'nan' and r['est_x'] != 'nan' for r in rows), rows[-1]
    assert 'finished 3.0 s of simulated time' in group.output('compose')


def test_a_misspelt_per_node_override_is_rejected_as_on_the_command_line(
        rclpy_context, monkeypatch):
    """``-p observer:depht_std:=0.1`` becomes an rclpy parameter override of that node,
    which rclpy ignores without a word when the node has no such parameter; the check of
    unknown parameters at start (report_unknown_parameters, 3cf80af) sees the --ros-args
    block only, so the composed node flew the default silently. It is rejected (logged,
    counted) as a misspelt -p is; the names the node has are not."""
    from rclpy.parameter import Parameter

    from glider_bringup import compose
    from glider_estimator.observer_node import ObserverNode
    from glider_ros.node_tools import Rejections, report_unknown_parameters
    said = []
    reject = Rejections.reject
    monkeypatch.setattr(Rejections, 'reject', lambda self, kind, message: (
        said.append((kind, message)), reject(self, kind, message)))
    node = compose._composed(ObserverNode, [Parameter('depht_std', value=0.1),
                                            Parameter('model', value='extended')],
                             context=rclpy_context())
    try:
        report_unknown_parameters([node], ['compose', '--ros-args', '-r', '__ns:=/glider'])
        assert said == [('parameter', 'depht_std (given with -p observer:depht_std) is not '
                                      'a parameter of /observer: ignored')]
        assert node.rejections.counts['parameter'] == 1
        assert node.get_parameter('model').value == 'extended'
    finally:
        node.destroy_node()
