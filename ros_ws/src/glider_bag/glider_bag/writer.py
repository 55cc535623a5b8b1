"""MCAP bag writer for serialized ROS 2 messages, as rosbag2 writes them (ROS-free).

Like ``mcap.writer.Writer`` (which does the encoding) a :class:`BagWriter` is a context
manager with an idempotent :meth:`BagWriter.finish`, and takes times in integer
nanoseconds. Each file has the ``ros2`` profile; a schema per type, named ``pkg/msg/Type``,
of encoding ``ros2msg`` with the full definition (:mod:`glider_bag.definitions`); a channel
per topic with message encoding ``cdr`` and the ``offered_qos_profiles`` (and
``topic_type_hash``) metadata; chunked and compressed (zstd by default). ``finish()`` writes
the summary (statistics, chunk and message indexes).

Crash safety: completed chunks go straight to the file (no user-space buffering), so after
a SIGKILL every chunk written so far is readable; :meth:`BagWriter.flush` closes the chunk
in progress early (the recorder does so every ``flush_period``) to bound what a crash
loses. Files are created exclusively unless ``overwrite`` is set.

Losses are counted, never hidden: :attr:`BagWriter.counts` are the messages that reached
the file (a message counts once the chunk that holds it is written), :attr:`BagWriter.lost`
those that never will. A write that fails (``ENOSPC``, ``EIO``) is cut back to the last
whole record, so the file stays a readable prefix (``python -m glider_bag repair``
finalizes it), and the writer stops (:attr:`BagWriter.stopped` says why): the messages of
the failed chunk and every later one count as lost. With ``min_free_space`` the writer
stops before the disk is full: when the free space falls below it, the file is finalized
(its summary needs a little room) and later messages count as lost.
"""

import os
import time
from collections import Counter

from mcap import __version__ as MCAP_VERSION
from mcap.writer import CompressionType, Writer

from glider_bag import __version__
from glider_bag.definitions import cdr_header_stamp, has_header, message_definition
from glider_bag.qos_yaml import dump_profiles, profile_from_qos

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
LIBRARY = f'glider_bag {__version__}; mcap-python {MCAP_VERSION}'
COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
               'none': CompressionType.NONE}
DEFAULT_CHUNK_SIZE = 1024 * 1024


#: Bytes of messages between two free-space checks (when ``min_free_space`` is set).
FREE_SPACE_CHECK = 64 * 1024


class BagError(Exception):
    """A bag that cannot be written (bad settings, unknown topic, file problems)."""


def _free_bytes(directory):
    """Free bytes for an unprivileged writer in ``directory``'s file system."""
    stat = os.statvfs(directory)
    return stat.f_bavail * stat.f_frsize


def timestamped_name(prefix='glider', when=None):
    """``<prefix>_<YYYYmmdd-HHMMSS>.mcap`` for the local time ``when`` (default now)."""
    stamp = time.strftime('%Y%m%d-%H%M%S', time.localtime(when))
    return f'{prefix}_{stamp}.mcap'


def split_name(path, index):
    """Name of part ``index`` of a split bag: ``name_<index>.mcap`` (rosbag2's numbering)."""
    root, ext = os.path.splitext(path)
    return f'{root}_{index}{ext or ".mcap"}'


def taken(path, split=False):
    """Whether ``path`` exists (with ``split``: any part ``name_<n>.mcap`` of it, as a later
    part left by an earlier recording would stop this one when it is reached)."""
    if not split:
        return os.path.exists(path)
    root, ext = os.path.splitext(path)
    prefix, suffix = os.path.basename(root) + '_', ext or '.mcap'
    try:
        names = os.listdir(os.path.dirname(path) or '.')
    except OSError:
        return os.path.exists(split_name(path, 0))
    return any(n.startswith(prefix) and n.endswith(suffix)
               and n[len(prefix):len(n) - len(suffix)].isdigit() for n in names)


def free_path(path, split=False):
    """``path``, or ``name-2.mcap``, ``name-3.mcap``, ... whichever is not :func:`taken`."""
    root, ext = os.path.splitext(path)
    candidate, n = path, 1
    while taken(candidate, split):
        n += 1
        candidate = f'{root}-{n}{ext}'
    return candidate


class _FileSink:
    """Unbuffered file for mcap's Writer: every record it writes reaches the kernel at once
    (mcap wraps raw files in a BufferedWriter, so this is deliberately not a RawIOBase)."""

    def __init__(self, path, overwrite):
        flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL)
        self.fd = os.open(path, flags | getattr(os, 'O_CLOEXEC', 0), 0o644)
        self.position = 0

    def write(self, data):
        """Write all of ``data`` or nothing: on an error the file is cut back to where this
        write began (a partial record would make the rest unreadable), then it raises."""
        start = self.position
        view = memoryview(data)
        try:
            while view:
                n = os.write(self.fd, view)
                view = view[n:]
                self.position += n
        except OSError:
            self.position = start
            try:
                os.ftruncate(self.fd, start)
            except OSError:
                pass
            raise
        return len(data)

    def tell(self):
        return self.position

    def flush(self):
        pass

    def close(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


class _Topic:
    __slots__ = ('name', 'type_name', 'definition', 'metadata', 'header', 'written',
                 'pending', 'added')

    def __init__(self, name, type_name, definition, metadata, header):
        self.name = name
        self.type_name = type_name
        self.definition = definition
        self.metadata = metadata
        self.header = header
        self.written = 0            # in the file
        self.pending = 0            # in the chunk in progress
        self.added = 0              # given to the mcap writer (the message sequence number)


class BagWriter:
    """Writes CDR-serialized ROS 2 messages into one MCAP file, or a numbered series of them
    when a split limit is set.

    Parameters
    ----------
    path : str
        File to write. With a split limit the parts are ``name_0.mcap``, ``name_1.mcap``...
    overwrite : bool
        Replace existing files; otherwise an existing file raises ``FileExistsError``.
    compression : str
        ``zstd`` (default), ``lz4`` or ``none``.
    chunk_size : int
        Uncompressed chunk size [bytes] at which a chunk is closed and written.
    split_size : int
        Start a new file once the current one exceeds this many bytes (0: never).
    split_duration : int
        Start a new file once its messages span this long [ns] of log time (0: never).
    definition_source : callable
        ``definition_source(type_name) -> str``, the full schema text of a type (default:
        :func:`glider_bag.definitions.message_definition` from the installed .msg files).
    min_free_space : int
        Stop writing, with the file finalized, when the file system has fewer free bytes
        than this (0: write until a write fails).
    free_space : callable
        ``free_space(path) -> int``, the free bytes where ``path`` is (default: statvfs).
    """

    def __init__(self, path, *, overwrite=False, compression='zstd',
                 chunk_size=DEFAULT_CHUNK_SIZE, split_size=0, split_duration=0,
                 definition_source=message_definition, min_free_space=0,
                 free_space=None):
        if compression not in COMPRESSION:
            raise BagError(f"unknown compression '{compression}' (zstd, lz4 or none)")
        if not (isinstance(chunk_size, int) and chunk_size > 0):
            raise BagError(f'chunk_size must be a positive number of bytes (got {chunk_size})')
        if split_size < 0 or split_duration < 0:
            raise BagError('split limits must be >= 0')
        if min_free_space < 0:
            raise BagError('min_free_space must be >= 0')
        self.min_free_space = int(min_free_space)
        self._free_space = free_space or _free_bytes
        self._unchecked = 0             # bytes added since the last free-space check
        self.lost = Counter()
        self.stopped = None
        self._broken = False
        self.base_path = str(path)
        self.overwrite = overwrite
        self.compression = compression
        self.chunk_size = chunk_size
        self.split_size = int(split_size)
        self.split_duration = int(split_duration)
        self._definition_source = definition_source
        self._definitions = {}
        self._topics = {}
        self.paths = []
        self.message_count = 0
        self._writer = None
        self._sink = None
        self._schema_ids = {}
        self._channel_ids = {}
        self._file_start = None
        self._pending = 0
        self._finished = False
        self._open_next()

    # -- files --------------------------------------------------------------------------------
    @property
    def split(self):
        return bool(self.split_size or self.split_duration)

    @property
    def path(self):
        """The file being written (the last one after :meth:`finish`)."""
        return self.paths[-1]

    def _open_next(self):
        path = split_name(self.base_path, len(self.paths)) if self.split else self.base_path
        directory = os.path.dirname(path)
        if directory:
            os.makedirs(directory, exist_ok=True)
        sink = _FileSink(path, self.overwrite)     # FileExistsError when it exists
        self._sink = sink
        self._writer = Writer(sink, chunk_size=self.chunk_size,
                              compression=COMPRESSION[self.compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self.paths.append(path)
        self._schema_ids = {}
        self._channel_ids = {}
        self._file_start = None
        self._pending = 0
        for topic in self._topics.values():
            self._register(topic)

    def _close_current(self):
        if self._writer is not None:
            try:
                if not self._broken:
                    position = self._sink.tell()
                    try:
                        self._writer.flush()        # the chunk in progress
                    except OSError as exc:
                        self._write_failed(position, exc)
                        return
                    self._confirm()
                    try:
                        self._writer.finish()       # the summary: no message depends on it
                    except OSError as exc:
                        self._broken = True
                        self.stopped = f'write error finishing {self.path}: {exc}'
            finally:
                self._sink.close()
                self._writer = None

    def _confirm(self):
        """The chunk in progress reached the file."""
        for topic in self._topics.values():
            topic.written += topic.pending
            topic.pending = 0

    def _write_failed(self, position, exc):
        """A chunk write raised ``exc``. The chunk record is written in one piece before its
        message indexes: if the file grew past ``position`` the chunk is in it (only an
        index is missing) and its messages count as written; if not, they are lost."""
        if self._sink.tell() != position:
            self._confirm()
        self._fail(f'write error in {self.path}: {exc}')

    def _fail(self, reason):
        """A write failed: the chunk in progress is lost, and nothing more is written."""
        for topic in self._topics.values():
            if topic.pending:
                self.lost[topic.name] += topic.pending
                topic.pending = 0
        self._broken = True
        self.stopped = reason

    @property
    def finalized(self) -> bool:
        """False when a failed write left the file without its summary (repair it)."""
        return not self._broken

    def _register(self, topic):
        schema_id = self._schema_ids.get(topic.type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name=topic.type_name, encoding=SCHEMA_ENCODING,
                data=topic.definition.encode('utf-8'))
            self._schema_ids[topic.type_name] = schema_id
        self._channel_ids[topic.name] = self._writer.register_channel(
            topic=topic.name, message_encoding=MESSAGE_ENCODING, schema_id=schema_id,
            metadata=topic.metadata)

    # -- topics and messages ------------------------------------------------------------------
    def add_topic(self, topic, type_name, qos_profiles=(), type_hash=''):
        """Register ``topic`` of type ``type_name`` (``pkg/msg/Type``) with the QoS profiles
        its publishers offered (dicts or rclpy QoSProfiles, see :mod:`glider_bag.qos_yaml`).
        Registering a topic again with the same type does nothing.

        Raises
        ------
        BagError
            When the topic exists with another type, or the type's definition is not found.
        """
        self._check_open()
        known = self._topics.get(topic)
        if known is not None:
            if known.type_name != type_name:
                raise BagError(f'topic {topic} is already recorded as {known.type_name}, '
                               f'not {type_name}')
            return
        if type_name not in self._definitions:
            try:
                self._definitions[type_name] = self._definition_source(type_name)
            except LookupError as exc:
                raise BagError(str(exc)) from None
        profiles = [p if isinstance(p, dict) else profile_from_qos(p) for p in qos_profiles]
        metadata = {'offered_qos_profiles': dump_profiles(profiles),
                    'topic_type_hash': type_hash or ''}
        definition = self._definitions[type_name]
        entry = _Topic(topic, type_name, definition, metadata, has_header(definition))
        self._topics[topic] = entry
        self._register(entry)

    @property
    def topics(self):
        """``{topic: type_name}`` of the registered topics."""
        return {name: t.type_name for name, t in self._topics.items()}

    @property
    def counts(self):
        """``{topic: messages in the file}`` (a message counts once its chunk is written)."""
        return {name: t.written for name, t in self._topics.items()}

    def publish_time(self, topic, data, log_time):
        """The publish time the bag gets for ``data``: its header stamp when the type starts
        with a std_msgs/Header, else ``log_time``."""
        entry = self._topics.get(topic)
        if entry is not None and entry.header:
            stamp = cdr_header_stamp(data)
            if stamp is not None:
                return stamp
        return log_time

    def write(self, topic, data, log_time, publish_time=None):
        """Append one serialized message.

        Parameters
        ----------
        topic : str
            A registered topic.
        data : bytes
            The CDR serialization, as received.
        log_time : int
            Receive time [ns].
        publish_time : int, optional
            Publish time [ns]; default :meth:`publish_time` (the header stamp if any).

        Returns
        -------
        bool
            False when the message will not be in the bag (the writer has stopped, or this
            write failed): it is counted in :attr:`lost`.
        """
        self._check_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise BagError(f'topic {topic} is not registered (add_topic first)')
        if self.stopped is None and self.min_free_space:
            self._unchecked += len(data)
            if self._unchecked >= FREE_SPACE_CHECK:
                self._check_free_space()
        if self.stopped is not None:
            self.lost[topic] += 1
            return False
        log_time = int(log_time)
        if publish_time is None:
            publish_time = self.publish_time(topic, data, log_time)
        if self._file_start is not None and self._should_split(log_time):
            self._close_current()
            if self.stopped is None:
                try:
                    self._open_next()
                except OSError as exc:      # e.g. the part exists: the parts so far are whole
                    self.stopped = f'cannot start the next part of {self.base_path}: {exc}'
            if self.stopped is not None:
                self.lost[topic] += 1
                return False
        if self._file_start is None:
            self._file_start = log_time
        entry.added += 1
        entry.pending += 1
        position = self._sink.tell()
        try:
            self._writer.add_message(channel_id=self._channel_ids[topic], log_time=log_time,
                                     data=bytes(data), publish_time=int(publish_time),
                                     sequence=entry.added)
        except OSError as exc:
            self._write_failed(position, exc)
            return False
        if self._sink.tell() != position:
            self._confirm()             # a chunk, with this message in it, was written
        self.message_count += 1
        self._pending += 1
        return True

    def _check_free_space(self):
        self._unchecked = 0
        try:
            free = self._free_space(os.path.dirname(os.path.abspath(self.path)))
        except OSError:
            return
        if free < self.min_free_space:
            reason = (f'free space {free} bytes below min_free_space '
                      f'{self.min_free_space} bytes')
            self._close_current()       # finalized while there is still room
            if self.stopped is None:
                self.stopped = reason

    def _should_split(self, log_time):
        if self.split_duration and log_time - self._file_start >= self.split_duration:
            return True
        return bool(self.split_size) and self._sink.tell() >= self.split_size

    @property
    def pending(self):
        """Messages added since the last :meth:`flush` (not necessarily on disk yet)."""
        return self._pending

    def flush(self):
        """Write the chunk in progress to the file now (it stays readable after a crash)."""
        if self.stopped is None and self.min_free_space:
            self._check_free_space()
        if self._writer is not None and self._pending and not self._broken:
            position = self._sink.tell()
            try:
                self._writer.flush()
            except OSError as exc:
                self._write_failed(position, exc)
                return
            self._confirm()
            self._pending = 0

    def bytes_written(self):
        """Bytes in the current file so far."""
        return self._sink.tell() if self._sink is not None else 0

    def finish(self):
        """Write the summary and close the file; idempotent. Returns the files written."""
        if not self._finished:
            self._finished = True
            self._close_current()
        return list(self.paths)

    def _check_open(self):
        if self._finished:
            raise BagError('the bag is finished')

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.finish()
        return False
