"""The simulator node's handling of commands, on a node built directly (no spinning): the
step is published and answered by calling the callbacks."""

from glider_ros.node_tools import destroy_nodes


def test_an_absurd_mass_hold_is_rejected_and_one_beyond_the_travel_held_at_its_end(
        rclpy_context):
    """One command holding the moving mass (HOLD) at 1e6 m ended the run at the step it
    answered (the servo drove the plant out of the model: exit 4). A hold beyond
    command_reject_factor x the travel is rejected, logged and counted (the step waits
    on, as for an absurd force); one beyond the travel, but not absurd, answers the step
    and is held at the end of the travel."""
    from glider_msgs.msg import ActuatorCommand
    from glider_ros.conversions import command_to_msg
    from glider_sim.simulator_node import SimulatorNode

    node = SimulatorNode(context=rclpy_context())
    said = []
    reject = node.rejections.reject
    node.rejections.reject = lambda kind, message: (said.append(message), reject(kind, message))
    try:
        lim = node.core.vehicle.actuators
        node.publish_step()                     # step 0 asks for its command
        assert node.barrier.waiting and node.core.k == 0
        for rp1 in (1e6, 1e300):
            node.on_command(command_to_msg([0.0, 0.0, 0.0], 0, node.config.body_frame,
                                           hold=(rp1, lim.rp3_nominal)))
        assert node.rejections.counts['command'] == 2 and node.exit_code is None
        assert all(m.startswith('absurd mass hold') for m in said)
        assert node.barrier.waiting and node.core.k == 0
        msg = command_to_msg([0.0, 0.0, 0.0], 0, node.config.body_frame,
                             hold=(1.5 * lim.rp1_max, lim.rp3_nominal))
        assert msg.mass_mode == ActuatorCommand.HOLD
        node.on_command(msg)
        assert node.core.k == 1 and node.exit_code is None
        assert node.core.hold.rp1 == lim.rp1_max
        assert node.rejections.counts['command'] == 2
    finally:
        destroy_nodes([node])


def test_steps_that_ask_for_nothing_are_a_loop_not_a_chain_of_calls(rclpy_context):
    """With estimate feedback a step with no sensor due asks for no answer and the lockstep
    steps on at once: publish_step and finish_step called each other, and with every sensor
    off the chain raised RecursionError at the 496th step (the node died). The steps are
    integrated in a loop, FREE_STEPS in one callback, the poll timer going on with the
    rest, to the end of the run."""
    from rclpy.parameter import Parameter

    from glider_sim import simulator_node
    off = [Parameter(f'sensors.{name}.rate', value=0.0)
           for name in ('pitch', 'moving_mass', 'ballast', 'depth')]
    node = simulator_node.SimulatorNode(context=rclpy_context(), parameter_overrides=off + [
        Parameter('duration', value=250.0)])
    try:
        node.publish_step()                     # was: RecursionError
        free = simulator_node.FREE_STEPS
        assert node.core.k == free and node.exit_code is None and node._step_on
        node.on_poll()
        assert node.core.k == 2 * free and node.exit_code is None
        node.on_poll()
        assert node.core.k == 2500 and node.exit_code == 0
    finally:
        destroy_nodes([node])
