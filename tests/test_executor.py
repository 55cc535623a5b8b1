"""glider_ros.executor: what the nodes rely on from the executor they spin with (rclpy's
EventsExecutor; rclpy's SingleThreadedExecutor with GLIDER_EXECUTOR=rclpy): subscriptions
in order, timers, services, entities added while spinning, an exception in a callback
leaving the spin, QoS events; and the choice of executor by GLIDER_EXECUTOR."""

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


@pytest.fixture(params=['events', 'rclpy'])
def spun(ros_node, request, monkeypatch):
    """A node and the executor make_executor gives for each GLIDER_EXECUTOR choice."""
    from glider_ros.executor import EXECUTOR_ENV, EXECUTORS, make_executor
    if request.param not in EXECUTORS:
        pytest.skip(f'{request.param} executor not available in this rclpy')
    monkeypatch.setenv(EXECUTOR_ENV, request.param)
    node = ros_node()
    executor = make_executor(node.context)
    executor.add_node(node)
    return node, executor


def test_messages_timers_and_services(spun, ros_node, wait_until):
    from rcl_interfaces.srv import GetParameters
    from std_msgs.msg import Int32

    from glider_ros.qos import DATA_QOS
    node, executor = spun
    received, ticks = [], []
    node.create_subscription(Int32, 'exec_numbers', lambda m: received.append(m.data), DATA_QOS)
    node.create_timer(0.01, lambda: ticks.append(1))
    node.declare_parameter('answer', 42)
    spinner = Spinner(executor)
    try:
        other = ros_node()
        pub = other.create_publisher(Int32, 'exec_numbers', DATA_QOS)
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


def test_entities_added_while_spinning(spun, ros_node, wait_until):
    from std_msgs.msg import Int32
    node, executor = spun
    got = []
    spinner = Spinner(executor)
    try:
        node.create_subscription(Int32, 'exec_late', lambda m: got.append(m.data), 10)
        other = ros_node()
        pub = other.create_publisher(Int32, 'exec_late', 10)
        wait_until(lambda: pub.get_subscription_count() > 0, 10)
        wait_until(lambda: (pub.publish(Int32(data=7)), bool(got))[1], 10, interval=0.1)
        assert set(got) == {7}
    finally:
        spinner.stop()
    assert spinner.error is None


def test_an_exception_in_a_callback_leaves_the_spin(spun, ros_node, wait_until):
    from std_msgs.msg import Int32
    node, executor = spun

    def on_message(msg):
        raise SystemExit(3)

    node.create_subscription(Int32, 'exec_exit', on_message, 10)
    other = ros_node()
    pub = other.create_publisher(Int32, 'exec_exit', 10)
    wait_until(lambda: pub.get_subscription_count() > 0, 10)
    pub.publish(Int32(data=1))
    with pytest.raises(SystemExit):
        for _ in range(200):
            executor.spin_once(timeout_sec=0.05)


def test_executor_choice(monkeypatch, rclpy_context):
    from rclpy.executors import SingleThreadedExecutor

    from glider_ros.executor import DEFAULT_EXECUTOR, EXECUTOR_ENV, make_executor
    context = rclpy_context()
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    try:
        from rclpy.experimental import EventsExecutor  # noqa: F401
        assert DEFAULT_EXECUTOR == 'events'
        assert type(make_executor(context)) is not SingleThreadedExecutor
    except ImportError:                  # an rclpy without it falls back to its own
        assert DEFAULT_EXECUTOR == 'rclpy'
        assert type(make_executor(context)) is SingleThreadedExecutor
    monkeypatch.setenv(EXECUTOR_ENV, 'rclpy')
    assert type(make_executor(context)) is SingleThreadedExecutor
    monkeypatch.setenv(EXECUTOR_ENV, 'fancy')
    with pytest.raises(ValueError, match='must be one of'):
        make_executor(context)


def test_qos_events_are_served(spun, ros_node, wait_until):
    """An incompatible QoS (a best-effort publisher, a reliable subscription) reaches the
    subscription's event callback."""
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Int32

    node, executor = spun
    incompatible = []
    node.create_subscription(
        Int32, 'exec_qos', lambda m: None, QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE),
        event_callbacks=SubscriptionEventCallbacks(incompatible_qos=incompatible.append))
    spinner = Spinner(executor)
    try:
        other = ros_node()
        other.create_publisher(Int32, 'exec_qos', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        wait_until(lambda: incompatible, 10, message='no incompatible-QoS event')
        assert incompatible[0].total_count >= 1
    finally:
        spinner.stop()
    assert spinner.error is None
