"""The controller node's parameter checks, on a node built directly (no spinning): a
half-zero ``lqr.integral`` is rejected, logged and counted, and the node flies the paper's
LQR; both weights > 0 turn the integral action on."""

import pytest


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
        node.destroy_node()


def test_both_integral_weights_turn_the_integral_action_on(rclpy_context):
    node = _controller(rclpy_context, [1.0, 1.0])
    try:
        assert node.rejections.total == 0
        assert list(node.core.integral) == [1.0, 1.0]
    finally:
        node.destroy_node()
