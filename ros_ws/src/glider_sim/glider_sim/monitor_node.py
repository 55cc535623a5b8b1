"""``monitor``: records a simulated run (truth, estimate, command) and summarises it.

Subscribes: ``truth/state``, ``estimate/state``, ``control/command``. Streams
``trajectory.csv`` (one row per truth stamp) and ``summary.json`` (rewritten every second
and at shutdown) into ``out_dir`` through :class:`glider_sim.trajectory.TrajectoryWriter`,
and prints the summary at shutdown: glide angle and speed at the end and at
``report_time``, the RMS estimation errors of v1 and v3 after ``settle_time``, the average
NEES of the dynamic states, the wall time and real-time factor. After a stop it first
takes what was already delivered (``drain_on_stop``, see glider_ros.node_tools.spin), so
the last rows have their commands.

Parameters: ``out_dir``, ``settle_time``, ``report_time``.
"""

import json
import math
import sys
import time

from glider_msgs.msg import ActuatorCommand, GliderState
from rclpy.clock import Clock, ClockType

from glider_ros.conversions import BadMessageError, msg_to_command, msg_to_state
from glider_ros.node_tools import GliderNode, non_negative, spin
from glider_ros.qos import RECORDING_QOS
from glider_sim.trajectory import TrajectoryWriter

NODE_NAME = 'monitor'


class MonitorNode(GliderNode):
    """Records truth, estimates and commands into trajectory.csv and summary.json."""

    #: After a stop, what was delivered is still taken (glider_ros.node_tools.spin).
    drain_on_stop = 2.0

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        p = self.parameters.declare
        out_dir = p('out_dir', '', 'folder for trajectory.csv and summary.json')
        settle_time = p('settle_time', 30.0, 'start of the error statistics [s]',
                        non_negative)
        report_time = p('report_time', 60.0, 'time of the reported glide [s]', non_negative)
        # Flushed every 10 rows and every second (the timer): a kill loses at most that.
        self.writer = TrajectoryWriter(out_dir or None, settle_time, report_time,
                                       flush_rows=10)
        self._wall = None                # (first, last) message wall times [s]
        self.inputs.subscribe(GliderState, 'truth/state', self.on_truth, RECORDING_QOS)
        self.inputs.subscribe(GliderState, 'estimate/state', self.on_estimate, RECORDING_QOS)
        self.inputs.subscribe(ActuatorCommand, 'control/command', self.on_command,
                              RECORDING_QOS)
        self.create_timer(1.0, self.on_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _take(self, msg, convert):
        try:
            item = convert(msg)
        except BadMessageError as exc:
            self.rejections.reject('message', str(exc))
            return None
        self.messages_handled += 1
        now = time.monotonic()
        self._wall = (now, now) if self._wall is None else (self._wall[0], now)
        return item

    def on_truth(self, msg):
        item = self._take(msg, msg_to_state)
        if item:
            self.writer.truth(item[0], item[1])

    def on_estimate(self, msg):
        item = self._take(msg, msg_to_state)
        if item:
            self.writer.estimate(*item)          # the last one of a stamp wins

    def on_command(self, msg):
        item = self._take(msg, msg_to_command)
        if item:
            self.writer.command(*item)

    def _extra(self):
        extra = {'rejected': dict(self.rejections.counts)}
        if self._wall is not None:
            wall = self._wall[1] - self._wall[0]
            t_end = self.writer.summary.result().get('t_end', 0.0)
            extra.update(wall_time=wall,
                         real_time_factor=t_end / wall if wall > 0 else math.inf)
        return extra

    def on_timer(self):
        self.writer.extra = self._extra()
        self.writer.poll(time.monotonic())

    def on_shutdown(self):
        self.writer.extra = self._extra()
        summary = self.writer.close()
        print('summary: ' + json.dumps(summary), flush=True)


def main(args=None):
    """Entry point of ``ros2 run glider_sim monitor``."""
    return spin(MonitorNode, args)


if __name__ == '__main__':
    sys.exit(main())
