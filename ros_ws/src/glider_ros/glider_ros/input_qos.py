"""Which QoS an input subscription asks for, given what its publishers offer (ROS-free).

Our own publishers offer reliable, transient-local data (:mod:`glider_ros.qos`), and our
subscriptions ask for the same: that is what makes the lockstep graph lossless and lets a
late subscriber get the history. A user's driver usually offers less: the default QoS is
reliable and *volatile*, ``qos_profile_sensor_data`` is *best effort* and volatile. DDS
matches a publisher to a subscription only when the offer is at least the request
(reliable >= best effort, transient_local >= volatile), so such a driver is never heard by
a transient-local subscription.

:func:`choose` is the rule of the adaptive input subscriptions
(:class:`glider_ros.inputs.InputSubscriptions`): ask for the preferred QoS (ours) as long
as every publisher offers it, and relax each policy only as far as the weakest publisher
needs. With only our publishers nothing changes (the lockstep stays bit for bit); with a
sensor-data driver the subscription becomes best effort and volatile. :func:`advice` is the
one log line that says what happened and how to get the strict QoS back.

Policies are named as rosbag2 names them: ``reliable`` / ``best_effort``,
``transient_local`` / ``volatile``.
"""

from typing import Iterable, List, Optional, Tuple

RELIABLE, BEST_EFFORT = 'reliable', 'best_effort'
TRANSIENT_LOCAL, VOLATILE = 'transient_local', 'volatile'

#: Strength order of each policy (an offer matches a request when it is at least as strong).
RELIABILITY_ORDER = {BEST_EFFORT: 0, RELIABLE: 1}
DURABILITY_ORDER = {VOLATILE: 0, TRANSIENT_LOCAL: 1}

Qos = Tuple[str, str]   # (reliability, durability)


def normalize(reliability: str, durability: str) -> Qos:
    """``(reliability, durability)`` with anything but ``reliable`` / ``transient_local``
    (``system_default``, ``unknown``, ``best_available``) taken as the weaker policy: what a
    subscription can always match."""
    rel = RELIABLE if str(reliability).lower() == RELIABLE else BEST_EFFORT
    dur = TRANSIENT_LOCAL if str(durability).lower() == TRANSIENT_LOCAL else VOLATILE
    return rel, dur


def mismatches(offered: Qos, requested: Qos) -> List[str]:
    """The policies in which ``offered`` is weaker than ``requested`` (empty: they match),
    e.g. ``['reliability: offered best_effort, requested reliable']``."""
    off, req = normalize(*offered), normalize(*requested)
    out = []
    if RELIABILITY_ORDER[off[0]] < RELIABILITY_ORDER[req[0]]:
        out.append(f'reliability: offered {off[0]}, requested {req[0]}')
    if DURABILITY_ORDER[off[1]] < DURABILITY_ORDER[req[1]]:
        out.append(f'durability: offered {off[1]}, requested {req[1]}')
    return out


def choose(offers: Iterable[Qos], preferred: Qos = (RELIABLE, TRANSIENT_LOCAL)) -> Qos:
    """The strongest request, up to ``preferred``, that every offer in ``offers`` matches.

    Parameters
    ----------
    offers : iterable of (str, str)
        ``(reliability, durability)`` offered by each publisher of the topic.
    preferred : (str, str)
        What the subscription asks for when every publisher offers it (ours: reliable,
        transient_local).

    Returns
    -------
    (str, str)
        ``preferred`` with each policy lowered to the weakest offer's (``preferred`` when
        there are no offers).
    """
    rel, dur = normalize(*preferred)
    for offer in offers:
        o_rel, o_dur = normalize(*offer)
        if RELIABILITY_ORDER[o_rel] < RELIABILITY_ORDER[rel]:
            rel = o_rel
        if DURABILITY_ORDER[o_dur] < DURABILITY_ORDER[dur]:
            dur = o_dur
    return rel, dur


def advice(topic: str, offers: Iterable[Qos], current: Qos, chosen: Optional[Qos]) -> str:
    """The one log line about an incompatible offer on ``topic``.

    ``chosen`` is the new request (None or equal to ``current``: the subscription cannot
    relax, e.g. the offending publisher already left or the mismatch is in another policy).
    The line names what was offered, what the node does and the fix for the publisher.
    """
    weak = sorted({normalize(*o) for o in offers if mismatches(o, current)})
    offered = ', '.join(f'{r}/{d}' for r, d in weak) or 'an incompatible QoS'
    fix = ('to keep lossless lockstep delivery and the late-joiner history, publish '
           f'{RELIABLE}/{TRANSIENT_LOCAL} (glider_ros.qos.DATA_QOS)')
    if chosen is None or normalize(*chosen) == normalize(*current):
        return (f'{topic}: a publisher offers {offered}, incompatible with the requested '
                f'{current[0]}/{current[1]}; it is not heard: {fix}')
    return (f'{topic}: a publisher offers {offered}, incompatible with the requested '
            f'{current[0]}/{current[1]}; subscribing {chosen[0]}/{chosen[1]} instead so that '
            f'it is heard ({fix})')
