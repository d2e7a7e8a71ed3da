"""
MCAP logs of serialized ROS 2 messages, written the way rosbag2's MCAP storage writes them.

Writer (``McapLogWriter``): takes CDR bytes as they came off the wire (no decode / re-encode) and
writes profile ``ros2``, schema encoding ``ros2msg`` with the full definition text (the type's
``.msg``, then for every dependency a line of 80 ``=``, ``MSG: pkg/Type`` and its ``.msg``, depth
first, each once: rosbag2_storage_mcap's ``message_definition_cache`` format), message encoding
``cdr``, channel metadata ``offered_qos_profiles`` (rosbag2 metadata version 9 YAML) and
``topic_type_hash`` (RIHS01), log and publish times in ns since the Unix epoch, zstd chunks,
chunk CRCs, summary and indexes on close, and a ``rosbag2`` metadata record. Chunks are closed and
the file flushed every ``flush_interval_s``, so a killed writer loses at most that much.

Layout: ``PATH.mcap`` is one bare file (``PATH_0.mcap``, ``PATH_1.mcap``, ... when split); any
other ``PATH`` is a rosbag2 directory ``PATH/metadata.yaml`` + ``PATH/<name>_0.mcap``, ...
(metadata.yaml rewritten at every split and on close), which ``ros2 bag info/play`` accept.

Reader (``LogReader``): a bare ``.mcap`` file, a rosbag2 directory, or a directory of ``.mcap``
files; messages in log-time order, optional topic remapping. A damaged file (truncated, killed
writer, corrupted chunk, bad summary) yields every readable message and describes what was wrong
in a ``ReadReport``; nothing is raised for damaged content.
"""

from dataclasses import dataclass, field
import functools
import heapq
import importlib
import io
import json
import os
from pathlib import Path
import re
import struct
import time
from typing import NamedTuple

from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer
import yaml

from .. import __version__
from .batch import read_batch

_YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
"""libyaml's safe loader where PyYAML has it (metadata.yaml parses ~50x faster)."""

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
STORAGE_IDENTIFIER = 'mcap'
METADATA_VERSION = 9
LIBRARY = f'gear_twin {__version__} (mcap python writer)'
DEFAULT_CHUNK_SIZE = 768 * 1024
"""Uncompressed chunk size at which a chunk is closed (rosbag2_storage_mcap's default)."""
DEFAULT_FLUSH_INTERVAL_S = 1.0
SEPARATOR = '=' * 80
_PRIMITIVES = frozenset(('bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                         'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_TYPE_NAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv|action)/)?([a-zA-Z][a-zA-Z0-9_]*)$')

# rmw enum values -> rosbag2 v9 names (rmw_qos_*_policy_to_str).
_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
               4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
               5: 'best_available'}
INFINITE_NS = 2 ** 63 - 1


# -- message definitions and QoS ----------------------------------------------------------------
def _split_type(type_name):
    m = _TYPE_NAME.match(type_name)
    if m is None:
        raise ValueError(f'not a ROS type name (pkg/msg/Type): {type_name!r}')
    return m.group(1), m.group(2) or 'msg', m.group(3)


def _share_file(package, sub, name, ext):
    try:
        from ament_index_python.packages import get_package_share_directory
        share = get_package_share_directory(package)
    except (ImportError, LookupError, ValueError):
        share = None
        for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
            if prefix and os.path.isdir(os.path.join(prefix, 'share', package)):
                share = os.path.join(prefix, 'share', package)
                break
    if share is None:
        return None
    path = os.path.join(share, sub, name + ext)
    return path if os.path.isfile(path) else None


@functools.lru_cache(maxsize=None)
def message_definition(type_name):
    """
    Return the ``ros2msg`` full text of a message type, as rosbag2_storage_mcap writes it.

    ``type_name`` is ``pkg/msg/Type`` (or ``pkg/Type``); the ``.msg`` files are found through the
    ament index (``AMENT_PREFIX_PATH``). Returns '' when a definition is missing.
    """
    seen = set()

    def text_of(name, depth):
        if depth > 50:
            raise RecursionError(f'definition of {type_name} nests too deeply')
        package, sub, short = _split_type(name)
        path = _share_file(package, sub, short, '.msg')
        if path is None:
            raise FileNotFoundError(name)
        with open(path, encoding='utf-8') as f:
            text = f.read()
        out = text
        deps = set()
        for dep in _FIELD_TYPE.findall(text):
            if dep in _PRIMITIVES:
                continue
            deps.add(dep if '/' in dep else f'{package}/{dep}')
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                out += f'\n{SEPARATOR}\nMSG: {dep}\n' + text_of(dep, depth + 1)
        return out

    try:
        return text_of(type_name, 0)
    except (FileNotFoundError, ValueError, RecursionError, OSError):
        return ''


@functools.lru_cache(maxsize=None)
def type_hash(type_name):
    """Return the RIHS01 type hash from the installed type description (.json), else ''."""
    try:
        package, sub, short = _split_type(type_name)
    except ValueError:
        return ''
    path = _share_file(package, sub, short, '.json')
    if path is None:
        return ''
    full = f'{package}/{sub}/{short}'
    try:
        with open(path, encoding='utf-8') as f:
            hashes = json.load(f).get('type_hashes', [])
    except (OSError, ValueError):
        return ''
    return next((h['hash_string'] for h in hashes if h.get('type_name') == full), '')


def _time_dict(value):
    ns = getattr(value, 'nanoseconds', value)
    ns = INFINITE_NS if ns is None or ns < 0 else int(ns)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def _policy(value, names):
    if isinstance(value, str):
        return value
    return names.get(int(getattr(value, 'value', value)), 'unknown')


def qos_dict(profile):
    """
    Return one QoS profile as rosbag2 (metadata version 9) writes it.

    ``profile``: an rclpy ``QoSProfile`` (e.g. ``TopicEndpointInfo.qos_profile``) or a dict
    already in that form. Durations become ``{sec, nsec}``; infinite is (9223372036, 854775807).
    """
    if isinstance(profile, dict):
        return dict(profile)
    return {
        'history': _policy(profile.history, _HISTORY),
        'depth': int(profile.depth),
        'reliability': _policy(profile.reliability, _RELIABILITY),
        'durability': _policy(profile.durability, _DURABILITY),
        'deadline': _time_dict(profile.deadline),
        'lifespan': _time_dict(profile.lifespan),
        'liveliness': _policy(profile.liveliness, _LIVELINESS),
        'liveliness_lease_duration': _time_dict(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def qos_yaml(profiles):
    """Return the ``offered_qos_profiles`` channel metadata string for a list of profiles."""
    dicts = [qos_dict(p) for p in profiles]
    return yaml.safe_dump(dicts, sort_keys=False, default_flow_style=False) if dicts else ''


# -- writer -------------------------------------------------------------------------------------
@dataclass
class _Topic:
    name: str
    type_name: str
    qos: list
    type_hash: str
    count: int = 0


@dataclass
class _FileStats:
    path: Path
    count: int = 0
    start: int = None
    end: int = None
    topic_counts: dict = field(default_factory=dict)

    def add(self, topic, t):
        self.count += 1
        self.start = t if self.start is None else min(self.start, t)
        self.end = t if self.end is None else max(self.end, t)
        self.topic_counts[topic] = self.topic_counts.get(topic, 0) + 1


class McapLogWriter:
    """
    Write serialized messages to MCAP (bare file or rosbag2 directory), split and flushed.

    ``path``: ``*.mcap`` for a bare file, anything else for a rosbag2 directory (created; it
    must not exist or be empty), unless ``rosbag2`` says otherwise.
    ``chunk_size``: uncompressed bytes after which a chunk is closed.
    ``flush_interval_s``: the open chunk is closed and the file flushed when a message arrives
    this long (monotonic s) after the last flush; ``flush()`` does it on demand (call it from a
    timer to bound the loss on a quiet stream). 0 flushes after every message.
    ``split_size_bytes`` / ``split_duration_s``: start a new file once the current one holds
    that many bytes / that much log time (0 = never). Files are numbered ``_0``, ``_1``, ...
    ``fsync``: also fsync on every flush (survives power loss, costs a disk sync).
    ``clock_ns``: the log-time source when ``write`` gets none (default: wall clock, ns).
    """

    def __init__(self, path, *, rosbag2=None, chunk_size=DEFAULT_CHUNK_SIZE,
                 flush_interval_s=DEFAULT_FLUSH_INTERVAL_S, split_size_bytes=0,
                 split_duration_s=0.0, compression='zstd', fsync=False, clock_ns=time.time_ns):
        path = Path(path)
        self._bag_dir = (path.suffix != '.mcap') if rosbag2 is None else bool(rosbag2)
        if chunk_size <= 0:
            raise ValueError(f'chunk_size must be > 0, got {chunk_size}')
        if flush_interval_s < 0 or split_size_bytes < 0 or split_duration_s < 0:
            raise ValueError('flush_interval_s, split_size_bytes and split_duration_s must be '
                             '>= 0')
        compressions = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                        'none': CompressionType.NONE}
        if compression not in compressions:
            raise ValueError(f'compression must be one of {sorted(compressions)}, '
                             f'got {compression!r}')
        self._compression = compressions[compression]
        self._chunk_size = int(chunk_size)
        self._flush_interval = float(flush_interval_s)
        self._split_size = int(split_size_bytes)
        self._split_duration_ns = int(split_duration_s * 1e9)
        self._fsync = fsync
        self._clock_ns = clock_ns
        if self._bag_dir:
            if path.exists() and (not path.is_dir() or any(path.iterdir())):
                raise FileExistsError(f'output {path} exists and is not an empty directory')
            path.mkdir(parents=True, exist_ok=True)
            self.directory = path
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.directory = None
        self.path = path
        self._topics = {}
        self._files = []             # _FileStats of closed and open files
        self._writer = None
        self._stream = None
        self._closed = False
        self._open_file()

    # -- public
    @property
    def files(self):
        """Paths of the MCAP files written so far (the last one is open until ``close``)."""
        return [f.path for f in self._files]

    @property
    def message_count(self):
        return sum(f.count for f in self._files)

    @property
    def bytes_written(self):
        """Bytes handed to the files so far (closed chunks; the open chunk is not counted)."""
        done = sum(f.path.stat().st_size for f in self._files[:-1] if f.path.exists())
        return done + (self._stream.tell() if self._stream is not None else 0)

    def add_topic(self, topic, type_name, qos_profiles=()):
        """
        Declare a topic of ``type_name`` (``pkg/msg/Type``); ``qos_profiles``: the publishers'.

        Re-declaring a topic with the same type is a no-op; another type is a ValueError.
        """
        known = self._topics.get(topic)
        if known is not None:
            if known.type_name != type_name:
                raise ValueError(f'topic {topic} is {known.type_name}, not {type_name}')
            return
        self._topics[topic] = _Topic(topic, type_name, [qos_dict(p) for p in qos_profiles],
                                     type_hash(type_name))
        self._register(self._topics[topic])

    def write(self, topic, data, log_time_ns=None, publish_time_ns=None, sequence=0):
        """Append one serialized (CDR) message; times in ns (log time defaults to the clock)."""
        if self._closed:
            raise ValueError('write on a closed McapLogWriter')
        info = self._topics.get(topic)
        if info is None:
            raise KeyError(f'unknown topic {topic!r}: call add_topic first')
        t = self._clock_ns() if log_time_ns is None else int(log_time_ns)
        if self._split_due(t):
            self._next_file()
        channel = self._channels[topic]
        self._writer.add_message(channel, log_time=t, data=bytes(data),
                                 publish_time=t if publish_time_ns is None
                                 else int(publish_time_ns), sequence=int(sequence))
        info.count += 1
        self._files[-1].add(topic, t)
        if time.monotonic() - self._last_flush >= self._flush_interval:
            self.flush()

    def flush(self):
        """Close the open chunk and flush the file: everything written so far survives a kill."""
        if self._writer is None:
            return
        self._writer.flush()
        if self._fsync:
            os.fsync(self._stream.fileno())
        self._last_flush = time.monotonic()

    def close(self):
        """Finish the file (summary, indexes, metadata); write metadata.yaml. Returns the files."""
        if not self._closed:
            self._closed = True
            self._close_file()
        return self.files

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- files
    def _file_path(self, index):
        if self._bag_dir:
            return self.directory / f'{self.directory.name}_{index}.mcap'
        if self._split_size or self._split_duration_ns:
            return self.path.with_name(f'{self.path.stem}_{index}.mcap')
        return self.path

    def _open_file(self):
        path = self._file_path(len(self._files))
        self._stream = open(path, 'wb')
        self._writer = Writer(self._stream, chunk_size=self._chunk_size,
                              compression=self._compression, enable_crcs=True)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas, self._channels = {}, {}
        self._files.append(_FileStats(path))
        for info in self._topics.values():
            self._register(info)
        self._last_flush = time.monotonic()

    def _register(self, info):
        schema = self._schemas.get(info.type_name)
        if schema is None:
            schema = self._writer.register_schema(
                name=info.type_name, encoding=SCHEMA_ENCODING,
                data=message_definition(info.type_name).encode())
            self._schemas[info.type_name] = schema
        self._channels[info.name] = self._writer.register_channel(
            topic=info.name, message_encoding=MESSAGE_ENCODING, schema_id=schema,
            metadata={'offered_qos_profiles': qos_yaml(info.qos),
                      'topic_type_hash': info.type_hash})

    def _split_due(self, t):
        current = self._files[-1]
        if not current.count:
            return False
        if self._split_size and self._stream.tell() >= self._split_size:
            return True
        return bool(self._split_duration_ns and t - current.start >= self._split_duration_ns)

    def _next_file(self):
        self._close_file()
        self._open_file()

    def _close_file(self):
        self._writer.add_metadata('rosbag2', {
            'serialized_metadata': yaml.safe_dump(self._bag_metadata(), sort_keys=False)})
        self._writer.finish()
        self._stream.flush()
        if self._fsync:
            os.fsync(self._stream.fileno())
        self._stream.close()
        self._writer = self._stream = None
        if self._bag_dir:
            self._write_metadata_yaml()

    def _bag_metadata(self):
        files = [f for f in self._files]
        starts = [f.start for f in files if f.start is not None]
        ends = [f.end for f in files if f.end is not None]
        start = min(starts) if starts else 0
        end = max(ends) if ends else start
        return {
            'version': METADATA_VERSION,
            'storage_identifier': STORAGE_IDENTIFIER,
            'duration': {'nanoseconds': end - start},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(f.count for f in files),
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type_name,
                                    'serialization_format': MESSAGE_ENCODING,
                                    'offered_qos_profiles': t.qos,
                                    'type_description_hash': t.type_hash},
                 'message_count': t.count}
                for t in self._topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [f.path.name for f in files],
            'files': [{'path': f.path.name,
                       'starting_time': {'nanoseconds_since_epoch': f.start or 0},
                       'duration': {'nanoseconds': (f.end or 0) - (f.start or 0)},
                       'message_count': f.count} for f in files],
            'custom_data': {},
            'ros_distro': os.environ.get('ROS_DISTRO') or 'jazzy',
        }

    def _write_metadata_yaml(self):
        text = yaml.safe_dump({'rosbag2_bagfile_information': self._bag_metadata()},
                              sort_keys=False, default_flow_style=False)
        tmp = self.directory / 'metadata.yaml.tmp'
        tmp.write_text(text, encoding='utf-8')
        tmp.replace(self.directory / 'metadata.yaml')


# -- reader -------------------------------------------------------------------------------------
class RawMessage(NamedTuple):
    """One message as stored: topic (after remapping), ``pkg/msg/Type``, log time (ns), CDR."""

    topic: str
    type_name: str
    log_time_ns: int
    data: bytes


@dataclass
class ReadReport:
    """
    What reading a log found: counts and every problem, in words.

    ``problems`` is empty for an intact log. ``recovered_by_scan``: a file had no usable
    summary (truncated, writer killed) and was read record by record up to the first damage.
    ``complete`` is False once the iteration stopped early (not everything was consumed).
    """

    path: str
    files: list = field(default_factory=list)
    messages: int = 0
    chunks: int = 0
    bad_chunks: int = 0
    skipped_messages: int = 0
    recovered_by_scan: bool = False
    problems: list = field(default_factory=list)
    complete: bool = False

    @property
    def ok(self):
        return not self.problems

    def problem(self, text):
        self.problems.append(text)

    def __str__(self):
        head = (f'{self.path}: {self.messages} messages from {len(self.files)} file(s)'
                + (', recovered by a sequential scan' if self.recovered_by_scan else ''))
        if self.ok:
            return head + ', no problems'
        return head + f'; {len(self.problems)} problem(s):\n' + '\n'.join(
            f'  - {p}' for p in self.problems)


class LogReadError(ValueError):
    """The path names nothing that could be a log (missing, unsupported storage)."""


class _ChunkRef(NamedTuple):
    start: int
    file_index: int
    order: int
    load: object          # () -> list of records (Schema, Channel, Message); may raise


class _FileState:
    def __init__(self, path):
        self.path = path
        self.schemas = {}
        self.channels = {}


def _decompressed_records(chunk):
    return breakup_chunk(chunk, validate_crc=True)


class LogReader:
    """
    Read a log: bare ``.mcap``, rosbag2 directory (metadata.yaml + mcap), or a folder of .mcap.

    ``topics``: keep only these topics (names after remapping); ``remap``: {recorded name: new
    name}. Iterate for ``RawMessage`` in log-time order (ties in file order). ``report`` holds
    the counts and problems; it is final once the iteration has ended. ``topics_and_types()``
    lists what the log holds. Raises ``LogReadError`` only for a path that is no log at all.
    """

    def __init__(self, path, topics=None, remap=None):
        self.path = Path(path)
        self.remap = dict(remap or {})
        self.topic_filter = set(topics) if topics is not None else None
        self.report = ReadReport(str(self.path))
        self._paths = self._resolve(self.path)
        self.report.files = [str(p) for p in self._paths]
        self._states = [_FileState(p) for p in self._paths]
        self._refs = []
        self._loose = []     # messages outside chunks: (log_time, file_index, order, Message)
        for i, state in enumerate(self._states):
            self._index_file(i, state)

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
                info = yaml.load(meta.read_text(encoding='utf-8'), Loader=_YAML_LOADER)
                info = info['rosbag2_bagfile_information']
                storage = info.get('storage_identifier', STORAGE_IDENTIFIER)
                if storage != STORAGE_IDENTIFIER:
                    raise LogReadError(
                        f'{path}: rosbag2 storage {storage!r} is not supported (only mcap); '
                        f'convert it with `ros2 bag convert`')
                listed = [path / Path(p).name for p in info.get('relative_file_paths', [])]
            except LogReadError:
                raise
            except (yaml.YAMLError, KeyError, TypeError, AttributeError, OSError) as exc:
                self.report.problem(f'{meta}: unreadable metadata ({exc.__class__.__name__}: '
                                    f'{exc}); reading the .mcap files found in {path}')
        else:
            self.report.problem(f'{path}: no metadata.yaml (recorder did not finish?); reading '
                                f'the .mcap files found there')
        for p in listed:
            if not p.exists():
                self.report.problem(f'{p}: listed in metadata.yaml but missing')
        found = sorted(path.glob('*.mcap'), key=_split_index)
        extra = [p for p in found if p not in listed]
        if listed and extra:
            self.report.problem(f'{", ".join(p.name for p in extra)}: not listed in '
                                f'metadata.yaml (recorder did not finish?); read as well')
        paths = [p for p in listed if p.exists()] + extra
        if not paths:
            if any(path.glob('*.db3')):
                raise LogReadError(f'{path}: sqlite3 rosbag2 storage is not supported (only '
                                   f'mcap); convert it with `ros2 bag convert`')
            raise LogReadError(f'{path}: no .mcap file in this directory')
        return paths

    def _index_file(self, i, state):
        size = state.path.stat().st_size
        if size == 0:
            self.report.problem(f'{state.path}: empty file')
            return
        summary = None
        try:
            with open(state.path, 'rb') as f:
                summary = SeekingReader(f, record_size_limit=size).get_summary()
        except Exception as exc:   # noqa: B902 - any damage to footer or summary: scan instead
            summary = None
            why = _describe(exc)
        else:
            why = 'no summary section'
        if summary is not None and summary.chunk_indexes:
            state.schemas.update(summary.schemas)
            state.channels.update(summary.channels)
            for order, ci in enumerate(sorted(summary.chunk_indexes,
                                              key=lambda c: c.chunk_start_offset)):
                self._refs.append(_ChunkRef(ci.message_start_time, i, order,
                                            functools.partial(_load_indexed, state.path, ci)))
            self.report.chunks += len(summary.chunk_indexes)
            return
        if summary is None:
            self.report.problem(f'{state.path}: {why}: the file was not closed cleanly '
                                f'(truncated, or the writer was killed); reading it record by '
                                f'record')
            self.report.recovered_by_scan = True
        self._scan(i, state, size)

    def _scan(self, i, state, size):
        """Read records in file order up to the first unreadable one; bad chunks are skipped."""
        with open(state.path, 'rb') as f:
            data = f.read()
        stream = io.BytesIO(data)
        reader = StreamReader(stream, emit_chunks=True, record_size_limit=size)
        order = 0
        last_good = 0
        try:
            for record in reader.records:
                last_good = stream.tell()
                order += 1
                if isinstance(record, Schema):
                    state.schemas[record.id] = record
                elif isinstance(record, Channel):
                    state.channels[record.id] = record
                elif isinstance(record, Message):
                    self._loose.append((record.log_time, i, order, record))
                elif isinstance(record, Chunk):
                    self.report.chunks += 1
                    try:
                        records = _decompressed_records(record)
                    except Exception as exc:   # noqa: B902 - any decoder failure: skip the chunk
                        self.report.bad_chunks += 1
                        self.report.problem(
                            f'{state.path}: chunk {self.report.chunks} '
                            f'(log time {record.message_start_time}..{record.message_end_time}'
                            f' ns) unreadable, skipped: {_describe(exc)}')
                        continue
                    for r in records:
                        if isinstance(r, Schema):
                            state.schemas[r.id] = r
                        elif isinstance(r, Channel):
                            state.channels[r.id] = r
                    self._refs.append(_ChunkRef(record.message_start_time, i, order,
                                                functools.partial(_decompressed_records,
                                                                  record)))
                elif isinstance(record, Footer):
                    break
                elif isinstance(record, Header) and record.profile not in (PROFILE, ''):
                    self.report.problem(f'{state.path}: profile {record.profile!r}, not '
                                        f"'{PROFILE}': messages may not be CDR")
        except Exception as exc:   # noqa: B902 - damaged framing: keep what was read
            if last_good >= size:
                self.report.problem(f'{state.path}: the file ends after its last complete '
                                    f'record (byte {size}) without a footer')
            else:
                self.report.problem(f'{state.path}: {_describe(exc)} after byte {last_good} '
                                    f'of {size}: the last {size - last_good} bytes hold no '
                                    f'complete record and are lost')

    # -- contents
    def topics_and_types(self):
        """{topic (after remapping): pkg/msg/Type} over every file."""
        out = {}
        for state in self._states:
            for ch in state.channels.values():
                schema = state.schemas.get(ch.schema_id)
                topic = self.remap.get(ch.topic, ch.topic)
                out[topic] = schema.name if schema is not None else ''
        return out

    def channel_metadata(self):
        """{topic (after remapping): channel metadata dict} (e.g. offered_qos_profiles)."""
        out = {}
        for state in self._states:
            for ch in state.channels.values():
                out[self.remap.get(ch.topic, ch.topic)] = dict(ch.metadata)
        return out

    def __iter__(self):
        return self.messages()

    def messages(self, publish_time=False):
        """
        Yield ``RawMessage`` in log-time order (with ``publish_time``: (RawMessage, ns) pairs).

        Chunks are opened lazily: at most the chunks overlapping in time are held decoded.
        """
        self.report.messages = 0
        self.report.complete = False
        refs = sorted(self._refs)
        heap = [(t, fi, order, 0, m) for t, fi, order, m in self._loose]
        heapq.heapify(heap)
        k = 0
        while k < len(refs) or heap:
            while k < len(refs) and (not heap or refs[k].start <= heap[0][0]):
                ref = refs[k]
                k += 1
                try:
                    records = ref.load()
                except Exception as exc:   # noqa: B902 - any decoder failure: skip the chunk
                    self.report.bad_chunks += 1
                    self.report.problem(f'{self._paths[ref.file_index]}: chunk at log time '
                                        f'{ref.start} ns unreadable, skipped: {_describe(exc)}')
                    continue
                state = self._states[ref.file_index]
                for j, r in enumerate(records):
                    if isinstance(r, Message):
                        heapq.heappush(heap, (r.log_time, ref.file_index, ref.order, j, r))
                    elif isinstance(r, Schema):
                        state.schemas.setdefault(r.id, r)
                    elif isinstance(r, Channel):
                        state.channels.setdefault(r.id, r)
            if not heap:
                continue
            t, fi, _, _, m = heapq.heappop(heap)
            state = self._states[fi]
            channel = state.channels.get(m.channel_id)
            if channel is None:
                self.report.skipped_messages += 1
                if self.report.skipped_messages == 1:
                    self.report.problem(f'{state.path}: message(s) on unknown channel '
                                        f'{m.channel_id} skipped')
                continue
            topic = self.remap.get(channel.topic, channel.topic)
            if self.topic_filter is not None and topic not in self.topic_filter:
                continue
            schema = state.schemas.get(channel.schema_id)
            msg = RawMessage(topic, schema.name if schema is not None else '', t, m.data)
            self.report.messages += 1
            yield (msg, m.publish_time) if publish_time else msg
        self.report.complete = True


def _load_indexed(path, chunk_index):
    with open(path, 'rb') as f:
        reader = StreamReader(f, skip_magic=True, emit_chunks=True,
                              record_size_limit=chunk_index.chunk_length + 64)
        f.seek(chunk_index.chunk_start_offset)
        record = next(iter(reader.records))
    if not isinstance(record, Chunk):
        raise ValueError(f'no chunk at offset {chunk_index.chunk_start_offset} (index is wrong)')
    return _decompressed_records(record)


def _split_index(path):
    m = re.search(r'_(\d+)\.mcap$', path.name)
    return (int(m.group(1)) if m else -1, path.name)


def _describe(exc):
    name = exc.__class__.__name__
    text = str(exc)
    if name == 'EndOfFile' or isinstance(exc, (EOFError, struct.error)):
        return 'unexpected end of file (truncated)'
    if name == 'CRCValidationError':
        return f'checksum mismatch ({text})'
    if name == 'InvalidMagic':
        return 'not an MCAP file (bad magic bytes)'
    return f'{name}: {text}' if text else name


def read_log(path, topics=None, remap=None):
    """Return (list of RawMessage in log-time order, ReadReport) for a log path."""
    reader = LogReader(path, topics=topics, remap=remap)
    messages = list(reader)
    return messages, reader.report


# -- decoding -----------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def message_class(type_name):
    """Return the Python message class for ``pkg/msg/Type`` (imports ``pkg.msg``)."""
    package, sub, short = _split_type(type_name)
    module = importlib.import_module(f'{package}.{sub}')
    try:
        return getattr(module, short)
    except AttributeError:
        raise ValueError(f'{package}.{sub} has no type {short}') from None


def decode(type_name, data):
    """Deserialize CDR bytes into a message object (rclpy.serialization)."""
    from rclpy.serialization import deserialize_message
    return deserialize_message(bytes(data), message_class(type_name))


def decode_batch(data):
    """Return (channel names, rows) of CDR bytes of a batch ``std_msgs/msg/Float64MultiArray``."""
    return read_batch(decode('std_msgs/msg/Float64MultiArray', data))
