#!/usr/bin/env python3
"""Test-only node ``msg_check``: round-trips every glider_msgs type through msg_echo.

Publishes a filled sample of each message type on ``echo_in/<t>``, expects it back
unchanged on ``echo_out/<t>``, and calls ``set_glide_path``. No sleeps: it waits for the
publishers/subscriptions to match and for the service to appear, each with a timeout.
Prints one ``msg_check: OK ...`` line per interface; exits 0 when all passed, 1 otherwise.

Usage: msg_check.py [--timeout SEC] [--ros-args ...]
"""

import argparse
import sys
import time

import rclpy
from rclpy.node import Node

from glider_ros.node_tools import destroy_nodes

import msg_echo
import msg_samples


def spin_until(node, predicate, timeout):
    deadline = time.monotonic() + timeout
    while not predicate():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return False
        rclpy.spin_once(node, timeout_sec=min(0.1, remaining))
    return True


def run(node, timeout):
    messages, services = msg_samples.interfaces()
    failures = []
    pubs, subs, sent, received = {}, {}, {}, {}
    for k, name in enumerate(messages):
        cls = msg_samples.message_class(name)
        suffix = msg_samples.topic_suffix(name)
        pubs[name] = node.create_publisher(cls, f'echo_in/{suffix}', msg_echo.QOS)
        subs[name] = node.create_subscription(
            cls, f'echo_out/{suffix}',
            lambda msg, name=name: received.setdefault(name, msg), msg_echo.QOS)
        sent[name] = msg_samples.fill(cls(), seed=10.0 * (k + 1))

    def matched():
        return all(p.get_subscription_count() > 0 for p in pubs.values()) and \
            all(s.get_publisher_count() > 0 for s in subs.values())

    if not spin_until(node, matched, timeout):
        unmatched = [n for n in messages if pubs[n].get_subscription_count() == 0
                     or subs[n].get_publisher_count() == 0]
        print(f'msg_check: FAIL no match with msg_echo within {timeout} s for '
              f'{", ".join(unmatched)}')
        return 1
    for name in messages:
        pubs[name].publish(sent[name])
    spin_until(node, lambda: len(received) == len(messages), timeout)
    for name in messages:
        if name not in received:
            failures.append(name)
            print(f'msg_check: FAIL {name}: nothing came back within {timeout} s')
        elif received[name] != sent[name]:
            failures.append(name)
            print(f'msg_check: FAIL {name}: sent {sent[name]} got back {received[name]}')
        else:
            print(f'msg_check: OK {name} ({len(sent[name].get_fields_and_field_types())} '
                  f'fields)')

    for name in services:
        cls = msg_samples.service_class(name)
        client = node.create_client(cls, 'set_glide_path')
        if not client.wait_for_service(timeout_sec=timeout):
            failures.append(name)
            print(f'msg_check: FAIL {name}: service set_glide_path not available')
            continue
        request = cls.Request()
        msg_samples.fill(request, seed=99.0)
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        response = future.result() if future.done() else None
        expected = msg_echo.describe_path(request.path)
        if response is None:
            failures.append(name)
            print(f'msg_check: FAIL {name}: no response within {timeout} s')
        elif not response.success or response.message != expected:
            failures.append(name)
            print(f'msg_check: FAIL {name}: got {response}, expected success with '
                  f'message {expected!r}')
        else:
            print(f'msg_check: OK {name} (service: {response.message})')

    if failures:
        print(f'msg_check: {len(failures)} failed: {", ".join(failures)}')
        return 1
    print(f'msg_check: all {len(messages)} message types and {len(services)} service(s) '
          f'round-tripped: {", ".join(messages + services)}')
    return 0


def main():
    args = rclpy.utilities.remove_ros_args(sys.argv)[1:]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--timeout', type=float, default=20.0)
    options = parser.parse_args(args)
    rclpy.init(args=sys.argv)
    node = Node('msg_check')
    try:
        return run(node, options.timeout)
    finally:
        destroy_nodes([node])
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
