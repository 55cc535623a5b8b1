"""glider_ros.fastdds: the participant's discovery listener is cleared with a finite wait
before the nodes are destroyed (Fast DDS 2.14.5 can otherwise spin for ever in rmw's own
call; the stacks and the stress runs are in docs/shutdown.md)."""

import pytest


@pytest.fixture
def fastdds():
    from rclpy.utilities import get_rmw_implementation_identifier

    from glider_ros import fastdds
    if get_rmw_implementation_identifier() != fastdds.RMW:
        pytest.skip(f'the guard is for {fastdds.RMW}')
    return fastdds


def test_the_names_are_found_in_the_libraries_rclpy_loaded(fastdds, ros_node):
    ros_node()
    assert fastdds._lookup() is not None


def test_a_participant_shared_by_two_nodes_is_detached_once_then_torn_down(
        fastdds, rclpy_context):
    import rclpy
    context = rclpy_context()
    first = rclpy.create_node('detach_a', context=context)
    second = rclpy.create_node('detach_b', context=context)
    assert fastdds.detach_participant_listener(first) is True
    # The same participant again: nothing left to wait for.
    assert fastdds.detach_participant_listener(second) is True
    second.destroy_node()
    first.destroy_node()
    assert context.try_shutdown() is None and not context.ok()


def test_a_destroyed_node_or_another_rmw_is_left_alone(fastdds, rclpy_context, monkeypatch):
    import rclpy
    import rclpy.utilities
    node = rclpy.create_node('detach_gone', context=rclpy_context())
    monkeypatch.setattr(rclpy.utilities, 'get_rmw_implementation_identifier',
                        lambda: 'rmw_cyclonedds_cpp')
    assert fastdds.detach_participant_listener(node) is None
    monkeypatch.undo()
    node.destroy_node()
    assert fastdds.detach_participant_listener(node) is None


def test_destroy_nodes_detaches_each_context_and_destroys_in_reverse(
        fastdds, rclpy_context, monkeypatch):
    import rclpy

    from glider_ros import node_tools
    contexts = [rclpy_context(), rclpy_context()]
    nodes = [rclpy.create_node(f'detach_{i}', context=contexts[i // 2]) for i in range(4)]
    detached, destroyed = [], []
    real = node_tools.detach_participant_listener

    def spy(node):
        detached.append(node.get_name())
        return real(node)
    monkeypatch.setattr(node_tools, 'detach_participant_listener', spy)
    for node in nodes:
        real_destroy = node.destroy_node
        monkeypatch.setattr(node, 'destroy_node',
                            lambda n=node, d=real_destroy: (destroyed.append(n.get_name()),
                                                            d()))
    node_tools.destroy_nodes(nodes)
    assert detached == ['detach_0', 'detach_2']
    assert destroyed == ['detach_3', 'detach_2', 'detach_1', 'detach_0']


def test_destroy_nodes_detaches_through_a_live_node_when_the_first_is_gone(
        fastdds, rclpy_context, monkeypatch):
    import rclpy

    from glider_ros import node_tools
    context = rclpy_context()
    gone = rclpy.create_node('detach_gone_first', context=context)
    live = rclpy.create_node('detach_live', context=context)
    gone.destroy_node()
    names = {id(gone): 'gone', id(live): 'live'}        # a destroyed node has no name
    results = []
    real = node_tools.detach_participant_listener

    def spy(node):
        results.append((names[id(node)], real(node)))
        return results[-1][1]
    monkeypatch.setattr(node_tools, 'detach_participant_listener', spy)
    node_tools.destroy_nodes([gone, live])
    assert results == [('gone', None), ('live', True)]
