"""QoS profiles of the glider topics.

Data topics (sensors, state, estimate, command) are reliable and transient-local with a
deep history: a lockstep step is never lost to a late discovery, a subscriber that falls
behind for a while (up to the depth) loses nothing, and a subscriber with the default QoS
(reliable, volatile) is compatible. Recording subscribers queue deeper still. The glide
path is latched (depth 1). /clock is volatile, with a deep history too, so that a recorder
that falls behind the lockstep for a while still gets every tick.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)

LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)

CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)

RECORDING_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
