"""Tolerant sequential reader of MCAP bags (ROS-free).

It reads records in file order and keeps going past damage where it can: a chunk whose
data fails to decompress or to match its CRC is skipped (its messages counted as lost) and
reading resumes at the next record; a file that ends early (a recorder killed with
SIGKILL, a copy cut short) is read up to its last complete record. Every such problem is
recorded as a :class:`Problem` naming the byte offset and what was skipped, so a caller can
say exactly what was unreadable. When the file is complete, its summary (schemas and
channels repeated after the data) is read first, so that messages in an intact chunk stay
decodable even if the chunk holding their channel definition is damaged.
"""

import io
import os
import struct
import zlib
from dataclasses import dataclass, field

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Channel, Chunk, ChunkIndex, Footer, Header, Message, MessageIndex, Schema, Statistics)

from glider_bag.qos_yaml import QosFormatError, load_profiles

MAGIC = b'\x89MCAP0\r\n'
_RECORD_HEADER = struct.Struct('<BQ')
#: Larger records are taken for corruption (a chunk is a few MiB at most).
MAX_RECORD = 1 << 31


class BagReadError(Exception):
    """A file that is not a readable MCAP bag at all (missing, not MCAP, unreadable)."""


@dataclass
class Problem:
    """Damage found while reading: ``offset`` [bytes] of the record concerned."""

    offset: int
    text: str
    lost_messages: int = 0

    def __str__(self):
        return self.text


@dataclass
class TopicInfo:
    """A channel of the bag."""

    channel_id: int
    topic: str
    type_name: str
    message_encoding: str
    schema_encoding: str
    definition: str
    qos_profiles: list
    type_hash: str
    metadata: dict
    count: int = 0


@dataclass
class BagMessage:
    """One message as stored: its channel, times [ns] and serialized data."""

    topic: TopicInfo
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


@dataclass
class BagInfo:
    """What a full read found."""

    path: str
    size: int
    profile: str = ''
    library: str = ''
    topics: dict = field(default_factory=dict)        # topic name -> TopicInfo
    message_count: int = 0
    start_time: int = None
    end_time: int = None
    finished: bool = False                            # summary, footer and end magic found
    statistics: Statistics = None
    problems: list = field(default_factory=list)
    readable_bytes: int = 0

    @property
    def duration(self):
        if self.start_time is None:
            return 0
        return self.end_time - self.start_time

    @property
    def lost_messages(self):
        return sum(p.lost_messages for p in self.problems)


class BagReader:
    """Reads one MCAP file; see the module docstring.

    Raises
    ------
    BagReadError
        When the file cannot be opened or does not start with the MCAP magic.
    """

    def __init__(self, path):
        self.path = str(path)
        try:
            with open(self.path, 'rb') as stream:
                magic = stream.read(len(MAGIC))
            self.size = os.path.getsize(self.path)
        except OSError as exc:
            raise BagReadError(f'{self.path}: {exc.strerror}') from None
        if magic != MAGIC:
            what = 'empty' if not magic else 'not an MCAP file (no MCAP magic at its start)'
            raise BagReadError(f'{self.path}: {what}')

    # -- public API ---------------------------------------------------------------------------
    def scan(self):
        """Read the whole file; a :class:`BagInfo` with topics, counts and problems."""
        info = BagInfo(self.path, self.size)
        for _ in self._iterate(info, want_data=False):
            pass
        return info

    def messages(self, topics=None, info=None):
        """Messages in file order, as :class:`BagMessage`; ``topics``: names to keep (None:
        all). Problems met on the way go to ``info.problems`` when an ``info`` is given."""
        info = info if info is not None else BagInfo(self.path, self.size)
        wanted = None if topics is None else set(topics)
        for msg in self._iterate(info, want_data=True):
            if wanted is None or msg.topic.topic in wanted:
                yield msg

    # -- implementation -----------------------------------------------------------------------
    def _iterate(self, info, want_data):
        self._damaged = None
        schemas, channels = {}, {}
        unknown = {}
        # Channels on a topic that another channel of another type (or definition, or
        # message encoding) holds already: {channel id: what}, {channel id: messages}.
        conflicts, conflicting = {}, {}
        summary, chunk_indexes = self._read_summary(info)
        for record in summary:
            self._take_definition(record, schemas, channels, info, conflicts)
        chunk_starts = sorted(i.chunk_start_offset for i in chunk_indexes)
        with open(self.path, 'rb') as stream:
            stream.seek(len(MAGIC))
            offset = len(MAGIC)
            info.readable_bytes = offset
            while True:
                head = stream.read(_RECORD_HEADER.size)
                if not head:
                    info.problems.append(Problem(offset, self._cut_text(
                        offset, 'the file ends without a footer: it was not finalized '
                        '(recorder killed?); every complete record before it was read')))
                    break
                if len(head) < _RECORD_HEADER.size:
                    info.problems.append(Problem(offset, self._cut_text(
                        offset, 'a record header is cut off')))
                    break
                opcode, length = _RECORD_HEADER.unpack(head)
                end = offset + _RECORD_HEADER.size + length
                valid = opcode != 0 and (opcode <= 0x0F or opcode >= 0x80)
                if not valid or length > MAX_RECORD or end > self.size:
                    what = (f'a record of {length} bytes (opcode 0x{opcode:02x}) that does not '
                            f'fit in the file' if valid else
                            f'a record header with the invalid opcode 0x{opcode:02x}')
                    resume = next((c for c in chunk_starts if c > offset), None)
                    if resume is None:
                        info.problems.append(Problem(offset, self._cut_text(offset, what)))
                        break
                    # A finished bag's chunk index tells where the next chunk starts.
                    lost = self._lost_between(chunk_indexes, offset, resume)
                    info.problems.append(Problem(
                        offset, f'{self.path} is damaged at byte {offset}: {what}; resumed at '
                                f'the chunk at byte {resume} ({resume - offset} bytes'
                                + (f', {lost} messages' if lost else '') + ' skipped)', lost))
                    stream.seek(resume)
                    offset = resume
                    continue
                body = stream.read(length)
                try:
                    records = self._parse(opcode, body, offset, info)
                except Exception as exc:     # a damaged record body: skip it
                    records = []
                    info.problems.append(Problem(
                        offset, f'record at byte {offset} (opcode 0x{opcode:02x}, {length} '
                                f'bytes) is unreadable ({exc}); skipped'))
                for record in records:
                    if isinstance(record, (Schema, Channel)):
                        self._take_definition(record, schemas, channels, info, conflicts)
                    elif isinstance(record, Message):
                        topic = channels.get(record.channel_id)
                        if topic is None:
                            skipped = conflicting if record.channel_id in conflicts else unknown
                            skipped[record.channel_id] = skipped.get(record.channel_id, 0) + 1
                            continue
                        self._count(topic, record, info)
                        if want_data:
                            yield BagMessage(topic, record.log_time, record.publish_time,
                                             record.sequence, record.data)
                    elif isinstance(record, Header):
                        info.profile, info.library = record.profile, record.library
                    elif isinstance(record, Statistics):
                        info.statistics = record
                    elif isinstance(record, Footer):
                        tail = stream.read(len(MAGIC))
                        info.finished = tail == MAGIC
                        if not info.finished:
                            info.problems.append(Problem(end, f'no MCAP magic after the '
                                                              f'footer at byte {end}'))
                offset = end
                info.readable_bytes = offset
                if isinstance(records[-1] if records else None, Footer):
                    break
        self._close_damaged()
        for channel_id, n in sorted(unknown.items()):
            info.problems.append(Problem(0, f'{n} messages on channel {channel_id}, whose '
                                            'definition was in a damaged part, skipped', n))
        for channel_id, n in sorted(conflicting.items()):
            info.problems.append(Problem(0, f'{n} messages of {conflicts[channel_id]}: '
                                            'skipped (one type per topic)', n))

    def _cut_text(self, offset, what):
        return (f'{self.path} is truncated or damaged at byte {offset} of {self.size}: '
                f'{what}; {self.size - offset} bytes skipped')

    @staticmethod
    def _count(topic, record, info):
        topic.count += 1
        info.message_count += 1
        t = record.log_time
        info.start_time = t if info.start_time is None else min(info.start_time, t)
        info.end_time = t if info.end_time is None else max(info.end_time, t)

    def _parse(self, opcode, body, offset, info):
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.MESSAGE_INDEX:
            # The indexes after a damaged chunk tell how many messages it held.
            if self._damaged is not None:
                self._damaged.lost_messages += len(MessageIndex.read(stream).records)
            return []
        self._close_damaged()
        if opcode == Opcode.CHUNK:
            return self._chunk_records(Chunk.read(stream), offset, info)
        if opcode == Opcode.MESSAGE:
            return [Message.read(stream, len(body))]
        reader = {Opcode.HEADER: Header.read, Opcode.SCHEMA: Schema.read,
                  Opcode.CHANNEL: Channel.read, Opcode.FOOTER: Footer.read,
                  Opcode.STATISTICS: Statistics.read}.get(opcode)
        return [reader(stream)] if reader else []

    def _close_damaged(self):
        if self._damaged is not None:
            if self._damaged.lost_messages:
                self._damaged.text += f' ({self._damaged.lost_messages} messages)'
            self._damaged = None

    def _chunk_records(self, chunk, offset, info):
        try:
            if chunk.compression == 'zstd':
                import zstandard
                data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
            elif chunk.compression == 'lz4':
                import lz4.frame
                data = lz4.frame.decompress(chunk.data)
            elif chunk.compression == '':
                data = chunk.data
            else:
                raise ValueError(f"unknown compression '{chunk.compression}'")
            if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
                raise ValueError('CRC mismatch')
            if len(data) != chunk.uncompressed_size:
                raise ValueError('wrong uncompressed size')
        except Exception as exc:
            problem = Problem(
                offset, f'chunk at byte {offset} (log time {chunk.message_start_time} to '
                        f'{chunk.message_end_time} ns) is damaged ({exc}): its messages are '
                        'skipped')
            info.problems.append(problem)
            self._damaged = problem
            return []
        records, position = [], 0
        while position < len(data):
            if position + _RECORD_HEADER.size > len(data):
                raise ValueError('a record inside the chunk is cut off')
            opcode, length = _RECORD_HEADER.unpack_from(data, position)
            start = position + _RECORD_HEADER.size
            if start + length > len(data):
                raise ValueError('a record inside the chunk overruns it')
            body = data[start:start + length]
            stream = ReadDataStream(io.BytesIO(body))
            if opcode == Opcode.MESSAGE:
                records.append(Message.read(stream, length))
            elif opcode == Opcode.SCHEMA:
                records.append(Schema.read(stream))
            elif opcode == Opcode.CHANNEL:
                records.append(Channel.read(stream))
            position = start + length
        return records

    def _lost_between(self, chunk_indexes, start, end):
        """Messages of the chunks that start in [start, end), from their message indexes."""
        lost = 0
        with open(self.path, 'rb') as stream:
            for index in chunk_indexes:
                if not start <= index.chunk_start_offset < end:
                    continue
                for position in index.message_index_offsets.values():
                    try:
                        stream.seek(position)
                        opcode, length = _RECORD_HEADER.unpack(stream.read(9))
                        if opcode != Opcode.MESSAGE_INDEX or length > MAX_RECORD:
                            continue
                        body = ReadDataStream(io.BytesIO(stream.read(length)))
                        lost += len(MessageIndex.read(body).records)
                    except (struct.error, ValueError, OSError):
                        continue
        return lost

    def _read_summary(self, info):
        """``(schemas and channels, chunk indexes)`` of the summary section (empty when
        the file has none)."""
        none = ([], [])
        if self.size < 2 * len(MAGIC) + _RECORD_HEADER.size + 20:
            return none
        try:
            with open(self.path, 'rb') as stream:
                stream.seek(self.size - len(MAGIC) - _RECORD_HEADER.size - 20)
                tail = stream.read()
                if tail[-len(MAGIC):] != MAGIC:
                    return none
                opcode, length = _RECORD_HEADER.unpack_from(tail, 0)
                if opcode != Opcode.FOOTER or length != 20:
                    return none
                footer = Footer.read(ReadDataStream(io.BytesIO(tail[_RECORD_HEADER.size:])))
                if not footer.summary_start or footer.summary_start >= self.size:
                    return none
                stream.seek(footer.summary_start)
                data = stream.read(self.size - footer.summary_start)
        except (OSError, struct.error, ValueError):
            return none
        records, indexes, position = [], [], 0
        while position + _RECORD_HEADER.size <= len(data):
            opcode, length = _RECORD_HEADER.unpack_from(data, position)
            start = position + _RECORD_HEADER.size
            if opcode == Opcode.FOOTER or start + length > len(data):
                break
            stream = ReadDataStream(io.BytesIO(data[start:start + length]))
            try:
                if opcode == Opcode.SCHEMA:
                    records.append(Schema.read(stream))
                elif opcode == Opcode.CHANNEL:
                    records.append(Channel.read(stream))
                elif opcode == Opcode.CHUNK_INDEX:
                    indexes.append(ChunkIndex.read(stream))
            except Exception:
                pass
            position = start + length
        return records, indexes

    @staticmethod
    def _take_definition(record, schemas, channels, info, conflicts):
        if isinstance(record, Schema):
            schemas.setdefault(record.id, record)
            return
        if record.id in channels:
            return
        schema = schemas.get(record.schema_id)
        known = info.topics.get(record.topic)
        if known is not None and (
                known.type_name, known.schema_encoding, known.definition,
                known.message_encoding) != (
                schema.name if schema else '', schema.encoding if schema else '',
                schema.data.decode('utf-8', 'replace') if schema else '',
                record.message_encoding):
            # Its messages are not the topic's type: played or repaired as that type they
            # would be garbage. Skipped and counted instead.
            name = schema.name if schema else ''
            what = ('another definition of' if (name, record.message_encoding) == (
                known.type_name, known.message_encoding) else 'another type than')
            conflicts[record.id] = (
                f'channel {record.id} on {record.topic} ({name or "?"}, '
                f'{record.message_encoding}), {what} its channel {known.channel_id} '
                f'({known.type_name or "?"}, {known.message_encoding})')
            return
        metadata = dict(record.metadata)
        try:
            qos = load_profiles(metadata.get('offered_qos_profiles', ''))
        except QosFormatError as exc:
            qos = []
            info.problems.append(Problem(0, f'channel {record.topic}: {exc}'))
        topic = known
        if topic is None:
            topic = TopicInfo(
                channel_id=record.id, topic=record.topic,
                type_name=schema.name if schema else '',
                message_encoding=record.message_encoding,
                schema_encoding=schema.encoding if schema else '',
                definition=schema.data.decode('utf-8', 'replace') if schema else '',
                qos_profiles=qos, type_hash=metadata.get('topic_type_hash', ''),
                metadata=metadata)
            info.topics[record.topic] = topic
        channels[record.id] = topic


def decoder_for(topic):
    """``decode(data) -> object`` for the CDR messages of ``topic`` (a :class:`TopicInfo`),
    built by mcap_ros2 from the ros2msg schema stored in the bag (no ROS types needed)."""
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=topic.channel_id, name=topic.type_name, encoding=topic.schema_encoding,
                    data=topic.definition.encode('utf-8'))
    decode = DecoderFactory().decoder_for(topic.message_encoding, schema)
    if decode is None:
        raise BagReadError(f'{topic.topic}: cannot decode {topic.message_encoding} messages '
                           f'with a {topic.schema_encoding or "missing"} schema')
    return decode
