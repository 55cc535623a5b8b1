"""glider_ros.executor.LeanExecutor: what the nodes rely on from an executor (subscriptions
in order, timers, services, coroutine callbacks, entities added while spinning, the end of
the spin on shutdown), and the choice of executor by GLIDER_EXECUTOR."""

import threading

import pytest


class Spinner:
    """Spins ``executor`` in a thread until stopped."""

    def __init__(self, executor):
        self.executor = executor
        self.error = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        try:
            while not self._stop.is_set():
                self.executor.spin_once(timeout_sec=0.05)
        except BaseException as exc:       # noqa: B902 - reported to the test
            self.error = exc

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)
        assert not self._thread.is_alive()


@pytest.fixture
def lean(ros_node):
    from glider_ros.executor import LeanExecutor
    node = ros_node()
    executor = LeanExecutor(context=node.context)
    executor.add_node(node)
    return node, executor


def test_messages_timers_and_services(lean, ros_node, wait_until):
    from rcl_interfaces.srv import GetParameters
    from std_msgs.msg import Int32

    from glider_ros.qos import DATA_QOS
    node, executor = lean
    received, ticks = [], []
    node.create_subscription(Int32, 'lean_numbers', lambda m: received.append(m.data), DATA_QOS)
    node.create_timer(0.01, lambda: ticks.append(1))
    node.declare_parameter('answer', 42)
    spinner = Spinner(executor)
    try:
        other = ros_node()
        pub = other.create_publisher(Int32, 'lean_numbers', DATA_QOS)
        wait_until(lambda: pub.get_subscription_count() > 0, 10)
        for i in range(200):
            pub.publish(Int32(data=i))
        wait_until(lambda: len(received) == 200, 10, message=f'got {len(received)} of 200')
        assert received == list(range(200))
        assert len(ticks) > 0
        client = other.create_client(GetParameters, f'{node.get_fully_qualified_name()}'
                                                    '/get_parameters')
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(GetParameters.Request(names=['answer']))
        from rclpy.executors import SingleThreadedExecutor
        client_executor = SingleThreadedExecutor(context=other.context)
        client_executor.add_node(other)
        client_executor.spin_until_future_complete(future, timeout_sec=10)
        assert future.result().values[0].integer_value == 42
    finally:
        spinner.stop()
    assert spinner.error is None


def test_coroutine_callbacks_and_entities_added_while_spinning(lean, ros_node, wait_until):
    from std_msgs.msg import Int32
    node, executor = lean
    got = []

    async def on_message(msg):
        got.append(msg.data)

    spinner = Spinner(executor)
    try:
        node.create_subscription(Int32, 'lean_async', on_message, 10)     # while spinning
        other = ros_node()
        pub = other.create_publisher(Int32, 'lean_async', 10)
        wait_until(lambda: pub.get_subscription_count() > 0, 10)
        wait_until(lambda: (pub.publish(Int32(data=7)), bool(got))[1], 10, interval=0.1)
        assert set(got) == {7}
    finally:
        spinner.stop()
    assert spinner.error is None


def test_the_spin_ends_on_shutdown(lean):
    import rclpy
    from rclpy.executors import ExternalShutdownException
    node, executor = lean
    done = threading.Event()
    errors = []

    def spin():
        try:
            rclpy.spin(node, executor)
        except ExternalShutdownException:
            pass
        except BaseException as exc:       # noqa: B902 - reported to the test
            errors.append(exc)
        done.set()

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    assert not done.wait(0.3)
    node.context.try_shutdown()
    assert done.wait(5), 'the spin did not end on shutdown'
    assert not errors


def test_an_exception_in_a_callback_leaves_the_spin(lean, ros_node, wait_until):
    from std_msgs.msg import Int32
    node, executor = lean

    def on_message(msg):
        raise SystemExit(3)              # how the nodes end a run

    node.create_subscription(Int32, 'lean_exit', on_message, 10)
    other = ros_node()
    pub = other.create_publisher(Int32, 'lean_exit', 10)
    wait_until(lambda: pub.get_subscription_count() > 0, 10)
    pub.publish(Int32(data=1))
    with pytest.raises(SystemExit):
        for _ in range(200):
            executor.spin_once(timeout_sec=0.05)


def test_executor_choice(monkeypatch, rclpy_context):
    from rclpy.executors import SingleThreadedExecutor

    from glider_ros.executor import EXECUTOR_ENV, LeanExecutor, make_executor
    context = rclpy_context()
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert isinstance(make_executor(context), LeanExecutor)
    monkeypatch.setenv(EXECUTOR_ENV, 'rclpy')
    chosen = make_executor(context)
    assert type(chosen) is SingleThreadedExecutor
    monkeypatch.setenv(EXECUTOR_ENV, 'fancy')
    with pytest.raises(ValueError, match='lean or rclpy'):
        make_executor(context)


def test_qos_events_are_served_though_polled_less_often(lean, ros_node, wait_until):
    """An incompatible QoS (a best-effort publisher, a reliable subscription) reaches the
    subscription's event callback: the event handlers join the wait set only every
    EVENT_PERIOD, but their events wait until taken."""
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Int32

    from glider_ros.executor import EVENT_PERIOD
    assert 0.0 < EVENT_PERIOD <= 0.5
    node, executor = lean
    incompatible = []
    node.create_subscription(
        Int32, 'lean_qos', lambda m: None, QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE),
        event_callbacks=SubscriptionEventCallbacks(incompatible_qos=incompatible.append))
    spinner = Spinner(executor)
    try:
        other = ros_node()
        other.create_publisher(Int32, 'lean_qos', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        wait_until(lambda: incompatible, 10, message='no incompatible-QoS event')
        assert incompatible[0].total_count >= 1
    finally:
        spinner.stop()
    assert spinner.error is None
