"""``replay``: republish MCAP bags onto their topics with the original timing.

Usage::

    replay [OPTIONS] BAG [BAG ...] [--ros-args ...]

Plays the messages of the bags (several: one after the other, e.g. the parts of a split
recording), each at its time relative to the first, divided by ``--rate``; the serialized
data is published as recorded (translated by field name into the installed type when the
bag recorded another definition of it: :mod:`glider_bag.migrate`). By default the order
and the timing are the log times, i.e. when the recorder received the messages; ``--order
publish`` plays by publish time (the header stamps) instead. Publishers take the
reliability and durability that the recorded publishers offered (reliable /
transient_local when they all did) and a history of ``--qos-depth``.

Options::

    --topics PATTERN ...   play only these topics (exact names or fnmatch patterns such
                           as '/glider/sensors/*'); default: all
    --exclude PATTERN ...  never play these
    --remap FROM:=TO       publish topic FROM on TO (repeatable); FROM and TO ending in '/'
                           remap a namespace prefix
    --rate R               speed factor (default 1; 10 plays ten times faster)
    --order log|publish    play by log time (default) or by publish time (header stamps)
    --clock                publish /clock with the playback time (the log or publish time
                           of the messages), so that nodes on use_sim_time follow the bag
                           (a recorded /clock is then not played)
    --loop                 play again and again until interrupted
    --wait-for-subscribers wait until every played topic (and /clock with --clock) has a
                           subscriber before starting
    --wait-timeout S       ... for at most S seconds, then play anyway (default 30)
    --qos-depth N          history depth of the publishers (default 1000)
    --lockstep TOPIC       play in lockstep with a node under test: by publish time, one
                           stamp at a time (its other topics first, then its
                           --lockstep-inputs, once the first message of every other topic
                           is acknowledged), and before the next stamp wait until TOPIC
                           has received one message per input message of the stamp (e.g. an
                           observer's estimate per lockstep/step message); deterministic
                           whatever the load (TOPIC is read with the QoS its publishers
                           offer, else the bag's: from a transient-local publisher an answer
                           published before the match is not lost; so use a fresh node,
                           as answers in its history from before the replay would count; a
                           later publisher it cannot match is named on one line)
    --lockstep-inputs PATTERN ...   the topics that each cause one message on TOPIC
                           (default: every played topic)
    --lockstep-timeout S   wait at most S seconds for a stamp's answers (default 10)
    --info                 print what the bags hold (topics, types, counts, QoS, damage) and
                           exit

A truncated or damaged bag is played as far as it is readable; what could not be read is
said on stderr, one line per problem (byte offset, what was skipped). A topic that cannot be
published as recorded (a type not installed, messages not encoded as cdr, a name that is not
a ROS topic name: a foreign bag's) is named on one line and not played. Exit status: 0 when
played (or interrupted with Ctrl-C), 2 with one line on stderr for bad usage or a bag with
nothing readable.
"""

import argparse
import fnmatch
import importlib
import itertools
import math
import sys
import time

from glider_bag.reader import BagInfo, BagReader, BagReadError

PROG = 'replay'
NS = 1_000_000_000
#: At the end, at most this long [s] is spent waiting for the played messages to be
#: acknowledged by their subscribers.
DELIVERY_TIMEOUT = 5.0


class UsageError(Exception):
    """Bad command line or unusable input: one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def parse_args(argv):
    """Options of the command line (ROS arguments already removed)."""
    parser = _Parser(prog=PROG, description=' '.join(__doc__.split('\n\n')[0].split()),
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bags', nargs='+', metavar='BAG', help='MCAP file(s)')
    parser.add_argument('--topics', nargs='+', metavar='PATTERN', default=None)
    parser.add_argument('--exclude', nargs='+', metavar='PATTERN', default=[])
    parser.add_argument('--remap', action='append', metavar='FROM:=TO', default=[])
    parser.add_argument('--rate', type=float, default=1.0)
    parser.add_argument('--order', choices=('log', 'publish'), default=None)
    parser.add_argument('--clock', action='store_true')
    parser.add_argument('--loop', action='store_true')
    parser.add_argument('--wait-for-subscribers', action='store_true')
    parser.add_argument('--wait-timeout', type=float, default=30.0, metavar='S')
    parser.add_argument('--qos-depth', type=int, default=1000, metavar='N')
    parser.add_argument('--lockstep', metavar='TOPIC', default=None)
    parser.add_argument('--lockstep-inputs', nargs='+', metavar='PATTERN', default=None)
    parser.add_argument('--lockstep-timeout', type=float, default=10.0, metavar='S')
    parser.add_argument('--info', action='store_true')
    args = parser.parse_args(argv)
    if not (math.isfinite(args.rate) and args.rate > 0.0):
        raise UsageError(f'--rate must be a number > 0 (got {args.rate})')
    for name in ('wait_timeout', 'lockstep_timeout'):
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 0.0):
            raise UsageError(f"--{name.replace('_', '-')} must be >= 0 (got {value})")
    if not 1 <= args.qos_depth <= 2 ** 31 - 1:     # a DDS history depth is an int32
        raise UsageError(f'--qos-depth must be 1 to {2 ** 31 - 1} (got {args.qos_depth})')
    if args.lockstep is not None:
        if not args.lockstep.startswith('/'):
            raise UsageError(f"--lockstep needs an absolute topic name, not '{args.lockstep}'")
        if args.order == 'log':
            raise UsageError('--lockstep plays by publish time: drop --order log')
        args.order = 'publish'
    elif args.lockstep_inputs is not None:
        raise UsageError('--lockstep-inputs needs --lockstep TOPIC')
    args.order = args.order or 'log'
    args.remaps = parse_remaps(args.remap)
    return args


def parse_remaps(items):
    """``[(from, to)]`` of ``FROM:=TO`` items (absolute names; prefixes end in '/')."""
    remaps = []
    for item in items:
        source, sep, target = item.partition(':=')
        if not sep or not source.startswith('/') or not target.startswith('/'):
            raise UsageError(f"--remap needs FROM:=TO with absolute topic names, not '{item}'")
        if source.endswith('/') != target.endswith('/'):
            raise UsageError(f"--remap {item}: a namespace (ending in '/') maps to a namespace")
        remaps.append((source, target))
    return remaps


def remapped(topic, remaps):
    """Topic name after the first remap rule that applies."""
    for source, target in remaps:
        if source.endswith('/') and topic.startswith(source):
            return target + topic[len(source):]
        if topic == source:
            return target
    return topic


def _absolute(pattern):
    return pattern if pattern.startswith(('/', '*')) else '/' + pattern


def select_topics(topics, include=None, exclude=(), clock=False):
    """Names of ``topics`` to play: matching ``include`` (None: all), not ``exclude``;
    with ``clock`` the recorded /clock is left out (the player publishes its own)."""
    chosen = []
    for name in topics:
        if include is not None and not matches(name, include):
            continue
        if matches(name, exclude):
            continue
        if clock and name == '/clock':
            continue
        chosen.append(name)
    return chosen


def open_bags(paths):
    """``[(reader, info)]`` of the bags, scanned. Raises UsageError for an unusable one."""
    out = []
    for path in paths:
        try:
            reader = BagReader(path)
        except BagReadError as exc:
            raise UsageError(str(exc)) from None
        out.append((reader, reader.scan()))
    return out


def schedule(bags, topics, order='log'):
    """``(key, message)`` in play order: file order keyed by log time, or (``order``
    'publish') sorted by publish time, file order among equal stamps. ``bags``: [(reader,
    info)] as :func:`open_bags` returns; the problems of this second read are not kept (they
    were reported after the scan)."""
    wanted = set(topics)

    def read():
        for reader, _ in bags:
            yield from reader.messages(wanted, info=BagInfo(reader.path, reader.size))

    if order == 'log':
        for msg in read():
            yield msg.log_time, msg
    else:
        for msg in sorted(read(), key=lambda m: m.publish_time):
            yield msg.publish_time, msg


def matches(name, patterns):
    """True when ``name`` matches one of the fnmatch ``patterns`` (absolute names)."""
    return any(fnmatch.fnmatchcase(name, _absolute(p)) for p in patterns)


def _qos_text(profiles):
    from glider_bag.qos_yaml import adapted_request
    if not profiles:
        return 'no QoS recorded'
    reliability, durability = adapted_request(profiles)
    return f'{reliability}, {durability}'


def describe(info):
    """Lines of ``--info`` for one scanned bag."""
    state = 'complete' if info.finished else 'NOT FINALIZED'
    lines = [f'bag: {info.path} ({info.size / 1e6:.2f} MB, {state})',
             f'profile: {info.profile or "?"}, written by: {info.library or "?"}']
    if info.start_time is not None:
        lines.append(f'messages: {info.message_count}, log time {info.start_time / NS:.3f} '
                     f'to {info.end_time / NS:.3f} s ({info.duration / NS:.3f} s)')
    else:
        lines.append('messages: 0')
    lines.append('topics:')
    width = max([len(t) for t in info.topics] + [5])
    type_width = max([len(t.type_name or '?') for t in info.topics.values()] + [1])
    count_width = max([len(str(t.count)) for t in info.topics.values()] + [1])
    for name in sorted(info.topics):
        t = info.topics[name]
        lines.append(f'  {name:<{width}}  {t.type_name or "?":<{type_width}}  '
                     f'{t.count:>{count_width}} msgs  {t.message_encoding}, '
                     f'{_qos_text(t.qos_profiles)}')
    for problem in info.problems:
        lines.append(f'problem: {problem}')
    return lines


def _name_error(name):
    """Why ``name`` is not a valid absolute ROS topic name (one line), or None."""
    from rclpy.exceptions import NameValidationException
    from rclpy.validate_full_topic_name import validate_full_topic_name
    try:
        validate_full_topic_name(name)
    except NameValidationException as exc:
        return str(exc).splitlines()[0].replace('Invalid topic name: ', '').rstrip(':')
    return None


def first_topics(bags):
    """``{topic name: TopicInfo}`` of ``bags`` (``[(path, BagInfo)]``), each name's from
    the first bag that has it: the type a topic is played as."""
    topics = {}
    for _, info in bags:
        for name, topic in info.topics.items():
            topics.setdefault(name, topic)
    return topics


def check_names(bags, chosen, args):
    """The ``chosen`` topics that can be published: a recorded name that is not a ROS
    topic name (a foreign bag's) is left out with one line on stderr; a --remap or
    --lockstep name that is not one, or two topics of different types remapped onto one
    name (rclpy refuses the second publisher), is a :class:`UsageError`."""
    if args.lockstep is not None and _name_error(args.lockstep):
        raise UsageError(f'--lockstep {args.lockstep}: {_name_error(args.lockstep)}')
    types = {name: topic.type_name for name, topic in first_topics(bags).items()}
    targets = {'/clock': ('rosgraph_msgs/msg/Clock', '--clock')} if args.clock else {}
    kept = []
    for name in chosen:
        target = remapped(name, args.remaps)
        problem = _name_error(target)
        if problem and target != name:
            raise UsageError(f'--remap makes {name} into {target}, not a topic name: '
                             f'{problem}')
        if problem:
            print(f'{PROG}: {name}: not a ROS topic name ({problem}); not played',
                  file=sys.stderr)
            continue
        other = targets.setdefault(target, (types[name], name))
        if other[0] != types[name] and other[0] and types[name]:
            raise UsageError(f'{name} ({types[name]}) and {other[1]} ({other[0]}) would both '
                             f'be published on {target}: remap one elsewhere')
        kept.append(name)
    if not kept:
        raise UsageError(f'no topic of {", ".join(args.bags)} can be played')
    return kept


def main(argv=None):
    """Entry point of ``ros2 run glider_bag replay``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    ros_args = argv[len(own):]
    try:
        args = parse_args(own)
        bags = open_bags(args.bags)
        if args.info:
            for n, (_, info) in enumerate(bags):
                if n:
                    print()
                print('\n'.join(describe(info)))
            return 0
        for _, info in bags:
            if info.message_count == 0 and info.problems:
                raise UsageError(f'{info.problems[0]} (no readable message)')
        names = sorted({name for _, info in bags for name in info.topics})
        if not names:
            raise UsageError(f'{", ".join(args.bags)}: no topic, no message (an empty bag): '
                             'nothing to play')
        chosen = select_topics(names, args.topics, args.exclude, args.clock)
        if not chosen:
            what = f"--topics {' '.join(args.topics)}" if args.topics else 'the selection'
            raise UsageError(f'no topic of {", ".join(args.bags)} matches {what} '
                             f'(topics: {", ".join(names) or "none"})')
        chosen = check_names(bags, chosen, args)
        if not any(info.topics[t].count for _, info in bags for t in chosen
                   if t in info.topics):
            # Nothing to play (with --loop: nothing to wait for, a busy loop for ever).
            raise UsageError(f'no message on {", ".join(chosen)} in {", ".join(args.bags)}: '
                             'nothing to play')
    except UsageError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:       # Ctrl-C while a large bag is scanned: nothing played
        print(f'{PROG}: interrupted before playing', file=sys.stderr)
        return 0
    for _, info in bags:
        for problem in info.problems:
            print(f'{PROG}: {problem}', file=sys.stderr, flush=True)
    return Player(args, bags, chosen, ros_args).run()


class Player:
    """The ROS side of the replay: publishers, pacing, /clock, lockstep."""

    def __init__(self, args, bags, topics, ros_args):
        self.args = args
        self.bags = bags
        self.topics = topics
        self.ros_args = ros_args
        self.published = {}
        self.clock_pub = None
        self.answers = 0            # messages heard on the lockstep topic
        self.lockstep_timeouts = 0
        self.acknowledged = set()   # lockstep context topics acknowledged once
        self.unacknowledged = 0     # ... of which not within --lockstep-timeout
        self.stop = None            # glider_ros.node_tools.StopRequest while running

    def _live(self):
        """False once SIGINT or SIGTERM arrived (or the context was shut down)."""
        import rclpy
        return rclpy.ok(context=self.node.context) and not self.stop.requested

    def run(self):
        from glider_ros.node_tools import StopRequest
        with StopRequest() as stop:
            self.stop = stop
            return self._run()

    def _run(self):
        # SIGINT and SIGTERM only set self.stop (rclpy's handler, not installed, would shut
        # the context down under a spin: an RCLError from the wait set, not a clean stop).
        import rclpy
        from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        try:
            rclpy.init(args=[PROG] + self.ros_args,
                       signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:        # e.g. a malformed --ros-args block
            message = ' '.join(str(exc).split())
            print(f'{PROG}: error: bad ROS arguments {" ".join(self.ros_args)}: {message}',
                  file=sys.stderr)
            return 2
        node = rclpy.create_node('replay')
        self.node = node
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        try:
            types = first_topics(self.bags)
            pubs = self._publishers(types)
            if not pubs:
                print(f'{PROG}: error: none of the selected topics has an installed type',
                      file=sys.stderr)
                return 2
            deadline = time.monotonic() + self.args.wait_timeout
            if self.args.lockstep and not self._lockstep_subscription(types, deadline):
                return 2
            if self.args.wait_for_subscribers or self.args.lockstep:
                self._wait_for_peers(pubs, deadline)
            start = time.monotonic()
            interrupted = False
            try:
                while self._live():
                    self._play_once(pubs)
                    if not self.args.loop:
                        break
            except (KeyboardInterrupt, ExternalShutdownException):
                interrupted = True
            except OSError as exc:      # a bag removed or unreadable since it was scanned
                print(f'{PROG}: error: {exc.filename or "a bag"}: {exc.strerror or exc} '
                      f'(after {sum(self.published.values())} messages played)',
                      file=sys.stderr)
                return 2
            interrupted = interrupted or not self._live()
            wall = time.monotonic() - start
            if not interrupted:
                interrupted = not self._await_delivery(pubs)
            total = sum(self.published.values())
            extra = (f'; {self.lockstep_timeouts} lockstep timeouts'
                     if self.lockstep_timeouts else '')
            if self.unacknowledged:
                extra += f'; {self.unacknowledged} lockstep contexts not acknowledged in time'
            if self.untranslatable:
                extra += '; not translatable: ' + ', '.join(
                    f'{t} {n}' for t, n in sorted(self.untranslatable.items()))
            print(f'{PROG}: {"interrupted after" if interrupted else "played"} {total} '
                  f'messages on {len(self.published)} topics in {wall:.2f} s (rate '
                  f'{self.args.rate:g}, {self.args.order} order{extra}): ' + ', '.join(
                      f'{t} {n}' for t, n in sorted(self.published.items())), flush=True)
            return 0
        finally:
            from glider_ros.node_tools import destroy_nodes
            self.executor.shutdown()
            destroy_nodes([node])
            rclpy.try_shutdown()

    def _await_delivery(self, pubs):
        """At the end, wait until the subscribers have acknowledged what was played, for
        :data:`DELIVERY_TIMEOUT` in all (not per topic: a subscriber that hangs cost that
        long for each of its topics) and no longer once stopped (Ctrl-C was not heard
        during that wait). False when stopped meanwhile."""
        from rclpy.duration import Duration
        deadline = time.monotonic() + DELIVERY_TIMEOUT
        pending = list(pubs.values())
        while pending and time.monotonic() < deadline:
            if not self._live():
                return False
            pending = [p for p in pending if not p.wait_for_all_acked(Duration(seconds=0.05))]
        return True

    # -- set-up -------------------------------------------------------------------------------
    @staticmethod
    def _qos(profiles, depth):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from glider_bag.qos_yaml import adapted_request

        reliability, durability = adapted_request(profiles)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=depth,
            reliability=(ReliabilityPolicy.RELIABLE if reliability == 'reliable'
                         else ReliabilityPolicy.BEST_EFFORT),
            durability=(DurabilityPolicy.TRANSIENT_LOCAL
                        if durability == 'transient_local' else DurabilityPolicy.VOLATILE))

    @staticmethod
    def _message_class(type_name):
        package, kind, name = type_name.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), name)

    def _publishers(self, types):
        pubs = {}
        for name in self.topics:
            topic = types[name]
            if topic.message_encoding != 'cdr':     # e.g. json: its bytes are not CDR
                print(f'{PROG}: {name}: messages encoded as {topic.message_encoding or "?"}, '
                      'not cdr; not played', file=sys.stderr)
                continue
            try:
                cls = self._message_class(topic.type_name)
            except (ImportError, AttributeError, ValueError):
                print(f'{PROG}: {name}: type {topic.type_name or "?"} is not installed; '
                      'not played', file=sys.stderr)
                continue
            pubs[name] = self.node.create_publisher(
                cls, remapped(name, self.args.remaps),
                self._qos(topic.qos_profiles, self.args.qos_depth))
        self._translators(pubs, types)
        if self.args.clock and pubs:
            from rosgraph_msgs.msg import Clock
            # Volatile (a late subscriber has no use for old time) but with the publishers'
            # deep history, as glider_ros.qos.CLOCK_QOS: a reliable reader that matched late
            # (discovery is not symmetric) gets every stamp repaired, not the last ten.
            self.clock_pub = self.node.create_publisher(
                Clock, '/clock', self._qos([{'reliability': 'reliable',
                                             'durability': 'volatile'}], self.args.qos_depth))
        return pubs

    def _translators(self, pubs, types):
        """A :class:`glider_bag.migrate.Translator` per played topic recorded with another
        definition of its type than the installed one (an older bag); a topic that cannot be
        translated is not played (one line each)."""
        from glider_bag.definitions import DefinitionError, message_definition
        from glider_bag.migrate import Translator, needs_translation

        self.translators, self.untranslatable = {}, {}
        for _, info in self.bags:
            for name, topic in info.topics.items():
                key = (name, topic.definition)
                if name not in pubs or key in self.translators:
                    continue
                cls = pubs[name].msg_type
                played = types[name]
                if (topic.type_name, topic.message_encoding) != (played.type_name, 'cdr'):
                    # Another bag's type (or encoding) on this topic: not the publisher's.
                    print(f'{PROG}: {name}: {topic.type_name or "?"} ({topic.message_encoding}) '
                          f'in {info.path}, published as {played.type_name}; its messages '
                          'are not played (counted)', file=sys.stderr)
                    self.translators[key] = False
                    continue
                try:
                    installed = message_definition(topic.type_name)
                except DefinitionError:
                    self.translators[key] = None    # no .msg file to compare: as recorded
                    continue
                if not needs_translation(topic.definition, installed, topic.schema_encoding):
                    self.translators[key] = None
                    continue
                try:
                    self.translators[key] = translator = Translator(topic, cls, installed)
                except Exception as exc:    # a recorded definition mcap_ros2 cannot parse
                    print(f'{PROG}: {name}: recorded with another definition of '
                          f'{topic.type_name}, which cannot be read ({exc}); not played',
                          file=sys.stderr)
                    self.translators[key] = False
                    continue
                print(f'{PROG}: {name}: recorded with another definition of '
                      f'{topic.type_name}: translated by field name ({translator.describe()})',
                      file=sys.stderr, flush=True)

    def _lockstep_subscription(self, types, deadline):
        """Subscribe to the lockstep topic: its type from the bag, else from the graph; its
        QoS adapted to its publishers' offers (waiting for one until ``deadline``), else to
        the bag's, else reliable and volatile."""
        topic = self.args.lockstep
        type_name = types[topic].type_name if topic in types else None
        infos = []
        while self._live():
            infos = [i for i in self.node.get_publishers_info_by_topic(topic)
                     if type_name is None or i.topic_type == type_name]
            if infos or time.monotonic() >= deadline:
                break
            self.executor.spin_once(timeout_sec=0.02)
        if type_name is None and infos:
            type_name = infos[0].topic_type
        elif type_name is None:     # no publisher (yet): a subscriber may tell the type
            found = dict(self.node.get_topic_names_and_types()).get(topic)
            type_name = found[0] if found else None
        try:
            cls = self._message_class(type_name or '')
        except (ImportError, AttributeError, ValueError):
            if not self._live():
                return True         # interrupted while waiting: _run says so and exits 0
            print(f'{PROG}: error: cannot tell the type of --lockstep {topic} (not in the bag, '
                  f'no publisher within {self.args.wait_timeout:g} s)', file=sys.stderr)
            return False
        # Transient-local when every publisher offers it (our nodes do): an answer published
        # before its writer matched this reader (discovery is not symmetric) still arrives,
        # rather than being waited for until the lockstep timeout (from a volatile publisher
        # it can still be lost). A request stronger than an offer would never match, so the
        # live offers come before the bag's. What a transient-local publisher sent before
        # this replay (its history) would count as answers: lockstep with a fresh node.
        from glider_bag.qos_yaml import profile_from_qos
        profiles = [profile_from_qos(i.qos_profile) for i in infos
                    if i.topic_type == type_name]
        if not profiles and topic in types:
            profiles = types[topic].qos_profiles
        qos = self._qos(profiles or [{'reliability': 'reliable', 'durability': 'volatile'}],
                        10000)
        from rclpy.event_handler import SubscriptionEventCallbacks
        events = SubscriptionEventCallbacks(incompatible_qos=self._on_incompatible)
        self.lockstep_sub = self.node.create_subscription(cls, topic, self._on_answer, qos,
                                                          raw=True, event_callbacks=events)
        inputs = self.args.lockstep_inputs
        self.lockstep_inputs = {t for t in self.topics if inputs is None or matches(t, inputs)}
        return True

    def _on_answer(self, _data):
        self.answers += 1

    def _on_incompatible(self, _info):
        """A publisher of the lockstep topic whose offer this reader cannot match (one
        that came after the QoS was chosen): one line with what it offers, the request and
        the fix (the nodes' words, :func:`glider_ros.input_qos.advice`)."""
        from glider_ros.input_qos import advice
        from glider_ros.inputs import qos_names
        topic = self.args.lockstep
        offers = [qos_names(i.qos_profile) for i in self.node.get_publishers_info_by_topic(topic)]
        line = advice(f'--lockstep {topic}', offers, qos_names(self.lockstep_sub.qos_profile),
                      None)
        print(f'{PROG}: {line}', file=sys.stderr, flush=True)

    def _wait_for_peers(self, pubs, deadline):
        """Wait for a subscriber on every played topic (--wait-for-subscribers) and for a
        publisher of the lockstep topic (--lockstep), until ``deadline`` (--wait-timeout)."""
        while self._live():
            missing = [n for n, p in pubs.items() if p.get_subscription_count() == 0] \
                if self.args.wait_for_subscribers else []
            if self.args.wait_for_subscribers and self.clock_pub is not None \
                    and self.clock_pub.get_subscription_count() == 0:
                missing.append('/clock')      # volatile: a stamp before its match is lost
            if self.args.lockstep and self.lockstep_sub.get_publisher_count() == 0:
                missing.append(f'{self.args.lockstep} (publisher)')
            if not missing:
                return
            if time.monotonic() >= deadline:
                print(f'{PROG}: no peer after {self.args.wait_timeout:g} s on '
                      f'{", ".join(remapped(n, self.args.remaps) for n in missing)}; playing '
                      'anyway', file=sys.stderr, flush=True)
                return
            self.executor.spin_once(timeout_sec=0.02)

    # -- playing ------------------------------------------------------------------------------
    def _pause_until(self, target):
        """Spin (serving the lockstep subscription) until the monotonic time ``target``;
        False when stopped meanwhile."""
        while self._live():
            delay = target - time.monotonic()
            if delay <= 0:
                return True
            self.executor.spin_once(timeout_sec=min(delay, 0.05))
        return False

    def _await_answers(self, expected):
        """Lockstep: spin until ``expected`` answers in all; on a timeout say so (thinned),
        count it and carry on from the answers heard."""
        deadline = time.monotonic() + self.args.lockstep_timeout
        while self.answers < expected:
            if not self._live():
                return False
            if time.monotonic() >= deadline:
                self.lockstep_timeouts += 1
                n = self.lockstep_timeouts
                if n <= 10 or n % 100 == 0:
                    print(f'{PROG}: lockstep: {expected - self.answers} of the answers on '
                          f'{self.args.lockstep} missing after {self.args.lockstep_timeout:g} '
                          f's (#{n}); going on', file=sys.stderr, flush=True)
                self.answers = expected
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def _play_once(self, pubs):
        rate = self.args.rate
        self._start_wall, self._first_key, self._last_clock = time.monotonic(), None, None
        self.answers = 0
        if self.args.lockstep is None:
            for key, msg in schedule(self.bags, pubs, self.args.order):
                if not self._publish(pubs, key, msg, rate):
                    return
            return
        # Lockstep: one stamp at a time; the stamp's other topics (commands, fixes: the
        # context of its inputs) first, then its inputs; then wait for the answers (to the
        # inputs played: an untranslatable one is not answered).

        def played_inputs():
            return sum(self.published.get(t, 0) for t in self.lockstep_inputs)

        base = played_inputs()
        for key, group in itertools.groupby(schedule(self.bags, pubs, 'publish'),
                                            key=lambda item: item[0]):
            group = [msg for _, msg in group]
            inputs = [m for m in group if m.topic.topic in self.lockstep_inputs]
            for msg in [m for m in group if m.topic.topic not in self.lockstep_inputs]:
                if not self._publish(pubs, key, msg, rate):
                    return
            if inputs and not self._await_acks(pubs):
                return
            for msg in inputs:
                if not self._publish(pubs, key, msg, rate):
                    return
            if inputs and not self._await_answers(played_inputs() - base):
                return

    def _await_acks(self, pubs):
        """Lockstep: before the inputs of a stamp go out, wait until the subscribers have
        acknowledged the first message of each other topic played so far. Discovery is not
        symmetric: a writer can match a reader (and --wait-for-subscribers see it) before
        that reader matches the writer; what is sent meanwhile is repaired by the reliable
        protocol only later (a heartbeat, an acknack), after the inputs of later stamps. An
        acknowledgment says the reader has matched; from then on the topic is not waited
        for (a wait a stamp would cost a heartbeat each), nor after --lockstep-timeout
        without one (said and counted). False when stopped meanwhile."""
        from rclpy.duration import Duration
        pending = [name for name in self.published
                   if name not in self.lockstep_inputs and name not in self.acknowledged]
        deadline = time.monotonic() + self.args.lockstep_timeout
        for name in pending:
            while not pubs[name].wait_for_all_acked(Duration(seconds=0.05)):
                if not self._live():
                    return False
                if time.monotonic() >= deadline:      # e.g. a subscriber that died: once
                    self.unacknowledged += 1
                    print(f'{PROG}: lockstep: {name} not acknowledged by every subscriber '
                          f'after {self.args.lockstep_timeout:g} s; going on without '
                          'waiting for it', file=sys.stderr, flush=True)
                    break
            self.acknowledged.add(name)
        return True

    def _publish(self, pubs, key, msg, rate):
        """Publish ``msg`` at its time ``key`` (and /clock before it when asked); False
        when shut down meanwhile."""
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        if self._first_key is None:
            self._first_key = key
        if not self._pause_until(self._start_wall + (key - self._first_key) / NS / rate):
            return False
        if self.clock_pub is not None and (self._last_clock is None or key > self._last_clock):
            self._last_clock = key
            self.clock_pub.publish(Clock(clock=Time(sec=key // NS, nanosec=key % NS)))
        name = msg.topic.topic
        translate = self.translators.get((name, msg.topic.definition))
        if translate is None:
            pubs[name].publish(msg.data)
        else:
            from glider_bag.migrate import MigrationError
            try:
                if translate is False:      # its definition is unreadable (said once)
                    raise MigrationError('')
                message = translate(msg.data)
                try:
                    pubs[name].publish(message)
                except Exception as exc:    # a value rclpy's serialization refuses
                    raise MigrationError(f'{type(exc).__name__}: {exc}') from None
            except MigrationError as exc:
                self.untranslatable[name] = self.untranslatable.get(name, 0) + 1
                if self.untranslatable[name] == 1 and str(exc):
                    print(f'{PROG}: {name}: a message not translatable into the installed '
                          f'type ({exc}); not played (counted)', file=sys.stderr, flush=True)
                return True
        self.published[name] = self.published.get(name, 0) + 1
        return True


if __name__ == '__main__':
    sys.exit(main())
