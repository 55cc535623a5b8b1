"""``python -m glider_bag repair BAG [--out FIXED]``: rewrite a crashed, truncated or
damaged MCAP bag into a finalized one (ROS-free).

A recorder killed with SIGKILL, or stopped by a full disk, leaves a file without its
summary, footer and end magic: readers that seek (``mcap.reader.make_reader``, rosbags'
``AnyReader``) refuse it. ``repair`` reads every readable record with the tolerant
:class:`glider_bag.reader.BagReader` (a chunk cut off at the end, or damaged, is skipped and
reported) and writes all of it again, in file order, into a new MCAP file: the same
profile, schemas, channels (with their metadata: offered QoS profiles, type hash),
message times, sequence numbers and data, chunked and zstd-compressed, finished with
statistics, chunk and message indexes, summary offsets, footer and end magic.

The output (default: ``<name>-repaired.mcap`` beside the input) must not exist yet; it is
written to a temporary name first, so a repair never leaves a half-written file. Prints
what it kept and what it could not read or left out; exits 0 when the output is written, 2 with one
line for an input that is not a readable MCAP file, an output that cannot be written or a
bad command line; on SIGINT or SIGTERM it removes the partial output and exits 128 + the
signal number with one line.
"""

import argparse
import os
import sys

from mcap.writer import CompressionType, Writer

from glider_bag import __version__
from glider_bag.reader import BagReadError, BagReader
from glider_ros.signals import SignalInterrupt, exit_status, signals_as_interrupt

PROG = 'python -m glider_bag repair'
CHUNK_SIZE = 1024 * 1024


class RepairError(ValueError):
    """A bag that cannot be repaired (not MCAP, nothing readable, output exists)."""


def default_output(path) -> str:
    """``<name>-repaired.mcap`` beside ``path``."""
    root, ext = os.path.splitext(str(path))
    return f'{root}-repaired{ext or ".mcap"}'


def repair(path, out=None) -> dict:
    """Rewrite the bag ``path`` into the finalized bag ``out``.

    Parameters
    ----------
    path : str or os.PathLike
        The bag to read (finalized or not).
    out : str or os.PathLike, optional
        The file to write; default :func:`default_output`. Must not exist.

    Returns
    -------
    dict
        ``out``, ``messages`` (written), ``topics`` ({topic: messages}), ``finished`` (the
        input was already finalized), ``problems`` (what could not be read, as text) and
        ``lost`` (messages left out: known to be in unreadable parts, or of a second type
        on a topic; ``problems`` says which).

    Raises
    ------
    RepairError
        When the input is not a readable MCAP file (or nothing of it is readable), ``out``
        exists or cannot be written (nothing is left behind then).
    """
    path = str(path)
    out = str(out) if out is not None else default_output(path)
    if os.path.abspath(out) == os.path.abspath(path):
        raise RepairError(f'the output {out} is the input: give another --out')
    if os.path.exists(out):
        raise RepairError(f'{out} exists: remove it or give another --out')
    try:
        reader = BagReader(path)
        info = reader.scan()                # the topics, before any message is written
    except BagReadError as exc:
        raise RepairError(str(exc)) from None
    if not info.topics and info.problems:
        raise RepairError(f'{info.problems[0]} (no readable channel or message: nothing to '
                          'repair)')
    tmp = f'{out}.part-{os.getpid()}'
    topics = {}
    try:
        stream = open(tmp, 'xb')
    except OSError as exc:
        raise RepairError(f'cannot write {out}: {exc.strerror}') from None
    try:
        with stream:
            writer = Writer(stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
            writer.start(profile=info.profile or 'ros2',
                         library=f'{info.library or "unknown"}; repaired by glider_bag '
                                 f'{__version__}')
            schema_ids, channel_ids = {}, {}
            for name, topic in info.topics.items():
                key = (topic.type_name, topic.schema_encoding, topic.definition)
                if key == ('', '', ''):         # a channel without a schema (id 0) stays so
                    schema_ids[key] = 0
                elif key not in schema_ids:
                    schema_ids[key] = writer.register_schema(
                        name=topic.type_name, encoding=topic.schema_encoding,
                        data=topic.definition.encode('utf-8'))
                channel_ids[name] = writer.register_channel(
                    topic=name, message_encoding=topic.message_encoding,
                    schema_id=schema_ids[key], metadata=dict(topic.metadata))
                topics[name] = 0
            for msg in reader.messages():
                writer.add_message(channel_id=channel_ids[msg.topic.topic],
                                   log_time=msg.log_time, data=msg.data,
                                   publish_time=msg.publish_time, sequence=msg.sequence)
                topics[msg.topic.topic] += 1
            writer.finish()
        os.replace(tmp, out)
    except OSError as exc:      # a full disk, an I/O error: nothing is left behind
        raise RepairError(f'cannot write {out}: {exc.strerror or exc}') from None
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    problems = [str(p) for p in info.problems]
    return {'out': out, 'messages': sum(topics.values()), 'topics': topics,
            'finished': info.finished, 'problems': problems, 'lost': info.lost_messages}


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise RepairError(message)


def main(argv=None) -> int:
    """``python -m glider_bag repair BAG [--out FIXED]``; returns the exit status."""
    parser = _Parser(prog=PROG, description=' '.join(__doc__.split('\n\n')[0].split()))
    parser.add_argument('bag', help='the MCAP bag to repair')
    parser.add_argument('--out', metavar='FIXED',
                        help='the finalized bag to write (default: <name>-repaired.mcap)')
    with signals_as_interrupt():            # a second signal cannot cut the cleanup short
        try:
            args = parser.parse_args(sys.argv[1:] if argv is None else argv)
            result = repair(args.bag, args.out)
        except RepairError as exc:
            print(f'{PROG}: error: {exc}', file=sys.stderr)
            return 2
        except SignalInterrupt as exc:
            print(f'{PROG}: interrupted ({exc.name}); nothing written', file=sys.stderr)
            return exit_status(exc)
    for problem in result['problems']:
        print(f'{PROG}: {problem}', file=sys.stderr)
    state = 'was finalized already' if result['finished'] else 'was not finalized'
    lost = f'; {result["lost"]} messages left out' if result['lost'] else ''
    print(f'repaired {args.bag} ({state}) into {result["out"]}: {result["messages"]} '
          f'messages on {len(result["topics"])} topics{lost}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
