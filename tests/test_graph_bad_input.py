"""Bad input to the running graph: each is rejected with a log line, counted, and the nodes
keep running; a dead controller is reported as a lockstep stall, not a hang."""

import math
import signal
import time

import pytest

from glider_bringup import demo


def wait_for_text(group, name, text, timeout=15.0):
    """Wait until ``text`` appears in the output of process ``name``; return the wait [s]."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if text in group.output(name):
            return time.monotonic() - start
        assert group.processes[name].returncode is None, group.output(name)[-3000:]
        time.sleep(0.05)
    raise AssertionError(f'{name} did not log {text!r} within {timeout} s:\n'
                         + group.output(name)[-3000:])


@pytest.fixture
def graph(launch, tmp_path):
    """The demo graph, running long, with a 2 s stall timeout."""
    specs = demo.specs(tmp_path, 3600.0, 'estimate')
    specs[0].args.extend(['-p', 'lockstep.stall_timeout:=2.0'])
    group = launch(*specs, ns='/glider', sim_time=True)
    wait_for_text(group, 'simulator', 'graph ready: lockstep starts', timeout=30)
    return group


def sim_time(node, wait_until):
    """A fresh /clock value seen by ``node`` [s]."""
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    seen = []
    sub = node.create_subscription(Clock, '/clock', lambda m: seen.append(m.clock), 10)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        wait_until(lambda: (executor.spin_once(timeout_sec=0.05), bool(seen))[1], 10,
                   message='no /clock')
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_subscription(sub)
    return seen[-1].sec + seen[-1].nanosec * 1e-9


def test_bad_messages_are_rejected_and_the_graph_flies_on(graph, ros_node, wait_until):
    from glider_msgs.msg import ActuatorCommand, GlidePath, Pitch
    from glider_ros.qos import DATA_QOS, LATCHED_QOS

    node = ros_node('troublemaker')
    cmd_pub = node.create_publisher(ActuatorCommand, '/glider/control/command', DATA_QOS)
    pitch_pub = node.create_publisher(Pitch, '/glider/sensors/pitch', DATA_QOS)
    path_pub = node.create_publisher(GlidePath, '/glider/control/glide_path', LATCHED_QOS)
    wait_until(lambda: cmd_pub.get_subscription_count() >= 2
               and pitch_pub.get_subscription_count() >= 1
               and path_pub.get_subscription_count() >= 2, 10, message='no peers')
    t0 = sim_time(node, wait_until)

    cmd_pub.publish(ActuatorCommand(u1=math.nan))
    wait_for_text(graph, 'simulator', 'rejected command (#1): command has non-finite values')
    cmd_pub.publish(ActuatorCommand(u1=1e6))
    wait_for_text(graph, 'simulator', 'absurd command')
    wait_for_text(graph, 'observer', 'rejected command (#1): command has non-finite')
    wait_for_text(graph, 'observer', 'absurd command')

    pitch_pub.publish(Pitch(theta=math.nan, variance=1e-6))
    wait_for_text(graph, 'observer', 'rejected measurement (#1): pitch: non-finite value')

    path_pub.publish(GlidePath(xi_d=math.radians(-5.0), v_d=0.3, rp3_d=0.04))
    wait_for_text(graph, 'controller', 'condition (41) fails; feasible glide angles')
    assert 'keeping the previous glide path' in graph.output('controller')
    wait_for_text(graph, 'observer', 'rejected glide path (#1)')

    path_pub.publish(GlidePath(xi_d=math.radians(-35.0), v_d=0.3, rp3_d=0.04))
    wait_for_text(graph, 'controller', 'flying the -35.00 deg')
    wait_for_text(graph, 'observer', 're-linearized about the -35.0 deg')

    # The recorder (demo.specs records a bag) writes the bad input as it came and goes on.
    assert graph.running() == ['simulator', 'observer', 'controller', 'monitor', 'recorder']
    wait_until(lambda: sim_time(node, wait_until) > t0 + 1.0, 20,
               message='the lockstep stopped stepping')


def test_a_clock_before_0_is_rejected_by_every_node_which_flies_on(
        launch, tmp_path, ros_node, wait_until):
    """A /clock before 0 on the graph: rclpy's time source refuses it with a ValueError out
    of the executor, which killed every node on simulated time. Now each node rejects it
    (logged, counted) and keeps its clock. The graph without its controller, so that no
    /clock of the simulator's (it waits for the graph) overwrites ours in the time source's
    one-deep queue; then the controller joins and the lockstep flies."""
    from rosgraph_msgs.msg import Clock
    specs = demo.specs(tmp_path, 3600.0, 'estimate')
    waiting = launch(*[s for s in specs if s.executable != 'controller'], ns='/glider',
                     sim_time=True)
    names = waiting.running()
    assert names == ['simulator', 'observer', 'monitor', 'recorder']
    node = ros_node('bad_clock')
    pub = node.create_publisher(Clock, '/clock', 10)
    bad = Clock()
    bad.clock.sec = -5
    said = 'rejected clock (#1): /clock at -5 s 0 ns: a time before 0'

    def all_rejected():             # sent again until each node has heard one (discovery)
        pub.publish(bad)
        return all('rejected clock (#' in waiting.output(n) for n in names)

    wait_until(all_rejected, 20, interval=0.2, message='a node did not reject the /clock')
    for name in names:
        assert said in waiting.output(name), waiting.output(name)[-2000:]
    assert waiting.running() == names
    launch(*[s for s in specs if s.executable == 'controller'], ns='/glider', sim_time=True)
    wait_for_text(waiting, 'simulator', 'graph ready: lockstep starts', timeout=30)
    wait_until(lambda: sim_time(node, wait_until) > 1.0, 30, message='not flying')
    assert waiting.running() == names


def test_a_clock_before_0_is_rejected_also_after_use_sim_time_is_set_at_run_time(
        rclpy_context):
    """A node that turns ``use_sim_time`` on at run time gets a new /clock subscription
    from rclpy's time source: a /clock before 0 is rejected there too, and a good one sets
    the node's time."""
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from glider_ros.node_tools import GliderNode
    node = GliderNode('clocked', context=rclpy_context())
    try:
        assert node.set_parameters([Parameter('use_sim_time', value=True)])[0].successful
        clock_subs = [s for s in node.subscriptions if s.topic_name == '/clock']
        assert len(clock_subs) == 1
        bad = Clock()
        bad.clock.sec = -1
        clock_subs[0].callback(bad)                 # as the executor calls it
        assert node.rejections.counts['clock'] == 1
        good = Clock()
        good.clock.sec, good.clock.nanosec = 7, 5
        clock_subs[0].callback(good)
        assert node.get_clock().now().nanoseconds == 7_000_000_005
        assert node.rejections.counts['clock'] == 1
    finally:
        node.destroy_node()


def test_a_dead_controller_is_reported_as_a_stall(graph, ros_node, wait_until):
    node = ros_node('clock_reader')
    wait_until(lambda: sim_time(node, wait_until) > 2.0, 30, message='not flying')
    graph.processes['controller'].signal_group(signal.SIGKILL)
    waited = wait_for_text(graph, 'simulator', 'lockstep stalled at t =', timeout=10.0)
    assert waited < 2.0 + 3.0                               # stall_timeout + a little
    assert 'is the controller running?' in graph.output('simulator')
    assert graph.processes['simulator'].returncode is None  # reported, still alive


def test_bad_parameters_and_a_malformed_params_file(launch, tmp_path, ros_node, wait_until):
    bad = tmp_path / 'broken.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    period: [0.1\n')
    group = launch(
        demo.launcher.NodeSpec('glider_control', 'controller',
                               ['--ros-args', '--params-file', str(bad)]),
        demo.launcher.NodeSpec('glider_estimator', 'observer',
                               ['--ros-args', '-p', 'input_noise:=[1.0]',
                                '-p', 'model:=magic']),
        demo.launcher.NodeSpec('glider_sim', 'simulator',
                               ['--ros-args', '-p', 'step:=-1.0',
                                '-p', 'sensors.depth.rate:=3.0',
                                '-p', "vehicle_file:=/no/such.yaml",
                                '-p', 'initial.glide_angle:=-5.0']),
        ns='/glider')
    wait_for_text(group, 'controller', f'malformed parameters file {bad}: ignored')
    wait_for_text(group, 'observer', 'input_noise=[1.0]: must be 3 finite numbers')
    wait_for_text(group, 'observer', "model='magic': must be one of linear, extended")
    wait_for_text(group, 'simulator', 'step=-1.0: must be a time in 1e-09..2147483647 s')
    wait_for_text(group, 'simulator', 'cannot read vehicle file /no/such.yaml')
    wait_for_text(group, 'simulator', 'initial glide')
    wait_for_text(group, 'simulator', 'lockstep pacing, step 0.1 s')   # it started
    node = ros_node('checker')
    wait_until(lambda: node.count_publishers('/glider/control/command') == 1
               and node.count_publishers('/glider/estimate/state') == 1
               and node.count_publishers('/glider/sensors/pitch') == 1, 15,
               message='nodes not up')
    assert group.running() == ['controller', 'observer', 'simulator']


def test_realtime_pacing_with_disturbances(launch, tmp_path):
    """realtime pacing at 4x with a vertical current and a 20 % drag mismatch: the
    simulator steps on its wall timer with the latest command, every step of the run, and
    never ahead of the pace. How close it keeps to the pace depends on the machine's load
    (a fresh clone's loaded run gave 3.06x): the latency benchmark measures it, not this."""
    specs = demo.specs(tmp_path, 4.0, 'estimate')
    specs[0].args.extend(['-p', 'pacing:=realtime', '-p', 'realtime_factor:=4.0',
                          '-p', 'mismatch.K_D:=1.2', '-p', 'disturbance.current:=[0.0, 0.05]'])
    specs[1].args.extend(['-p', 'lockstep.wait_for_commands:=false'])
    group = launch(*specs, ns='/glider', sim_time=True)
    assert group.wait_for_exit('simulator', timeout=60) == 0
    log = group.output('simulator')
    assert 'true vehicle differs from its file: K_D x1.2' in log
    assert 'realtime pacing' in log
    assert 'finished 4.0 s of simulated time' in log
    rtf = float(log.split('real-time factor ')[1].split(')')[0])
    print(f'realtime pacing at 4x: real-time factor {rtf}')
    assert 0.0 < rtf < 4.2, log


def test_lockstep_waits_for_a_late_observer(launch, tmp_path):
    """Start the graph without the observer: the simulator waits (no step is taken), and
    flies as soon as the observer comes up."""
    specs = demo.specs(tmp_path, 5.0, 'estimate')
    observer = specs.pop(1)
    group = launch(*specs, ns='/glider', sim_time=True)
    wait_for_text(group, 'simulator', 'lockstep pacing')
    wait_for_text(group, 'controller', 'LQR for ROGUE')
    assert 'graph ready' not in group.output('simulator')
    late = launch(observer, ns='/glider', sim_time=True)
    assert group.wait_for_exit('simulator', timeout=120) == 0
    assert 'graph ready: lockstep starts' in group.output('simulator')
    assert 'finished 5.0 s of simulated time' in group.output('simulator')
    assert late.running() == ['observer']


def test_an_observer_publishing_per_measurement_is_rejected_and_counted(launch, tmp_path):
    """An observer without ``lockstep.wait_for_commands`` publishes an estimate per
    measurement, so the controller answers a step four times: the simulator steps on the
    first command, rejects and counts the rest, and the run completes."""
    import json
    specs = demo.specs(tmp_path, 5.0, 'estimate', bag=False)
    specs[1].args.extend(['-p', 'lockstep.wait_for_commands:=false'])
    group = launch(*specs, ns='/glider', sim_time=True)
    assert group.wait_for_exit('simulator', timeout=120) == 0
    log = group.output('simulator')
    assert 'rejected extra command (#1): a second command stamped' in log
    assert 'lockstep.wait_for_commands' in log
    finished = json.loads(log.split('finished: ', 1)[1].splitlines()[0])
    assert finished['t_end'] == pytest.approx(5.0)
    # At most three extra answers a step; late ones, for a step already left, are ignored.
    assert 0 < finished['rejected']['extra command'] <= 3 * finished['steps']
