"""``recorder``: records topics into MCAP bags that ROS 2 and Foxglove tools open.

Subscribes, as serialized CDR (raw subscriptions: what arrives is written, never
re-serialized), to every topic that matches ``topics`` and not ``exclude`` (default:
everything under the node's namespace, plus /clock), found in the ROS graph every
``discovery_period`` seconds, so topics are picked up as they appear. A topic is
subscribed once it has a publisher, with the QoS adapted to the publishers' offers as
rosbag2 does (reliable / transient_local when every publisher offers it) and a history of
``qos.depth`` messages, so that bursts are queued and latched messages are received.

The bag (see glider_bag.writer) gets, per topic, the type's full message definition and
the offered QoS profiles; each message's log time is its receive time on the recorder's
clock (simulated time with use_sim_time; what arrives before the first /clock is held and
logged at its stamp, not at 0), its publish time the header stamp when the type has a
header. Files: ``output_dir``/``file_name`` (default
``<prefix>_<YYYYmmdd-HHMMSS>.mcap``); an existing file is never replaced unless
``overwrite`` is true (the recorder writes ``name-2.mcap`` instead and says so); with
``split.max_size`` [bytes] or ``split.max_duration`` [s] the bag is a series
``name_0.mcap``, ``name_1.mcap``, ... Chunks are ``chunk_size`` bytes, compressed
(``compression``: zstd, lz4 or none), and the chunk in progress is written out at least
every ``flush_period`` seconds, so that a recorder killed with SIGKILL leaves a readable
file that lacks at most that much.

On SIGINT/SIGTERM (glider_ros.node_tools.spin ends the spin between two callbacks, so no
message being written is cut off, and the context stays up) the recorder takes what is
still queued (spin's drain, for up to ``drain_timeout`` seconds), finalizes the file (summary,
statistics, indexes) and reports, per topic, the messages received and written (log lines
and one ``recorded: {json}`` line on stdout).

Losses are counted and reported, never hidden: ``written`` counts what is in the file (see
glider_bag.writer). A failed write (e.g. a full disk) stops the recording with one error
line; every message received after it, and those of the chunk that failed, are reported as
lost, and a bag left without its summary is named with the command that repairs it
(``python -m glider_bag repair BAG``). Below ``min_free_space`` bytes of free disk space the
recorder finalizes the bag while there is room and stops writing (the losses are reported
the same way).

Start-up handshake: once every topic listed in ``ready.wait_for`` is subscribed and
matched with a publisher, the recorder publishes the bag path on ``ready.topic`` (default
``recorder/ready``, std_msgs/String, latched) and subscribes to it itself, so that a node
that waits for a topic with a publisher and a subscriber (the simulator's
``lockstep.ready_topics``) starts only when the recording has begun.
"""

import functools
import json
import os
import sys
import tempfile
from collections import Counter

from rclpy.clock import Clock, ClockType
from std_msgs.msg import String

from glider_bag.definitions import cdr_header_stamp
from glider_bag.discovery import TopicDiscovery, resolve
from glider_bag.writer import (
    BagError, BagWriter, free_path, split_name, taken, timestamped_name)
from glider_ros.config import period, time_span
from glider_ros.node_tools import GliderNode, one_of, spin
from glider_ros.qos import LATCHED_QOS

NODE_NAME = 'recorder'
NS = 1_000_000_000


def positive_int(value):
    """Check: an integer > 0."""
    if not (isinstance(value, int) and not isinstance(value, bool) and value > 0):
        return 'must be an integer > 0'
    return None


def non_negative_int(value):
    """Check: an integer >= 0."""
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= 0):
        return 'must be an integer >= 0'
    return None


#: With use_sim_time, at most this many messages are held until the first /clock (see
#: ``_write_or_hold``); past that they are logged at 0 as they come.
MAX_HELD = 10_000


class RecorderNode(GliderNode):
    """The recorder; see the module docstring."""

    def __init__(self, startup_errors=(), **node_options):
        super().__init__(NODE_NAME, startup_errors, **node_options)
        p = self.parameters.declare
        ns = self.get_namespace()
        self.patterns = [resolve(t, ns) for t in p(
            'topics', ['*', '/clock'], 'topics or fnmatch patterns to record; relative ones '
            'are under the node namespace') if t]
        self.excluded = [resolve(t, ns) for t in p(
            'exclude', ['/rosout', '/parameter_events'], 'topics or patterns never recorded')
            if t]
        output_dir = p('output_dir', '.', 'folder of the bag files')
        file_name = p('file_name', '', 'bag file name (empty: <prefix>_<timestamp>.mcap)')
        prefix = p('prefix', 'glider', 'file name prefix when file_name is empty')
        overwrite = p('overwrite', False, 'replace an existing bag file')
        compression = p('compression', 'zstd', 'chunk compression: zstd, lz4 or none',
                        one_of('zstd', 'lz4', 'none'))
        chunk_size = p('chunk_size', 1024 * 1024, 'uncompressed chunk size [bytes]',
                       positive_int)
        flush_period = p('flush_period', 1.0, 'write the chunk in progress at least this '
                         'often [s wall] (0: only full chunks)', time_span)
        split_size = p('split.max_size', 0, 'start a new file beyond this size [bytes] (0: '
                       'never)', non_negative_int)
        split_duration = p('split.max_duration', 0.0, 'start a new file after this much log '
                           'time [s] (0: never)', time_span)
        self.min_free_space = p('min_free_space', 50_000_000, 'stop writing, with the bag '
                                'finalized, below this much free disk space [bytes] (0: '
                                'write until a write fails)', non_negative_int)
        self.depth = p('qos.depth', 10000, 'history depth of the recording subscriptions',
                       positive_int)
        discovery_period = p('discovery_period', 0.1, 'graph polling period [s wall]',
                             period)
        self.drain_timeout = p('drain_timeout', 1.0, 'at shutdown, keep taking queued '
                               'messages for up to this long [s wall]', time_span)
        # glider_ros.node_tools.spin delivers what is queued after a stop (on_stop, then
        # on_message until messages_handled rests, at most drain_timeout), then on_shutdown.
        self.drain_on_stop = self.drain_timeout
        self._handled_at_stop = None
        self.wait_for = [resolve(t, ns) for t in p(
            'ready.wait_for', [''], 'topics that must be recorded before ready.topic is '
            'announced') if t]
        ready_topic = p('ready.topic', 'recorder/ready', 'where the recorder announces that '
                        'it records (empty: no announcement)')
        self.ready_topic = resolve(ready_topic, ns) if ready_topic else ''

        self.writer = self._open_writer(output_dir, file_name or timestamped_name(prefix),
                                        overwrite, compression, chunk_size, split_size,
                                        int(round(split_duration * NS)))
        self.discovery = TopicDiscovery(self, self.patterns, self.excluded, self.depth,
                                        self.rejections.reject, never=[self.ready_topic])
        self.subscriptions_by_topic = {}
        self.received = Counter()
        self._stop_logged = False
        self._ready_pub = None
        self._ready_sub = None
        self._finished = False
        # With use_sim_time the clock reads 0 until its first /clock: what arrives before
        # (latched topics) is held and written at the first time known (a recorded /clock's
        # stamp, or the clock once it moves), not at log time 0 ahead of a wall-clock-like
        # simulated time, which a replay would wait decades to reach.
        self._held = []
        self._time_known = False
        self._first_clock = 0
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery = self.create_timer(discovery_period, self.discover, clock=wall)
        self._flusher = (self.create_timer(flush_period, self.flush, clock=wall)
                         if flush_period > 0 else None)
        self.get_logger().info(f'recording into {self.writer.path} (topics '
                               f'{", ".join(self.patterns)}; excluded '
                               f'{", ".join(self.excluded) or "none"})')
        self.discover()

    # -- set-up -------------------------------------------------------------------------------
    def _open_writer(self, output_dir, name, overwrite, compression, chunk_size, split_size,
                     split_duration):
        path = name if os.path.isabs(name) else os.path.join(output_dir or '.', name)
        split = bool(split_size or split_duration)
        kwargs = dict(overwrite=overwrite, compression=compression, chunk_size=chunk_size,
                      split_size=split_size, split_duration=split_duration,
                      min_free_space=self.min_free_space)
        tried = []
        for attempt in range(5):
            first = split_name(path, 0) if split else path      # said when it exists
            if not overwrite and taken(path, split):
                new = free_path(path, split)
                what = first if not split else f'a part {split_name(path, "<n>")}'
                self.rejections.reject(
                    'parameter', f'{what} exists (set overwrite:=true to replace it); '
                                 f'recording to {split_name(new, 0) if split else new} instead')
                path = new
            try:
                return BagWriter(path, **kwargs)
            except FileExistsError:
                continue            # created meanwhile: pick the next free name
            except OSError as exc:
                # Then the working directory, then the temporary one (a recorder started
                # from a read-only directory, e.g. / by a service manager).
                tried.append(os.path.dirname(os.path.abspath(path)))
                folders = [d for d in (os.getcwd(), tempfile.gettempdir())
                           if os.path.abspath(d) not in tried]
                if not folders:
                    self.get_logger().error(
                        f'cannot write {path} ({exc.strerror}), nor into '
                        f'{", ".join(tried[:-1])}: nothing to record into; exiting')
                    raise SystemExit(2)
                fallback = os.path.join(folders[0], os.path.basename(path))
                self.rejections.reject('parameter', f'cannot write {path} ({exc.strerror}); '
                                                    f'recording to {fallback} instead')
                path = fallback
        return BagWriter(free_path(path, split), **kwargs)

    # -- discovery ----------------------------------------------------------------------------
    def discover(self):
        """Subscribe to the wanted topics that have appeared (with a publisher) since."""
        if self._finished:
            return
        for found in self.discovery.poll():
            self._subscribe(found)
        self._check_ready()

    def _subscribe(self, found):
        topic = found.topic
        try:
            self.writer.add_topic(topic, found.type_name, found.profiles, found.type_hash)
        except BagError as exc:
            self.rejections.reject('topic', f'{topic}: {exc}; not recorded')
            return
        self.subscriptions_by_topic[topic] = self.create_subscription(
            found.msg_class, topic, functools.partial(self.on_message, topic), found.qos,
            raw=True)
        self.get_logger().info(f'recording {topic} ({found.type_name}, {found.reliability}, '
                               f'{found.durability}, depth {self.depth})')

    def _check_ready(self):
        if self._ready_pub is not None or not self.ready_topic:
            return
        for topic in self.wait_for:
            sub = self.subscriptions_by_topic.get(topic)
            if sub is None or sub.get_publisher_count() == 0:
                return
        self._ready_pub = self.create_publisher(String, self.ready_topic, LATCHED_QOS)
        self._ready_sub = self.create_subscription(String, self.ready_topic, lambda msg: None,
                                                   LATCHED_QOS)
        self._ready_pub.publish(String(data=self.writer.path))
        self.get_logger().info(f'ready ({len(self.subscriptions_by_topic)} topics): announced '
                               f'on {self.ready_topic}')

    # -- messages -----------------------------------------------------------------------------
    def on_message(self, topic, data):
        self.messages_handled += 1
        self.received[topic] += 1
        self._write_or_hold(topic, data, self.get_clock().now().nanoseconds)

    def _write_or_hold(self, topic, data, now):
        clock = self.get_clock()
        if now or not getattr(clock, 'ros_time_is_active', False):
            self._time_known = True
        elif topic == '/clock' and not self._time_known:
            stamp = cdr_header_stamp(data)      # a Clock's time leads its CDR as a stamp
            if stamp is not None:
                self._time_known, self._first_clock = True, stamp
        if not self._time_known:
            if len(self._held) < MAX_HELD:
                self._held.append((topic, data))
                return
            # No /clock comes (a graph on simulated time without a clock publisher): what
            # is held would grow without bound and be lost to a SIGKILL. Logged at 0.
            self.get_logger().warning(
                f'use_sim_time, but no /clock after {MAX_HELD} messages: they are logged at '
                'time 0 (is a clock publisher running, and /clock recorded?)')
            self._time_known = True
        if now == 0 and self._first_clock:
            now = self._first_clock             # the clock has not taken the /clock yet
        self._release(now)
        self._write(topic, data, now)

    def _release(self, log_time):
        """Write the messages held before the first simulated time, at ``log_time``."""
        held, self._held = self._held, []
        for topic, data in held:
            self._write(topic, data, log_time)

    def _write(self, topic, data, log_time):
        try:
            self.writer.write(topic, data, log_time)
        except (BagError, OSError, ValueError) as exc:
            self.rejections.reject('write', f'{topic}: {exc}')
        self._check_stopped()

    def _check_stopped(self):
        """Log once, clearly, when the writer stops writing (a failed write, a full disk)."""
        if self.writer.stopped is not None and not self._stop_logged:
            self._stop_logged = True
            lost = sum(self.writer.lost.values())
            self.get_logger().error(
                f'recording stopped: {self.writer.stopped}; {lost} messages lost so far, '
                'every later one is lost too (counted in the final report)'
                + ('' if self.writer.finalized else
                   f'; repair the bag with: python -m glider_bag repair {self.writer.path}'))

    def flush(self):
        """Write the chunk in progress out (timer)."""
        if self._finished:
            return
        try:
            self.writer.flush()
        except OSError as exc:
            self.rejections.reject('write', f'flush: {exc}')
        self._check_stopped()

    # -- shutdown -----------------------------------------------------------------------------
    def on_stop(self):
        """The stop request: what arrives from now on is the drain (spin's)."""
        self._handled_at_stop = self.messages_handled

    def on_shutdown(self):
        """Drain, finalize the bag and report received versus written per topic."""
        if self._finished:
            return
        drained = 0 if self._handled_at_stop is None \
            else self.messages_handled - self._handled_at_stop
        self._finished = True
        self._release(self._first_clock or self.get_clock().now().nanoseconds)
        try:
            files = self.writer.finish()
        except OSError as exc:
            files = list(self.writer.paths)
            self.rejections.reject('write', f'finishing {self.writer.path}: {exc}')
        self._check_stopped()
        counts = self.writer.counts
        topics = {t: {'received': self.received[t], 'written': counts.get(t, 0),
                      'lost': self.received[t] - counts.get(t, 0)}
                  for t in sorted(set(counts) | set(self.received))}
        lost = {t: c['lost'] for t, c in topics.items() if c['lost']}
        written = sum(c['written'] for c in topics.values())
        size = sum(os.path.getsize(f) for f in files if os.path.exists(f))
        # When the context is already shut down rosout is gone: plain lines then.
        lines = [f'wrote {", ".join(files)}: {written} messages on '
                 f'{len(topics)} topics, {size / 1e6:.2f} MB ({drained} taken at shutdown)']
        lines += [f'  {t}: received {c["received"]}, written {c["written"]}'
                  + (f', LOST {c["lost"]}' if c['lost'] else '')
                  for t, c in topics.items()]
        if lost:
            lines.append(f'ERROR: {sum(lost.values())} messages received but not written '
                         f'({self.writer.stopped or "write errors"}): {lost}')
        if not self.writer.finalized:
            lines.append(f'ERROR: the bag is not finalized; repair it with: python -m '
                         f'glider_bag repair {self.writer.path}')
        if self.context.ok():
            for line in lines:          # one call site per severity (rclpy requires it)
                if line.startswith('ERROR'):
                    self.get_logger().error(line[len('ERROR: '):])
                else:
                    self.get_logger().info(line)
        else:
            print('\n'.join(f'[{self.get_fully_qualified_name()}] {line}' for line in lines),
                  flush=True)
        print('recorded: ' + json.dumps({
            'files': files, 'messages': written, 'bytes': size,
            'topics': topics, 'drained': drained, 'lost': sum(lost.values()),
            'stopped': self.writer.stopped, 'finalized': self.writer.finalized,
            'rejected': dict(self.rejections.counts)}), flush=True)


def main(args=None):
    """Entry point of ``ros2 run glider_bag recorder``."""
    return spin(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
