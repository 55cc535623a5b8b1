#!/usr/bin/env python3
"""Test-only node: injects the bad inputs of issue 11 into a running lockstep graph, in step
with it, and relays the controller's commands.

The controller runs with ``-r control/command:=control/command_raw``; this node relays
every command from ``control/command_raw`` to ``control/command``, and before it relays the
command stamped t of a step in :data:`FAULTS` it publishes that step's bad input. The
simulator takes its next step only once the relayed command is in, so every fault reaches
the observer and the controller while their clocks are at t (a step or two behind at
most): which check catches a fault does not depend on the machine's load.

Each fault is printed as ``injected <name> at <t> s`` once published; ``relayed <n>`` at
the end.
"""

import copy
import math
import sys

#: Step [s] -> fault. Each is rejected by the observer (a glide path by the controller too,
#: a command by the simulator too); see tests/test_reliability_graph.py for the count each
#: must give.
FAULTS = {
    8.0: 'glide path v_d=1e300',
    10.0: 'pitch stamped 1 s ahead',
    11.0: 'pitch stamped 1 h ahead',
    12.0: 'pitch duplicate stamp',
    13.0: 'pitch in the wrong frame',
    14.0: 'depth 1e300',
    15.0: 'command in the wrong frame',
    16.0: 'glide path rp3_d=1e300',
    17.0: 'command stamped 1 h ahead',
}
NS = 1_000_000_000


def main():
    from glider_msgs.msg import ActuatorCommand, Depth, GlidePath, Pitch
    from glider_ros.conversions import (
        glide_path_to_msg, measurement_to_msg, ns_to_time, time_to_ns)
    from glider_ros.node_tools import GliderNode, spin
    from glider_ros.qos import DATA_QOS, LATCHED_QOS

    faults = {int(round(t * NS)): name for t, name in FAULTS.items()}

    class FaultInjector(GliderNode):
        def __init__(self, startup_errors=(), **options):
            super().__init__('fault_injector', startup_errors, **options)
            self.relayed = 0
            self.last_pitch = None
            self.command_pub = self.create_publisher(ActuatorCommand, 'control/command',
                                                     DATA_QOS)
            self.path_pub = self.create_publisher(GlidePath, 'control/glide_path', LATCHED_QOS)
            self.pitch_pub = self.create_publisher(Pitch, 'sensors/pitch', DATA_QOS)
            self.depth_pub = self.create_publisher(Depth, 'sensors/depth', DATA_QOS)
            self.create_subscription(Pitch, 'sensors/pitch', self.on_pitch, DATA_QOS)
            self.create_subscription(ActuatorCommand, 'control/command_raw', self.on_command,
                                     DATA_QOS)

        def on_pitch(self, msg):
            if msg.header.frame_id == 'base_link_frd':     # the simulator's, not ours
                self.last_pitch = msg

        def on_command(self, msg):
            t_ns = time_to_ns(msg.header.stamp)
            name = faults.pop(t_ns, None)
            if name is not None:
                self.inject(name, t_ns, msg)
                print(f'injected {name} at {t_ns / NS:g} s', flush=True)
            self.command_pub.publish(msg)
            self.relayed += 1

        def inject(self, name, t_ns, command):
            xi = math.radians(-30.0)
            if name == 'glide path v_d=1e300':
                self.path_pub.publish(glide_path_to_msg(xi, 1e300, 0.04, t_ns))
            elif name == 'glide path rp3_d=1e300':
                self.path_pub.publish(glide_path_to_msg(xi, 0.3, 1e300, t_ns))
            elif name == 'pitch stamped 1 s ahead':
                self.pitch_pub.publish(measurement_to_msg(
                    'pitch', [self.last_pitch.theta], [1e-6], t_ns + NS, 'base_link_frd'))
            elif name == 'pitch stamped 1 h ahead':
                self.pitch_pub.publish(measurement_to_msg(
                    'pitch', [self.last_pitch.theta], [1e-6], t_ns + 3600 * NS,
                    'base_link_frd'))
            elif name == 'pitch duplicate stamp':
                # The step's pitch (one a step) again, its value changed: the first must be
                # kept.
                self.pitch_pub.publish(measurement_to_msg(
                    'pitch', [self.last_pitch.theta + 0.1], [self.last_pitch.variance], t_ns,
                    'base_link_frd'))
            elif name == 'pitch in the wrong frame':
                self.pitch_pub.publish(measurement_to_msg(
                    'pitch', [self.last_pitch.theta], [self.last_pitch.variance], t_ns,
                    'base_link'))
            elif name == 'depth 1e300':
                self.depth_pub.publish(measurement_to_msg('depth', [1e300], [1e-4], t_ns,
                                                          'map_ned'))
            elif name in ('command in the wrong frame', 'command stamped 1 h ahead'):
                # The step's command, its input doubled, before the controller's: taken, it
                # would change the flight.
                bad = copy.deepcopy(command)
                bad.u1, bad.u3, bad.u4 = 2.0 * bad.u1, 2.0 * bad.u3, 2.0 * bad.u4
                if name == 'command in the wrong frame':
                    bad.header.frame_id = 'base_link'
                else:
                    bad.header.stamp = ns_to_time(t_ns + 3600 * NS)
                self.command_pub.publish(bad)

        def on_shutdown(self):
            print(f'relayed {self.relayed}', flush=True)

    return spin(FaultInjector)


if __name__ == '__main__':
    sys.exit(main())
