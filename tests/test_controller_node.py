"""The controller node's parameter checks, on a node built directly (no spinning): a
half-zero ``lqr.integral`` is rejected, logged and counted, and the node flies the paper's
LQR; both weights > 0 turn the integral action on."""

import pytest

from glider_ros.node_tools import destroy_nodes

NS = 1_000_000_000


def _recorded(node, publisher, take=lambda msg: msg):
    """Replace ``node``'s ``publisher`` (an attribute name) by a recorder; returns the list
    of what is published (each through ``take``)."""
    sent = []

    class Recorder:
        def publish(self, msg):
            sent.append(take(msg))
    setattr(node, publisher, Recorder())
    return sent


def _controller(rclpy_context, integral):
    from rclpy.parameter import Parameter

    from glider_control.controller_node import ControllerNode
    return ControllerNode(context=rclpy_context(), parameter_overrides=[
        Parameter('lqr.integral', value=integral)])


@pytest.mark.parametrize('integral', [[1.0, 0.0], [0.0, 2.0]])
def test_half_zero_integral_weights_are_rejected(rclpy_context, integral):
    node = _controller(rclpy_context, integral)
    try:
        assert node.rejections.counts['parameter'] == 1
        assert node.core.integral is None
    finally:
        destroy_nodes([node])


def test_both_integral_weights_turn_the_integral_action_on(rclpy_context):
    node = _controller(rclpy_context, [1.0, 1.0])
    try:
        assert node.rejections.total == 0
        assert list(node.core.integral) == [1.0, 1.0]
    finally:
        destroy_nodes([node])


def test_a_state_before_the_first_clock_is_answered_once_the_clock_runs(rclpy_context):
    """A lockstep step's state can come before the controller's /clock (rclpy's time source
    takes /clock best effort: a tick sent before its subscription matched is lost). The
    state is held, not dropped: the tick that makes the clock run (the simulator sends the
    step's clock again while it waits) gets it answered, stamped with the step."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from glider_control.controller_node import ControllerNode
    from glider_msgs.msg import ActuatorCommand
    from glider_ros.conversions import ns_to_time, state_to_msg, time_to_ns
    from glider_ros.qos import DATA_QOS

    context = rclpy_context()
    node = ControllerNode(context=context, parameter_overrides=[
        Parameter('use_sim_time', value=True)])
    peer = Node('clock_peer', context=context)
    executor = SingleThreadedExecutor(context=context)
    try:
        commands = []
        peer.create_subscription(ActuatorCommand, 'control/command',
                                 lambda m: commands.append(time_to_ns(m.header.stamp)), DATA_QOS)
        clock_pub = peer.create_publisher(Clock, '/clock', 10)
        executor.add_node(node)
        executor.add_node(peer)
        t_ns = 600_000_000                  # beyond the window a clock-less node takes
        node.on_state(state_to_msg(node.core.eq.state(), t_ns, node.config.world_frame))
        assert len(node.held) == 1 and node.rejections.total == 0
        assert node.rejections.ignored['before clock'] == 1
        for _ in range(1200):               # until the peers match and the tick arrives
            clock_pub.publish(Clock(clock=ns_to_time(t_ns)))
            executor.spin_once(timeout_sec=0.05)
            if commands:
                break
        assert commands == [t_ns] and len(node.held) == 0 and node.rejections.total == 0
    finally:
        executor.shutdown()
        destroy_nodes([node, peer])


def test_the_safe_command_keeps_the_float_hold(rclpy_context):
    """Floating with the moving mass held by its servo, a state the controller cannot fly on
    gets the safe command: no moving-mass force and the pump stopped, with the hold kept
    (HOLD at the float's rp1, rp3), not released to FORCE with u = 0. Flying, the safe
    command is FORCE with u = 0, as before."""
    import numpy as np

    from glider_control.controller_node import ControllerNode
    from glider_msgs.msg import ActuatorCommand
    from glider_ros.conversions import msg_to_hold, state_to_msg

    node = ControllerNode(context=rclpy_context())
    sent = _recorded(node, 'command_pub')
    try:
        s = node.core.eq.state()
        t = node.get_clock().now().nanoseconds + 10 ** 8          # after the node started
        frame = node.config.world_frame
        node.on_state(state_to_msg(s, t, frame))                    # flying
        node.on_state(state_to_msg(s * np.nan, t + 10 ** 8, frame))
        assert [m.mass_mode for m in sent] == [ActuatorCommand.FORCE] * 2
        assert (sent[1].u1, sent[1].u3, sent[1].u4) == (0.0, 0.0, 0.0)

        node.core.set_float()
        node.on_state(state_to_msg(s, t + 2 * 10 ** 8, frame))      # floating: held
        held = msg_to_hold(sent[2])
        assert held == node.core.hold and held is not None and sent[2].u1 == 0.0
        node.on_state(state_to_msg(s * np.nan, t + 3 * 10 ** 8, frame))
        safe = sent[3]
        assert safe.mass_mode == ActuatorCommand.HOLD and msg_to_hold(safe) == held
        assert (safe.u1, safe.u3, safe.u4) == (0.0, 0.0, 0.0)
        assert node.rejections.counts['state'] == 2 and node.safety.holding
    finally:
        destroy_nodes([node])


def test_a_glide_path_stamped_far_ahead_is_rejected_not_held_for_ever(rclpy_context):
    """A path on control/glide_path takes effect from the first state stamped after it. One
    stamped far ahead of the node's clock (the wall clock's stamp under simulated time)
    waited for such a state for ever, silently, while the observer re-linearized about it
    at once: it is rejected, logged and counted, and the previous path kept. A path stamped
    within validation.max_future still waits for its state and then takes effect."""
    import math

    from glider_control.controller_node import ControllerNode
    from glider_ros.conversions import glide_path_to_msg, state_to_msg

    node = ControllerNode(context=rclpy_context())
    sent = _recorded(node, 'command_pub')
    try:
        s, frame = node.core.eq.state(), node.config.world_frame
        rp3 = node.core.vehicle.actuators.rp3_nominal
        start = node.get_clock().now().nanoseconds
        node.on_glide_path(glide_path_to_msg(math.radians(-20), 0.3, rp3, start + 10 ** 12))
        node.on_state(state_to_msg(s, start + 10 ** 8, frame))
        assert node.rejections.counts['glide path'] == 1 and node._pending_path is None
        assert node.core.eq.xi == pytest.approx(math.radians(-30)) and len(sent) == 1

        t = node.get_clock().now().nanoseconds + 3 * 10 ** 8          # 0.3 s ahead: waits
        node.on_glide_path(glide_path_to_msg(math.radians(-20), 0.3, rp3, t))
        node.on_state(state_to_msg(s, t - 10 ** 8, frame))
        assert node.core.eq.xi == pytest.approx(math.radians(-30))
        node.on_state(state_to_msg(s, t + 10 ** 8, frame))
        assert node.core.eq.xi == pytest.approx(math.radians(-20))
        assert node.rejections.counts['glide path'] == 1 and len(sent) == 3
    finally:
        destroy_nodes([node])


def test_a_float_path_through_the_service_floats(rclpy_context):
    """The set_glide_path service took a FLOAT path as a glide: with xi_d and v_d left 0 (the
    message says FLOAT ignores them) it was rejected for its speed, and with a feasible
    glide in them it flew that glide, answered 'glide path set' and republished it as a
    GLIDE. It floats, as a FLOAT path on control/glide_path does, and republishes FLOAT."""
    from glider_msgs.msg import GlidePath
    from glider_msgs.srv import SetGlidePath

    from glider_control.controller_node import ControllerNode

    node = ControllerNode(context=rclpy_context())
    sent = _recorded(node, 'path_pub')
    try:
        for xi, v in ((0.0, 0.0), (-0.4, 0.3)):
            node.core.set_glide_path(node.core.eq.xi, node.core.eq.speed, node.core.eq.rp3)
            request = SetGlidePath.Request()
            request.path = GlidePath(mode=GlidePath.FLOAT, xi_d=xi, v_d=v, rp3_d=0.04)
            response = node.on_set_path(request, SetGlidePath.Response())
            assert response.success, response.message
            assert node.core.floating and sent[-1].mode == GlidePath.FLOAT
        assert node.rejections.total == 0 and len(sent) == 2
    finally:
        destroy_nodes([node])


def test_refused_states_are_answered_once_and_the_stale_timer_waits_for_silence(
        rclpy_context):
    """A spell of states the controller refuses (each answered with the safe command) made
    the last good estimate stale after safety.stale_after, and the stale timer then
    published safe commands of its own, stamped with the node's clock, beside the answers:
    in lockstep they answered steps in a race with the answer to the step's state, and the
    run's record differed from run to run. The timer commands only once the states stop
    (an observer gone silent); the node's clock is a stub here."""
    import numpy as np

    from glider_control.controller_node import ControllerNode
    from glider_ros.conversions import state_to_msg, time_to_ns

    node = ControllerNode(context=rclpy_context())
    sent = _recorded(node, 'command_pub', lambda msg: time_to_ns(msg.header.stamp))
    clock = [10 * NS]
    node._now = lambda: clock[0]
    try:
        s, frame = node.core.eq.state(), node.config.world_frame
        node.on_state(state_to_msg(s, clock[0], frame))                 # flown on
        for k in range(1, 31):                  # 3 s of states it refuses, one per step
            clock[0] = 10 * NS + k * NS // 10
            node.on_state(state_to_msg(s * np.nan, clock[0], frame))
            node.check_stale()
        assert sent == [10 * NS + k * NS // 10 for k in range(31)]      # one per state
        assert node.rejections.counts['state'] == 30
        assert 'stale state' not in node.rejections.counts
        clock[0] += 2 * NS                      # then no state for 2 s
        node.check_stale()
        assert sent[-1] == clock[0] and len(sent) == 32
        assert node.safety.holding.startswith('no usable estimate for 5.00 s (the last at 10.0')
    finally:
        destroy_nodes([node])


def test_the_node_holds_the_integrals_over_the_states_it_refuses(rclpy_context):
    """The node's refused states (the safe command) reach the core as skips: the integrals
    do not take the spell (they took 20 s of the last outputs at the next good state)."""
    import numpy as np
    from rclpy.parameter import Parameter

    from glider_control.controller_node import ControllerNode
    from glider_ros.conversions import state_to_msg

    node = ControllerNode(context=rclpy_context(), parameter_overrides=[
        Parameter('lqr.integral', value=[1.0, 1.0])])
    node.command_pub = type('Recorder', (), {'publish': lambda self, msg: None})()
    clock = [10 * NS]
    node._now = lambda: clock[0]
    try:
        s, frame = node.core.eq.state(), node.config.world_frame
        s[4] += 0.02                                    # v1: 0.02 m/s fast
        node.on_state(state_to_msg(s, clock[0], frame))
        for k in range(1, 200):                         # 19.9 s of refused states
            clock[0] = 10 * NS + k * NS // 10
            node.on_state(state_to_msg(s * np.nan, clock[0], frame))
        clock[0] = 30 * NS
        node.on_state(state_to_msg(s, clock[0], frame))
        assert node.rejections.counts['state'] == 199
        assert node.core.q[0] == pytest.approx(0.1 * (np.hypot(s[4], s[5]) - 0.3), rel=1e-9)
    finally:
        destroy_nodes([node])


def test_a_glide_path_of_an_unknown_mode_is_rejected(rclpy_context):
    """A GlidePath whose mode is neither GLIDE nor FLOAT was flown as a GLIDE: now it is
    rejected (logged, counted) and the path flown is kept."""
    import math

    from glider_control.controller_node import ControllerNode
    from glider_ros.conversions import glide_path_to_msg

    node = ControllerNode(context=rclpy_context())
    try:
        rp3 = node.core.vehicle.actuators.rp3_nominal
        msg = glide_path_to_msg(math.radians(-20), 0.3, rp3, node.get_clock().now().nanoseconds)
        msg.mode = 7
        node.on_glide_path(msg)
        assert node.rejections.counts['glide path'] == 1 and node._pending_path is None
    finally:
        destroy_nodes([node])
