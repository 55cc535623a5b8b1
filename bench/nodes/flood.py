#!/usr/bin/env python3
"""Load generator of the recorder benchmark: GliderState messages at a ladder of rates.

Publishes, for each rate of ``--rates`` in turn, ``rate * --seconds`` messages (at most
``--max-messages``) on the topic ``flood_<k>`` (k = index of the rate), paced evenly, then
pauses ``--pause`` seconds. The message is the demo's largest, estimate/state: a
GliderState with its 121-entry covariance (1084 bytes of CDR), published with the data
topics' QoS (glider_ros.qos.DATA_QOS). Each header stamp is the system time just before
publication (the recorder logs its receive time on the same clock: use_sim_time off), and
``x`` counts the messages of a topic. Starts once ``--ready-topic`` has a message (the
recorder's handshake) and every flood topic has a subscriber. Ends with one line
``flood: {json}``: per phase the topic, the target and achieved rates and the count.
With ``--mark N`` it prints ``flood: sent N`` once the N-th message of the first phase is
out (for tests that act during a flood).
"""

import argparse
import json
import sys
import time

import rclpy
from glider_msgs.msg import GliderState
from rclpy.node import Node
from std_msgs.msg import String

from glider_ros.node_tools import destroy_nodes
from glider_ros.qos import DATA_QOS, LATCHED_QOS

NS = 1_000_000_000


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', required=True, help='comma-separated rates [msg/s]')
    parser.add_argument('--seconds', type=float, default=3.0, help='length of a phase [s]')
    parser.add_argument('--max-messages', type=int, default=100000,
                        help='at most this many messages per phase')
    parser.add_argument('--pause', type=float, default=1.5, help='pause between phases [s]')
    parser.add_argument('--ready-topic', default='recorder/ready')
    parser.add_argument('--timeout', type=float, default=60.0,
                        help='give up when the recorder is not ready within this [s]')
    parser.add_argument('--mark', type=int, default=0,
                        help='print "flood: sent N" once the N-th message is out (0: never)')
    return parser.parse_args(argv)


def publish_phase(pub, msg, rate, count, mark=0):
    """Publish ``count`` messages evenly at ``rate``; returns the wall time it took. After
    the ``mark``-th message (if any) print ``flood: sent <mark>``."""
    clock = time.perf_counter
    stamp = msg.header.stamp
    start = clock()
    sent = 0
    while sent < count:
        due = min(count, int((clock() - start) * rate) + 1)
        while sent < due:
            now = time.time_ns()
            stamp.sec, stamp.nanosec = now // NS, now % NS
            msg.x = float(sent)
            pub.publish(msg)
            sent += 1
            if sent == mark:
                print(f'flood: sent {mark}', flush=True)
        wait = start + sent / rate - clock()
        if wait > 0.0:
            time.sleep(wait)
    return clock() - start


def main(argv=None):
    from rclpy.utilities import remove_ros_args
    args = parse_args(remove_ros_args(sys.argv if argv is None else argv)[1:])
    rates = [float(r) for r in args.rates.split(',') if r]
    rclpy.init(args=sys.argv)
    node = Node('flood')
    pubs = [node.create_publisher(GliderState, f'flood_{k}', DATA_QOS)
            for k in range(len(rates))]
    ready = []
    node.create_subscription(String, args.ready_topic, ready.append, LATCHED_QOS)
    deadline = time.monotonic() + args.timeout
    while not (ready and all(p.get_subscription_count() > 0 for p in pubs)):
        if time.monotonic() > deadline:
            print('flood: ' + json.dumps({'error': 'the recorder was not ready'}), flush=True)
            return 1
        rclpy.spin_once(node, timeout_sec=0.05)
    msg = GliderState()
    msg.header.frame_id = 'map_ned'
    msg.covariance = [float(i % 11 == i // 11) for i in range(121)]
    phases = []
    for k, (pub, rate) in enumerate(zip(pubs, rates)):
        count = max(1, min(args.max_messages, int(round(rate * args.seconds))))
        wall = publish_phase(pub, msg, rate, count, args.mark if k == 0 else 0)
        phases.append({'topic': pub.topic_name, 'rate': rate, 'count': count, 'wall_s': wall,
                       'achieved_rate': count / wall if wall > 0 else float('inf')})
        time.sleep(args.pause)
    print('flood: ' + json.dumps({'phases': phases}), flush=True)
    destroy_nodes([node])
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
