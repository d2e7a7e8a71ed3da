"""
Reading recordings: a bare ``.mcap``, a rosbag2 directory (metadata.yaml + mcap), a folder of mcap.

An intact file is read through its index with mcap's ``SeekingReader.iter_messages(log_time_order
=True)``; split files are merged in log-time order with ``heapq.merge``. A damaged chunk in a file
whose chunk index is intact (framing that disagrees with its index entry, a failed CRC, bad
compression) costs that chunk only: the other chunks are read one by one through the index. A
file whose summary or index is unusable (truncated, writer killed, every chunk offset wrong) is
recovered by a sequential scan that streams the file (one chunk in memory at a time), skips
chunks that fail their CRC and, after damaged framing, resynchronises at the next chunk that
parses and passes its CRC. The scan is our own: mcap's readers stop at the first bad record and
cannot resume after it. Nothing is raised for damaged content; a ``ReadReport`` says what was
wrong, naming the file (and the byte offset of a lost chunk).
"""

from dataclasses import dataclass, field
import heapq
import io
import os
from pathlib import Path
import re
import struct
from typing import Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple, Union

from mcap.data_stream import ReadDataStream
from mcap.reader import _chunks_matching_topics, SeekingReader
from mcap.records import Channel, Chunk, Footer, Header, Message, Schema
from mcap.stream_reader import breakup_chunk, get_chunk_data_stream, StreamReader
import yaml

from .writer import PROFILE, STORAGE_IDENTIFIER

_YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
"""libyaml's safe loader where PyYAML has it (much faster on a long metadata.yaml)."""
_CHUNK_OPCODE = 0x06
_MESSAGE_OPCODE, _SCHEMA_OPCODE, _CHANNEL_OPCODE = 0x05, 0x03, 0x04
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
"""A message record's opcode, length, channel id, sequence, log and publish time."""
_RECORD_HEAD = struct.Struct('<BQ')
_CHUNK_FIXED_BYTES = 8 + 8 + 8 + 4 + 4 + 8
"""A chunk record's fixed fields: start, end time, uncompressed size, CRC, two length prefixes."""
_COMPRESSIONS = (b'', b'zstd', b'lz4')
_RESYNC_BLOCK_BYTES = 1 << 20
_LOOSE_SEGMENT_BYTES = 4 << 20
"""A run of messages outside chunks is re-read from disk in pieces of about this size."""
SHOWN_REPEATS = 3
"""Problems of one kind shown in full before the rest are counted in one line."""


class RawMessage(NamedTuple):
    """One message as stored: topic (after remapping), ``pkg/msg/Type``, log time (ns), CDR."""

    topic: str
    type_name: str
    log_time_ns: int
    data: bytes
    publish_time_ns: int = 0
    sequence: int = 0
    schema: Optional[Schema] = None   # the recorded mcap Schema (definition text), if any
    encoding: str = 'cdr'             # the channel's message encoding


@dataclass
class ReadReport:
    """
    What reading a log found: counts and every problem, in words, each naming its file.

    ``problems`` is empty for an intact log. ``recovered_by_scan``: a file had no usable
    summary or index and was read record by record. ``bad_chunks``: chunks skipped as
    unreadable (each named in ``problems`` while fewer than ``SHOWN_REPEATS``). ``complete`` is
    False once the iteration stopped early (not everything was consumed). A problem given a
    ``kind`` is shown ``SHOWN_REPEATS`` times; further ones of that kind are counted
    (``repeats``) and summarised in one line.
    """

    path: str
    files: list = field(default_factory=list)
    messages: int = 0
    chunks: int = 0
    bad_chunks: int = 0
    skipped_messages: int = 0
    recovered_by_scan: bool = False
    problems: list = field(default_factory=list)
    repeats: dict = field(default_factory=dict)
    complete: bool = False

    @property
    def ok(self) -> bool:
        return not self.problems

    def problem(self, text: str, kind: Optional[str] = None) -> None:
        """Record a problem; repeated ones of the same ``kind`` are counted, not listed."""
        if kind is not None:
            seen = self.repeats.get(kind, 0)
            self.repeats[kind] = seen + 1
            if seen >= SHOWN_REPEATS:
                return
        self.problems.append(text)

    def problem_lines(self) -> List[str]:
        """Return the problems as lines, with one line per kind that repeated too often."""
        return self.problems + [f'... and {n - SHOWN_REPEATS} more: {kind}'
                                for kind, n in self.repeats.items() if n > SHOWN_REPEATS]

    def __str__(self) -> str:
        head = (f'{self.path}: {self.messages} messages from {len(self.files)} file(s)'
                + (', recovered by a sequential scan' if self.recovered_by_scan else ''))
        if self.ok:
            return head + ', no problems'
        lines = self.problem_lines()
        return head + f'; {len(lines)} problem(s):\n' + '\n'.join(f'  - {p}' for p in lines)


class LogReadError(ValueError):
    """The path names nothing that could be a log (missing, unsupported storage)."""


def describe(exc: BaseException) -> str:
    """Return an exception as a short phrase (what a reader of the report needs)."""
    name = exc.__class__.__name__
    text = str(exc)
    if name == 'EndOfFile' or isinstance(exc, (EOFError, struct.error)):
        return 'unexpected end of file (truncated)'
    if name == 'CRCValidationError':
        return f'checksum mismatch ({text})'
    if name == 'InvalidMagic':
        return 'not an MCAP file (bad magic bytes)'
    return f'{name}: {text}' if text else name


class _Segment(NamedTuple):
    """A piece of a file re-read when its messages are due: a chunk or loose messages."""

    start_time: int
    order: int
    offset: int
    length: int
    is_chunk: bool
    end_time: int = 0


class _File:
    """One MCAP file: its schemas and channels, and how its messages are read."""

    def __init__(self, path, index, report):
        self.path = path
        self.index = index
        self.report = report
        self.schemas = {}
        self.channels = {}
        self.summary = None          # a usable summary: read through the index
        self.bad_offsets = set()     # chunks of the index whose framing disagrees with it
        self.segments = None         # a scanned file: its chunks / loose runs
        try:
            self.size = path.stat().st_size
            with open(path, 'rb'):
                pass
        except OSError as exc:
            report.problem(f'{path}: cannot be read ({exc.strerror or exc}), skipped')
            self.segments = []
            return
        if self.size == 0:
            report.problem(f'{path}: empty file')
            self.segments = []
            return
        summary = why = None
        try:
            with open(path, 'rb') as f:
                summary = SeekingReader(f, record_size_limit=self.size).get_summary()
                if summary is not None:
                    why, bad = _check_index(f, summary)
        except Exception as exc:   # noqa: B902 - any damage to footer or summary: scan instead
            summary = None
            report.problem(f'{path}: no usable summary ({describe(exc)}): the file was not '
                           f'closed cleanly (truncated, or the writer was killed); reading it '
                           f'record by record')
            report.recovered_by_scan = True
        if why is not None:
            report.problem(f'{path}: {why}: reading it record by record')
            report.recovered_by_scan = True
        elif summary is not None and summary.chunk_indexes:
            self.summary = summary
            self.schemas.update(summary.schemas)
            self.channels.update(summary.channels)
            report.chunks += len(summary.chunk_indexes)
            for ci, reason in bad:
                self.bad_offsets.add(ci.chunk_start_offset)
                report.bad_chunks += 1
                report.problem(f'{path}: {_chunk_name(summary, ci)} lost: {reason}; the other '
                               f'chunks are read through the index', kind='bad chunk')
            return
        self.scan()

    # -- the recovery scan: pass 1 finds schemas, channels and where the messages are
    def scan(self):
        """Read records in file order; bad chunks are skipped, damaged framing resynchronised."""
        self.segments = []
        with open(self.path, 'rb') as f:
            offset = 0
            while offset is not None:
                offset = self._scan_from(f, offset)

    def _scan_from(self, f, offset):
        """Scan records from ``offset`` (0: the magic); return where to resume, or None."""
        report, path, size = self.report, self.path, self.size
        loose = None                 # [offset, end, min log time] of the current loose run
        last_good = offset
        f.seek(offset)
        reader = StreamReader(f, skip_magic=offset > 0, emit_chunks=True, record_size_limit=size)
        try:
            for record in reader.records:
                start, last_good = last_good, f.tell()
                if isinstance(record, Message):
                    if loose is None or last_good - loose[0] > _LOOSE_SEGMENT_BYTES:
                        self._close_loose(loose)
                        loose = [start, last_good, record.log_time]
                    loose[1], loose[2] = last_good, min(loose[2], record.log_time)
                    continue
                self._close_loose(loose)
                loose = None
                if isinstance(record, Schema):
                    self.schemas[record.id] = record
                elif isinstance(record, Channel):
                    self.channels[record.id] = record
                elif isinstance(record, Chunk):
                    self._scanned_chunk(record, start, last_good - start)
                elif isinstance(record, Footer):
                    return None
                elif isinstance(record, Header) and record.profile not in (PROFILE, ''):
                    report.problem(f'{path}: profile {record.profile!r}, not '
                                   f"'{PROFILE}': messages may not be CDR")
            return None
        except Exception as exc:   # noqa: B902 - damaged framing: keep what was read, resync
            self._close_loose(loose)
            loose = None
            if last_good >= size:
                report.problem(f'{path}: the file ends after its last complete record '
                               f'(byte {size}) without a footer')
                return None
            if last_good == 0:       # not even the magic: no MCAP file to resynchronise in
                report.problem(f'{path}: {describe(exc)}: nothing readable')
                return None
            resume = _next_chunk(f, last_good + 1, size)
            if resume is None:
                report.problem(f'{path}: {describe(exc)} after byte {last_good} of {size}: '
                               f'the last {size - last_good} bytes hold no complete record '
                               f'and are lost')
                return None
            report.problem(f'{path}: {describe(exc)} at byte {last_good}: bytes {last_good}'
                           f'..{resume} (a damaged record, a chunk if one began there) are '
                           f'lost; reading on from the chunk at byte {resume}',
                           kind='damaged framing')
            return resume
        finally:
            self._close_loose(loose)

    def _close_loose(self, loose):
        if loose is not None:
            self.segments.append(_Segment(loose[2], len(self.segments), loose[0],
                                          loose[1] - loose[0], False))

    def _scanned_chunk(self, chunk, offset, length):
        self.report.chunks += 1
        try:
            records = breakup_chunk(chunk, validate_crc=True)
        except Exception as exc:   # noqa: B902 - any decoder failure: skip the chunk
            self.report.bad_chunks += 1
            self.report.problem(f'{self.path}: chunk {self.report.chunks} (log time '
                                f'{chunk.message_start_time}..{chunk.message_end_time} ns) '
                                f'unreadable, skipped: {describe(exc)}', kind='bad chunk')
            return
        for r in records:
            if isinstance(r, Schema):
                self.schemas[r.id] = r
            elif isinstance(r, Channel):
                self.channels[r.id] = r
        self.segments.append(_Segment(chunk.message_start_time, len(self.segments), offset,
                                      length, True))

    # -- pass 2: messages in log-time order
    def _load(self, f, segment):
        """Return the messages of a segment in file order (re-read from disk)."""
        f.seek(segment.offset)
        stream = io.BytesIO(f.read(segment.length))
        records = []
        for record in StreamReader(stream, skip_magic=True, emit_chunks=True,
                                   record_size_limit=segment.length).records:
            records.append(record)
            if stream.tell() >= segment.length:
                break
        if segment.is_chunk:
            records = breakup_chunk(records[0], validate_crc=True)
        return [r for r in records if isinstance(r, Message)]

    def scanned_messages(self, segments=None):
        """
        Yield (schema, channel, Message) of a scanned file in log-time order (ties: file).

        ``segments``: those to read instead of the scan's (the index's undamaged chunks).
        """
        segments = sorted(self.segments if segments is None else segments)
        heap = []
        k = 0
        with open(self.path, 'rb') as f:
            while k < len(segments) or heap:
                while k < len(segments) and (not heap or segments[k].start_time <= heap[0][0]):
                    segment = segments[k]
                    k += 1
                    try:
                        messages = self._load(f, segment)
                    except Exception as exc:   # noqa: B902 - a damaged chunk: skip it
                        self.report.bad_chunks += 1
                        what = (f'chunk at byte {segment.offset} (log time {segment.start_time}'
                                f'..{segment.end_time} ns)' if segment.is_chunk and
                                segment.end_time else f'records at byte {segment.offset}')
                        self.report.problem(f'{self.path}: {what} unreadable, skipped: '
                                            f'{describe(exc)}', kind='bad chunk')
                        continue
                    for j, m in enumerate(messages):
                        heapq.heappush(heap, (m.log_time, segment.order, j, m))
                if heap:
                    m = heapq.heappop(heap)[3]
                    channel = self.channels.get(m.channel_id)
                    yield self.schemas.get(channel.schema_id) if channel else None, channel, m

    def index_segments(self, topics=None):
        """Return the undamaged chunks of the index holding any of ``topics`` (None: all)."""
        wanted = None if topics is None else {
            c.id for c in self.summary.channels.values() if c.topic in set(topics)}
        return [_Segment(ci.message_start_time, k, ci.chunk_start_offset, ci.chunk_length, True,
                         ci.message_end_time)
                for k, ci in enumerate(sorted(self.summary.chunk_indexes,
                                              key=lambda c: c.chunk_start_offset))
                if ci.chunk_start_offset not in self.bad_offsets and (
                    wanted is None or not ci.message_index_offsets
                    or wanted.intersection(ci.message_index_offsets))]

    def indexed_messages(self, topics):
        """Yield (schema, channel, Message) through the index; a damaged chunk is skipped."""
        if self.bad_offsets:
            yield from self.scanned_messages(self.index_segments(topics))
            return
        last, at_last = None, 0
        try:
            with open(self.path, 'rb') as f:
                for schema, channel, m in _iter_indexed(f, self.summary, topics):
                    at_last = at_last + 1 if m.log_time == last else 1
                    last = m.log_time
                    yield schema, channel, m
            return
        except Exception as exc:   # noqa: B902 - a damaged chunk: the others one by one
            self.report.problem(f'{self.path}: {describe(exc)} reading a chunk through the '
                                f'index; reading the other chunks one by one')
        # mcap's reader stops at a bad chunk: go on chunk by chunk past what it yielded.
        for schema, channel, m in self.scanned_messages(self.index_segments(topics)):
            if last is not None and (m.log_time < last or (m.log_time == last and at_last)):
                if m.log_time == last:
                    at_last -= 1
                continue
            last = None
            yield schema, channel, m


def _iter_indexed(f, summary, topics):
    """
    Yield (schema, channel, Message) of ``topics`` (None: all) in log-time order, CRCs checked.

    The messages and the order of mcap's ``SeekingReader.iter_messages(topics,
    log_time_order=True)`` (mcap 1.6: a heap of chunk index entries and messages by log time,
    then chunk offset, then position in the chunk), and the same exceptions for a chunk mcap
    cannot read; faster: a chunk is split with ``struct`` where mcap builds a record object
    per message of every topic, and the heap holds plain tuples. A chunk with schema or
    channel records (the first, usually) is split by mcap's ``breakup_chunk``.
    """
    wanted = None if topics is None else set(topics)
    heap = []
    for ci in _chunks_matching_topics(summary, wanted, None, None):
        heap.append((ci.message_start_time, ci.chunk_start_offset, -1, ci))
    heapq.heapify(heap)
    while heap:
        log_time, offset, index, item = heapq.heappop(heap)
        if index >= 0:
            yield item
            continue
        f.seek(offset + 1 + 8)
        chunk = Chunk.read(ReadDataStream(f))
        for k, record in enumerate(_chunk_records(chunk)):
            if not isinstance(record, Message):
                continue
            channel = summary.channels[record.channel_id]
            if wanted is not None and channel.topic not in wanted:
                continue
            schema = None if channel.schema_id == 0 else summary.schemas[channel.schema_id]
            heapq.heappush(heap, (record.log_time, offset, k, (schema, channel, record)))


def _chunk_records(chunk):
    """
    Return the records of a chunk as mcap's ``breakup_chunk(chunk, validate_crc=True)`` does.

    A chunk of message records (and records mcap skips) is split here: the same Message
    records, in order; one holding a schema or channel record, or ending inside a record, goes
    to ``breakup_chunk`` (which parses them, or raises as it raises).
    """
    stream, length = get_chunk_data_stream(chunk, validate_crc=True)   # CRC checked
    data = stream.read(length) if length else b''
    if len(data) != length:
        return breakup_chunk(chunk, validate_crc=True)
    out = []
    pos = 0
    head, size = _MESSAGE_HEAD, _MESSAGE_HEAD.size
    while pos < length:
        if pos + 9 > length:
            return breakup_chunk(chunk, validate_crc=True)
        opcode, record_length = _RECORD_HEAD.unpack_from(data, pos)
        end = pos + 9 + record_length
        if end > length or opcode in (_SCHEMA_OPCODE, _CHANNEL_OPCODE) or (
                opcode == _MESSAGE_OPCODE and record_length < size - 9):
            return breakup_chunk(chunk, validate_crc=True)
        if opcode == _MESSAGE_OPCODE:
            _, _, channel_id, sequence, log_time, publish_time = head.unpack_from(data, pos)
            out.append(Message(channel_id=channel_id, log_time=log_time,
                               data=data[pos + size:end], publish_time=publish_time,
                               sequence=sequence))
        pos = end
    return out


def _check_index(f, summary):
    """
    Check the chunk index of ``summary`` against the chunks' framing in the file ``f``.

    Returns (why the index is unusable or None, [(ChunkIndex, reason)] of the chunks whose
    framing disagrees with their entry). The index is unusable when no entry agrees (offsets
    shifted: the scan reads the file) or the summary names a schema it does not hold; one
    damaged chunk leaves it usable for the others.
    """
    bad = []
    for ci in summary.chunk_indexes:
        f.seek(ci.chunk_start_offset)
        head = f.read(9)
        if len(head) < 9:
            bad.append((ci, 'the file ends there'))
        elif head[0] != _CHUNK_OPCODE:
            bad.append((ci, f'opcode 0x{head[0]:02x} where the index has a chunk'))
        elif struct.unpack('<Q', head[1:])[0] != ci.chunk_length - 9:
            bad.append((ci, f'record length {struct.unpack("<Q", head[1:])[0]}, the index '
                            f'says {ci.chunk_length - 9}'))
    if bad and len(bad) == len(summary.chunk_indexes):
        ci = bad[0][0]
        return (f'the chunk index is wrong (no chunk of {ci.chunk_length} bytes at byte '
                f'{ci.chunk_start_offset})', [])
    if any(c.schema_id and c.schema_id not in summary.schemas
           for c in summary.channels.values()):
        return 'the summary names a schema it does not hold', []
    return None, bad


def _chunk_name(summary, ci):
    """'chunk K of N at byte B (log time a..b ns)': K counted in file order from 1."""
    order = sorted(c.chunk_start_offset for c in summary.chunk_indexes)
    return (f'chunk {order.index(ci.chunk_start_offset) + 1} of {len(order)} at byte '
            f'{ci.chunk_start_offset} (log time {ci.message_start_time}..'
            f'{ci.message_end_time} ns)')


def _is_chunk_at(f, offset, size):
    """Return whether a whole chunk record that passes its CRC starts at ``offset``."""
    f.seek(offset)
    head = f.read(9 + _CHUNK_FIXED_BYTES - 8)
    if len(head) < 9 + _CHUNK_FIXED_BYTES - 8 or head[0] != _CHUNK_OPCODE:
        return False
    length = struct.unpack_from('<Q', head, 1)[0]
    if length < _CHUNK_FIXED_BYTES or offset + 9 + length > size:
        return False
    crc, name_length = struct.unpack_from('<II', head, 9 + 24)
    if name_length > 4 or crc == 0:
        return False           # gear_twin writes CRCs; without one a match proves nothing
    f.seek(offset + 9 + _CHUNK_FIXED_BYTES - 8)
    name = f.read(name_length)
    if name not in _COMPRESSIONS:
        return False
    records = f.read(8)
    if len(records) < 8 or struct.unpack('<Q', records)[0] != \
            length - _CHUNK_FIXED_BYTES - name_length:
        return False
    f.seek(offset + 9)
    try:
        breakup_chunk(Chunk.read(ReadDataStream(f)), validate_crc=True)
    except Exception:   # noqa: B902 - anything but a valid chunk: not a place to resume
        return False
    return True


def _next_chunk(f, start, size):
    """Return the offset of the first valid chunk record at or after ``start``, or None."""
    at = start
    while at < size:
        f.seek(at)
        block = f.read(_RESYNC_BLOCK_BYTES)
        k = block.find(bytes((_CHUNK_OPCODE,)))
        while k >= 0:
            if _is_chunk_at(f, at + k, size):
                return at + k
            k = block.find(bytes((_CHUNK_OPCODE,)), k + 1)
        at += len(block)
    return None


class LogReader:
    """
    Read a log: bare ``.mcap``, rosbag2 directory (metadata.yaml + mcap), or a folder of .mcap.

    ``topics``: keep only these topics (names after remapping); ``remap``: {recorded name: new
    name}. Iterate for ``RawMessage`` in log-time order (ties in file order). ``report`` holds
    the counts and problems; it is final once the iteration has ended. ``topics_and_types()``
    lists what the log holds. Raises ``LogReadError`` only for a path that is no log at all.
    """

    def __init__(self, path: Union[str, os.PathLike], topics: Optional[Iterable[str]] = None,
                 remap: Optional[Dict[str, str]] = None) -> None:
        self.path = Path(path)
        self.remap = dict(remap or {})
        self.topic_filter = set(topics) if topics is not None else None
        self.report = ReadReport(str(self.path))
        self._paths = self._resolve(self.path)
        self.report.files = [str(p) for p in self._paths]
        self._files = [_File(p, i, self.report) for i, p in enumerate(self._paths)]

    # -- discovery
    def _resolve(self, path):
        if not path.exists():
            raise LogReadError(f'{path}: no such file or directory')
        if path.is_file():
            return [path]
        meta = path / 'metadata.yaml'
        listed = []
        if meta.exists():
            try:
                info = yaml.load(meta.read_bytes().decode('utf-8'), Loader=_YAML_LOADER)
                info = info['rosbag2_bagfile_information']
                storage = info.get('storage_identifier', STORAGE_IDENTIFIER)
                if storage != STORAGE_IDENTIFIER:
                    raise LogReadError(
                        f'{path}: rosbag2 storage {storage!r} is not supported (only mcap); '
                        f'convert it with `ros2 bag convert`')
                listed = [path / Path(str(p)).name for p in info.get('relative_file_paths', [])]
            except LogReadError:
                raise
            except (yaml.YAMLError, ValueError, KeyError, TypeError, AttributeError,
                    OSError) as exc:
                self.report.problem(f'{meta}: unreadable metadata ({describe(exc)}); reading '
                                    f'the .mcap files found in {path}')
                listed = []
        else:
            self.report.problem(f'{path}: no metadata.yaml (recorder did not finish?); reading '
                                f'the .mcap files found there')
        for p in listed:
            if not p.exists():
                self.report.problem(f'{p}: listed in metadata.yaml but missing')
        found = sorted((p for p in path.glob('*.mcap') if p.is_file()), key=_split_index)
        extra = [p for p in found if p not in listed]
        if listed and extra:
            self.report.problem(f'{", ".join(p.name for p in extra)}: not listed in '
                                f'{meta} (recorder did not finish?); read as well')
        paths = list(dict.fromkeys([p for p in listed if p.is_file()] + extra))
        if not paths:
            if any(path.glob('*.db3')):
                raise LogReadError(f'{path}: sqlite3 rosbag2 storage is not supported (only '
                                   f'mcap); convert it with `ros2 bag convert`')
            raise LogReadError(f'{path}: no .mcap file in this directory')
        return paths

    # -- contents
    def _name(self, topic):
        return self.remap.get(topic, topic)

    def topics_and_types(self) -> Dict[str, str]:
        """{topic (after remapping): pkg/msg/Type} over every file."""
        out = {}
        for state in self._files:
            for ch in state.channels.values():
                schema = state.schemas.get(ch.schema_id)
                out[self._name(ch.topic)] = schema.name if schema is not None else ''
        return out

    def channel_metadata(self) -> Dict[str, dict]:
        """{topic (after remapping): channel metadata dict} (e.g. offered_qos_profiles)."""
        out = {}
        for state in self._files:
            for ch in state.channels.values():
                out[self._name(ch.topic)] = dict(ch.metadata)
        return out

    def schemas(self) -> Dict[str, Optional[Schema]]:
        """{topic (after remapping): the recorded mcap Schema (definition text) or None}."""
        out = {}
        for state in self._files:
            for ch in state.channels.values():
                out[self._name(ch.topic)] = state.schemas.get(ch.schema_id)
        return out

    def message_counts(self) -> Optional[Dict[str, int]]:
        """
        Return {topic (after remapping): messages} from the files' summary statistics.

        None when a file has no usable summary with statistics (a scanned file) or lost a
        chunk: then only reading tells how many messages there are.
        """
        out = {}
        for state in self._files:
            stats = state.summary.statistics if state.summary is not None else None
            if stats is None or state.bad_offsets:
                return None
            for cid, n in stats.channel_message_counts.items():
                ch = state.channels.get(cid)
                if ch is not None:
                    topic = self._name(ch.topic)
                    out[topic] = out.get(topic, 0) + n
        return out

    def __iter__(self) -> Iterator[RawMessage]:
        return self.messages()

    def _file_messages(self, state):
        if state.summary is not None:
            wanted = None if self.topic_filter is None else [
                c.topic for c in state.channels.values() if self._name(c.topic) in
                self.topic_filter]
            records = state.indexed_messages(wanted)
        else:
            records = state.scanned_messages()
        for n, (schema, channel, m) in enumerate(records):
            if channel is None:
                self.report.skipped_messages += 1
                self.report.problem(f'{state.path}: message(s) on unknown channel '
                                    f'{m.channel_id} skipped', kind='unknown channel')
                continue
            topic = self._name(channel.topic)
            if self.topic_filter is not None and topic not in self.topic_filter:
                continue
            yield (m.log_time, state.index, n), RawMessage(
                topic, schema.name if schema is not None else '', m.log_time, m.data,
                m.publish_time, m.sequence, schema, channel.message_encoding)

    def messages(self) -> Iterator[RawMessage]:
        """
        Yield ``RawMessage`` in log-time order, merged over the files (ties in file order).

        Chunks are read lazily: at most the chunks overlapping in time are held decoded.
        """
        self.report.messages = 0
        self.report.complete = False
        for _, msg in heapq.merge(*(self._file_messages(s) for s in self._files),
                                  key=lambda pair: pair[0]):
            self.report.messages += 1
            yield msg
        self.report.complete = True

    def messages_by_file(self) -> Iterator[Tuple[Path, RawMessage]]:
        """Yield (file path, RawMessage): each file in turn, its messages in log-time order."""
        self.report.messages = 0
        self.report.complete = False
        for state in self._files:
            for _, msg in self._file_messages(state):
                self.report.messages += 1
                yield state.path, msg
        self.report.complete = True


def _split_index(path):
    m = re.search(r'_(\d+)\.mcap$', path.name)
    return (int(m.group(1)) if m else -1, path.name)


def read_log(path: Union[str, os.PathLike], topics: Optional[Iterable[str]] = None,
             remap: Optional[Dict[str, str]] = None) -> Tuple[List[RawMessage], ReadReport]:
    """Return (list of RawMessage in log-time order, ReadReport) for a log path."""
    reader = LogReader(path, topics=topics, remap=remap)
    messages = list(reader)
    return messages, reader.report
