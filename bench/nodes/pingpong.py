#!/usr/bin/env python3
"""Message round trips between two processes: the graph's per-message floor.

``pingpong.py pong`` answers every GliderState on ``ping`` with the same message on
``pong``; ``pingpong.py ping N`` sends one, waits for the answer, N times over, and prints
``pingpong: {json}`` with the round trips per second and the CPU seconds it used (the
whole process, with the DDS threads, and the spinning thread alone). ``pingpong.py local
N`` runs both in one process on one executor, as nodes composed in one process talk
(``ping_cpu_s`` is then the CPU of both ends). Both use
the data topics' QoS and the message of estimate/state (GliderState with its covariance),
and spin with the nodes' executor (glider_ros.executor.make_executor: GLIDER_EXECUTOR).
"""

import json
import sys
import time

import rclpy
from glider_msgs.msg import GliderState
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from glider_ros.executor import make_executor
from glider_ros.node_tools import destroy_nodes
from glider_ros.qos import DATA_QOS


def main(argv=None):
    args = remove_ros_args(sys.argv if argv is None else argv)[1:]
    role = args[0]
    count = int(args[1]) if len(args) > 1 else 0
    rclpy.init(args=sys.argv)
    roles = ('ping', 'pong') if role == 'local' else (role,)
    nodes, pubs, subs = {}, {}, {}
    for r in roles:
        nodes[r] = Node(f'pingpong_{r}')
        pubs[r] = nodes[r].create_publisher(GliderState, r, DATA_QOS)
    node, pub = nodes[roles[0]], pubs[roles[0]]
    msg = GliderState()
    msg.covariance = [float(i % 11 == i // 11) for i in range(121)]
    state = {'n': 0, 't0': None, 'cpu0': None, 'thread0': None, 'done': False}

    def on_pong(received):
        pubs['pong'].publish(received)

    def on_ping(received):
        state['n'] += 1
        if state['n'] == 1:                 # the first round trip starts the clock
            state['t0'], state['cpu0'] = time.perf_counter(), time.process_time()
            state['thread0'] = time.thread_time()
        if state['n'] > count:
            wall = time.perf_counter() - state['t0']
            cpu = time.process_time() - state['cpu0']
            thread = time.thread_time() - state['thread0']
            print('pingpong: ' + json.dumps({
                'round_trips': count, 'wall_s': wall, 'round_trips_per_s': count / wall,
                'us_per_round_trip': wall / count * 1e6, 'ping_cpu_s': cpu,
                'ping_thread_cpu_s': thread, 'local': role == 'local'}), flush=True)
            state['done'] = True
            return
        pub.publish(msg)

    for r in roles:
        subs[r] = nodes[r].create_subscription(
            GliderState, 'pong' if r == 'ping' else 'ping', on_ping if r == 'ping' else on_pong,
            DATA_QOS)
    sub = subs[roles[0]]
    executor = make_executor(node.context)
    for n in nodes.values():
        executor.add_node(n)
    code = 0
    try:
        if role in ('ping', 'local'):
            while sub.get_publisher_count() == 0 or pub.get_subscription_count() == 0:
                executor.spin_once(timeout_sec=0.05)
            pub.publish(msg)
        while rclpy.ok(context=node.context) and not state['done']:
            executor.spin_once(timeout_sec=0.5)
    except SystemExit as exc:
        code = exc.code or 0
    except KeyboardInterrupt:
        pass
    except rclpy.executors.ExternalShutdownException:
        pass
    finally:
        for n in nodes.values():
            executor.remove_node(n)
        executor.shutdown()
        destroy_nodes(list(nodes.values())[::-1])
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
