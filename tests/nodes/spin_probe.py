#!/usr/bin/env python3
"""Test-only process for glider_ros.node_tools.spin: two node classes composed in one
process on one executor.

``spin_probe.py [end]`` builds ``probe_a`` and ``probe_b`` (GliderNodes), each with a
steady 10 ms timer that publishes a count on ``probe/<name>``, and prints ``up`` once both
ticked. Each one's ``on_shutdown`` publishes once more (the context must still be valid)
and prints ``shutdown <name> <ticks>``. With ``end``, probe_a ends the run with
``end_run(5)`` at its 5th tick; otherwise it runs until SIGINT or SIGTERM. With ``drain``
probe_b also takes Int32 messages on ``probe/in`` slowly (20 ms each, so a burst queues up),
counts them in ``messages_handled`` and drains after a stop (``drain_on_stop``); its
shutdown line ends with ``handled <n>``. With ``hang`` probe_b's 3rd tick never returns
(it waits on an event nothing sets, in ``stuck_in_a_callback``), so the process keeps
running after SIGINT and SIGTERM, as a node stuck in a call would.
"""

import sys
import threading
import time

from rclpy.clock import Clock, ClockType
from std_msgs.msg import Int32

from glider_ros.node_tools import GliderNode, spin

END = 'end' in sys.argv[1:]
DRAIN = 'drain' in sys.argv[1:]
HANG = 'hang' in sys.argv[1:]
TICKS = {}


def probe(name):
    class Probe(GliderNode):
        def __init__(self, startup_errors=(), **options):
            super().__init__(name, startup_errors, **options)
            self.ticks = 0
            self.pub = self.create_publisher(Int32, f'probe/{name}', 10)
            self.create_timer(0.01, self.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
            if DRAIN and name == 'probe_b':
                self.drain_on_stop = 30.0
                self.create_subscription(Int32, 'probe/in', self.on_in, 10000)

        def on_in(self, msg):
            time.sleep(0.02)
            self.messages_handled += 1

        def tick(self):
            self.ticks += 1
            TICKS[name] = self.ticks
            self.pub.publish(Int32(data=self.ticks))
            if self.ticks == 1 and len(TICKS) == 2:
                print('up', flush=True)
            if END and name == 'probe_a' and self.ticks == 5:
                self.end_run(5)
            if HANG and name == 'probe_b' and self.ticks == 3:
                stuck_in_a_callback()

        def on_shutdown(self):
            self.pub.publish(Int32(data=-1))
            print(f'shutdown {name} {self.ticks} handled {self.messages_handled}', flush=True)
    return Probe


def stuck_in_a_callback():
    print('stuck', flush=True)
    threading.Event().wait()


if __name__ == '__main__':
    sys.exit(spin([probe('probe_a'), probe('probe_b')]))
