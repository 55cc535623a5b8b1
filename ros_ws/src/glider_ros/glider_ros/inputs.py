"""Input subscriptions that hear a user's driver whatever QoS it offers (the rclpy wiring).

Every topic a glider node reads is subscribed through :class:`InputSubscriptions`
(``node.inputs.subscribe(...)`` on a :class:`glider_ros.node_tools.GliderNode`, the same
arguments as ``create_subscription``). It starts with the node's QoS (reliable,
transient-local: the lockstep graph is unchanged) and listens to rclpy's public
requested-incompatible-QoS event (``SubscriptionEventCallbacks(incompatible_qos=...)``).
When a publisher with a weaker offer appears (the default QoS: volatile;
``qos_profile_sensor_data``: best effort and volatile), the subscription is replaced, on
the next tick of a steady timer (never inside the event callback), by one that asks for
what every publisher of the topic offers (:func:`glider_ros.input_qos.choose`), and one
line says so and names the fix (:func:`glider_ros.input_qos.advice`). The request only
ever relaxes; see docs/interop.md for what a relaxed topic gives up.
"""

from dataclasses import dataclass, field
from typing import Any, Callable

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from glider_ros.input_qos import RELIABLE, TRANSIENT_LOCAL, advice, choose

#: Wall period of the timer that applies a pending change [s].
APPLY_PERIOD = 0.1
#: Ticks to wait for the offending publisher to show in the graph before giving up (and
#: logging that it is not heard).
MAX_TRIES = 30


def _name(policy) -> str:
    return getattr(policy, 'name', str(policy)).lower()


def qos_names(qos) -> tuple:
    """``(reliability, durability)`` names of an rclpy QoSProfile."""
    return _name(qos.reliability), _name(qos.durability)


def with_policies(qos: QoSProfile, reliability: str, durability: str) -> QoSProfile:
    """A copy of ``qos`` (same history and depth) with the named policies."""
    return QoSProfile(
        history=qos.history, depth=qos.depth,
        reliability=(ReliabilityPolicy.RELIABLE if reliability == RELIABLE
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if durability == TRANSIENT_LOCAL
                    else DurabilityPolicy.VOLATILE))


@dataclass
class Input:
    """One adaptive input: its subscription now and the QoS it asks for."""

    msg_type: Any
    topic: str
    callback: Callable
    qos: QoSProfile                     # what it asks for now
    preferred: tuple                    # (reliability, durability) it started with
    subscription: Any = None
    pending: int = 0                    # ticks spent waiting for the publisher's QoS
    logged: set = field(default_factory=set)

    @property
    def requested(self) -> tuple:
        return qos_names(self.qos)

    @property
    def relaxed(self) -> bool:
        """True once it asks for less than it started with."""
        return self.requested != self.preferred


class InputSubscriptions:
    """The adaptive input subscriptions of one node (see the module docstring).

    Attributes
    ----------
    inputs : list of Input
    switches : int
        Subscriptions replaced by a relaxed one so far.
    """

    def __init__(self, node):
        self.node = node
        self.inputs = []
        self.switches = 0
        self._timer = None

    def subscribe(self, msg_type, topic: str, callback: Callable, qos: QoSProfile) -> Input:
        """Subscribe ``callback`` to ``topic`` asking for ``qos``, relaxed when a
        publisher offers less; returns the :class:`Input` (``.subscription`` is the
        current rclpy subscription)."""
        item = Input(msg_type, topic, callback, qos, qos_names(qos))
        item.subscription = self._create(item)
        self.inputs.append(item)
        return item

    def relaxed(self) -> dict:
        """``{resolved topic: (reliability, durability)}`` of the relaxed inputs."""
        return {i.subscription.topic_name: i.requested for i in self.inputs if i.relaxed}

    # -- wiring -------------------------------------------------------------------------------
    def _create(self, item):
        events = SubscriptionEventCallbacks(
            incompatible_qos=lambda info, item=item: self._on_incompatible(item))
        return self.node.create_subscription(item.msg_type, item.topic, item.callback,
                                             item.qos, event_callbacks=events)

    def _on_incompatible(self, item):
        # Only note it: the subscription is replaced from the timer, not from its own event.
        if not item.pending:
            item.pending = 1
        if self._timer is None:
            self._timer = self.node.create_timer(
                APPLY_PERIOD, self._apply, clock=Clock(clock_type=ClockType.STEADY_TIME))
        elif self._timer.is_canceled():
            self._timer.reset()

    def _apply(self):
        for item in self.inputs:
            if item.pending:
                self._adapt(item)
        if not any(i.pending for i in self.inputs):
            self._timer.cancel()

    def _adapt(self, item):
        topic = item.subscription.topic_name
        offers = [qos_names(i.qos_profile)
                  for i in self.node.get_publishers_info_by_topic(topic)]
        current = item.requested
        chosen = choose(list(offers) + [current], item.preferred)
        if chosen == current:
            item.pending += 1
            if item.pending <= MAX_TRIES:
                return                  # the graph may not show the publisher yet
            self._log_once(item, advice(topic, offers, current, None))
            item.pending = 0
            return
        self._log_once(item, advice(topic, offers, current, chosen))
        self.node.destroy_subscription(item.subscription)
        item.qos = with_policies(item.qos, *chosen)
        item.subscription = self._create(item)
        item.pending = 0
        self.switches += 1

    def _log_once(self, item, line):
        key = line.split(';')[0]
        if key not in item.logged:
            item.logged.add(key)
            self.node.get_logger().warning(line)
