"""
The recorder's writer policy: MCAP files as rosbag2's MCAP storage writes them, split and flushed.

``McapLogWriter`` takes CDR bytes as they came off the wire (no decode / re-encode) and writes
profile ``ros2``, schema encoding ``ros2msg`` with the full definition text
(``rostypes.message_definition``), message encoding ``cdr``, channel metadata
``offered_qos_profiles`` (rosbag2 metadata version 9 YAML) and ``topic_type_hash`` (RIHS01), log
and publish times in ns since the Unix epoch, zstd chunks, chunk CRCs, summary and indexes on
close, and a ``rosbag2`` metadata record. Chunks are closed and the file flushed every
``flush_interval_s``, so a killed writer loses at most that much.

Layout: ``PATH.mcap`` is one bare file (``PATH_0.mcap``, ``PATH_1.mcap``, ... when split); any
other ``PATH`` is a rosbag2 directory ``PATH/metadata.yaml`` + ``PATH/<name>_0.mcap``, ...
(metadata.yaml rewritten at every split and on close), which ``ros2 bag info/play`` accept.

A write that fails (``OSError``: disk full, I/O error) ends the file where the last good flush
left it: the file is cut back to that point and closed with a footer (no summary; readers
scan it, rosbags included), metadata.yaml says what it holds, and ``LogWriteError`` names the
cause; the writer then refuses further writes. ``custom_data`` (text -> text) goes into the
``rosbag2`` metadata record of every file and into metadata.yaml's ``custom_data``.

Own code over ``mcap.writer.Writer`` (which writes one file and flushes only on ``finish``):
no Python library splits, flushes on a timer or writes rosbag2's metadata.yaml.
"""

import copy
from dataclasses import dataclass, field
import os
from pathlib import Path
import time
from typing import Dict, Iterable, List, Optional

from mcap.data_stream import RecordBuilder
from mcap.records import Channel, DataEnd, Footer, Metadata, Schema
from mcap.writer import CompressionType, Writer
import yaml

from ... import __version__
from .rostypes import message_definition, qos_dict, qos_yaml
from .rostypes import type_hash as installed_type_hash

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
STORAGE_IDENTIFIER = 'mcap'
METADATA_VERSION = 9
LIBRARY = f'gear_twin {__version__} (mcap python writer)'
DEFAULT_CHUNK_SIZE = 768 * 1024
"""Uncompressed chunk size at which a chunk is closed (rosbag2_storage_mcap's default)."""
DEFAULT_FLUSH_INTERVAL_S = 1.0
_MAGIC = b'\x89MCAP0\r\n'
RESERVE_BYTES = 64 * 1024
"""Disk space held in ``.<name>.reserve`` beside the files while writing; given up when a write
fails, so that the file's end and metadata.yaml still fit on a full disk."""


class LogWriteError(OSError):
    """The recording could not be written (disk full, I/O error); the file ends before it."""


@dataclass
class _Topic:
    name: str
    type_name: str
    qos: list
    type_hash: str
    definition: str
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
    ``name``: the stem of a directory's files (``<name>_0.mcap``; default: the directory's name).
    """

    def __init__(self, path, *, rosbag2=None, chunk_size=DEFAULT_CHUNK_SIZE,
                 flush_interval_s=DEFAULT_FLUSH_INTERVAL_S, split_size_bytes=0,
                 split_duration_s=0.0, compression='zstd', fsync=False, clock_ns=time.time_ns,
                 name=None):
        path = Path(path)
        self._name = name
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
        self.error = None
        """Why the recording cannot be written (text), None while it can."""
        self.custom_data = {}
        """Text -> text, written into every file's rosbag2 metadata and metadata.yaml."""
        self._pending = 0
        self._reserve = (path if self._bag_dir else path.parent) / f'.{path.stem}.reserve'
        self._open_file()
        self._reserve.write_bytes(bytes(RESERVE_BYTES))

    # -- public
    @property
    def files(self) -> List[Path]:
        """Paths of the MCAP files written so far (the last one is open until ``close``)."""
        return [f.path for f in self._files]

    @property
    def message_count(self) -> int:
        return sum(f.count for f in self._files)

    @property
    def bytes_written(self) -> int:
        """Bytes handed to the files so far (closed chunks; the open chunk is not counted)."""
        done = sum(f.path.stat().st_size for f in self._files[:-1] if f.path.exists())
        return done + (self._stream.tell() if self._stream is not None else 0)

    def add_topic(self, topic: str, type_name: str, qos_profiles: Iterable = (),
                  definition: Optional[str] = None, type_hash: Optional[str] = None) -> None:
        """
        Declare a topic of ``type_name`` (``pkg/msg/Type``); ``qos_profiles``: the publishers'.

        ``definition`` / ``type_hash``: the schema text and RIHS01 hash to store (default: the
        installed type's, ``rostypes``); a rewrite of a recording passes the recorded ones.
        Re-declaring a topic with the same type is a no-op; another type is a ValueError.
        """
        known = self._topics.get(topic)
        if known is not None:
            if known.type_name != type_name:
                raise ValueError(f'topic {topic} is {known.type_name}, not {type_name}')
            return
        self._topics[topic] = _Topic(
            topic, type_name, [qos_dict(p) for p in qos_profiles],
            installed_type_hash(type_name) if type_hash is None else type_hash,
            message_definition(type_name) if definition is None else definition)
        if self._writer is not None:
            self._register(self._topics[topic])

    def write(self, topic: str, data: bytes, log_time_ns: Optional[int] = None,
              publish_time_ns: Optional[int] = None, sequence: int = 0) -> None:
        """
        Append one serialized (CDR) message; times in ns (log time defaults to the clock).

        LogWriteError when the file cannot be written (this time or before).
        """
        if self._closed:
            raise ValueError('write on a closed McapLogWriter')
        info = self._topics.get(topic)
        if info is None:
            raise KeyError(f'unknown topic {topic!r}: call add_topic first')
        if self.error is not None:
            raise LogWriteError(f'cannot write: {self.error}')
        t = self._clock_ns() if log_time_ns is None else int(log_time_ns)
        try:
            if self._split_due(t):
                self._next_file()
            channel = self._channels[topic]
            self._writer.add_message(channel, log_time=t, data=data,
                                     publish_time=t if publish_time_ns is None
                                     else int(publish_time_ns), sequence=int(sequence))
            info.count += 1
            self._files[-1].add(topic, t)
            self._pending += len(data)
            if time.monotonic() - self._last_flush >= self._flush_interval:
                self._flush()
        except OSError as exc:
            raise self._fail(exc) from None

    def flush(self) -> None:
        """
        Close the open chunk and flush the file: everything written so far survives a kill.

        LogWriteError when the file cannot be written (it then ends at the last good flush).
        """
        if self._writer is None or self.error is not None:
            return
        try:
            self._flush()
        except OSError as exc:
            raise self._fail(exc) from None

    @property
    def pending_bytes(self) -> int:
        """Message bytes taken since the last flush (the open chunk): lost by a kill -9."""
        return self._pending

    def topic_counts(self) -> Dict[str, int]:
        """Return {topic: messages in the files} (after a failed write: what the files hold)."""
        return {t.name: t.count for t in self._topics.values()}

    def _flush(self):
        self._writer.flush()
        if self._fsync:
            os.fsync(self._stream.fileno())
        self._last_flush = time.monotonic()
        self._mark_good()

    def _mark_good(self):
        """Remember the end of the last complete record and the counts up to it."""
        self._good = (self._stream.tell(), copy.deepcopy(self._files[-1]),
                      {t.name: t.count for t in self._topics.values()})
        self._pending = 0

    def split(self) -> None:
        """Close the current file (summary, indexes) and go on in the next one, as rosbag2 does."""
        if self._closed:
            raise ValueError('split on a closed McapLogWriter')
        if self.error is not None:
            raise LogWriteError(f'cannot write: {self.error}')
        if self._files[-1].count:
            try:
                self._next_file()
            except OSError as exc:
                raise self._fail(exc) from None

    def close(self) -> List[Path]:
        """
        Finish the file (summary, indexes, metadata); write metadata.yaml. Returns the files.

        After a failed write (``error``) the file was already ended; only metadata.yaml is
        written again (best effort). A failure here ends the file the same way and raises
        LogWriteError once; a second ``close`` does nothing.
        """
        if not self._closed:
            self._closed = True
            try:
                if self.error is not None:
                    self._write_metadata_best_effort()
                else:
                    try:
                        self._close_file()
                    except OSError as exc:
                        raise self._fail(exc) from None
            finally:
                self._release_reserve()
        return self.files

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- files
    def _file_path(self, index):
        if self._bag_dir:
            return self.directory / f'{self._name or self.directory.name}_{index}.mcap'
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
        self._good = (0, _FileStats(path), {t.name: t.count for t in self._topics.values()})
        for info in self._topics.values():
            self._register(info)
        self._last_flush = time.monotonic()
        self._writer.flush()
        self._mark_good()

    def _register(self, info):
        schema = self._schemas.get(info.type_name)
        if schema is None:
            schema = self._writer.register_schema(
                name=info.type_name, encoding=SCHEMA_ENCODING,
                data=info.definition.encode())
            self._schemas[info.type_name] = schema
        self._channels[info.name] = self._writer.register_channel(
            topic=info.name, message_encoding=MESSAGE_ENCODING, schema_id=schema,
            metadata=self._channel_metadata(info))

    @staticmethod
    def _channel_metadata(info):
        return {'offered_qos_profiles': qos_yaml(info.qos), 'topic_type_hash': info.type_hash}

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
        self._writer.add_metadata('rosbag2', self._metadata_record())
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
            'custom_data': {str(k): str(v) for k, v in self.custom_data.items()},
            'ros_distro': os.environ.get('ROS_DISTRO') or 'jazzy',
        }

    def _metadata_record(self):
        return {'serialized_metadata': yaml.safe_dump(self._bag_metadata(), sort_keys=False)}

    def _fail(self, exc):
        """
        End the file at the last good flush after ``exc`` (an OSError); return LogWriteError.

        The file is cut back to the end of its last complete record, the ``rosbag2`` metadata
        record (when it fits), a DataEnd and a footer without summary are appended, and the
        counts go back to what the file holds. The broken stream is closed without writing
        what it still buffers (its descriptor now points at /dev/null).
        """
        self.error = exc.strerror or str(exc)
        if self._stream is not None:
            good, stats, counts = self._good
            self._files[-1] = stats
            for name, count in counts.items():
                self._topics[name].count = count
            fd = self._stream.fileno()
            # a file that never got its header is removed, not left empty
            tails = [self._tail(True), self._tail(False), b''] if good else [b'']
            self._release_reserve()
            for tail in tails:
                try:
                    os.ftruncate(fd, good)
                    if os.pwrite(fd, tail, good) == len(tail):
                        break
                except OSError:
                    continue
            null = os.open(os.devnull, os.O_WRONLY)
            try:
                os.dup2(null, fd)
            finally:
                os.close(null)
            try:
                self._stream.close()
            except (OSError, ValueError):
                pass
            self._writer = self._stream = None
            if not good:
                self._files.pop().path.unlink(missing_ok=True)
        self._pending = 0
        self._write_metadata_best_effort()
        return LogWriteError(exc.errno, f'cannot write {self.path}: {self.error}')

    def _tail(self, with_metadata):
        """
        Return the records that end a cut file.

        Schemas and channels again (a file cut before its first message has them nowhere
        else), [the rosbag2 metadata,] DataEnd, a footer without summary, the magic.
        """
        builder = RecordBuilder()
        for info in self._topics.values():
            if info.name in self._channels:
                schema = self._schemas[info.type_name]
                Schema(id=schema, name=info.type_name, encoding=SCHEMA_ENCODING,
                       data=info.definition.encode()).write(builder)
                Channel(id=self._channels[info.name], topic=info.name,
                        message_encoding=MESSAGE_ENCODING, schema_id=schema,
                        metadata=self._channel_metadata(info)).write(builder)
        if with_metadata:
            Metadata(name='rosbag2', metadata=self._metadata_record()).write(builder)
        DataEnd(data_section_crc=0).write(builder)
        Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
        return builder.end() + _MAGIC

    def _release_reserve(self):
        try:
            self._reserve.unlink(missing_ok=True)
        except OSError:
            pass

    def _write_metadata_best_effort(self):
        if self._bag_dir:
            try:
                self._write_metadata_yaml()
            except OSError:
                pass

    def _write_metadata_yaml(self):
        text = yaml.safe_dump({'rosbag2_bagfile_information': self._bag_metadata()},
                              sort_keys=False, default_flow_style=False)
        tmp = self.directory / 'metadata.yaml.tmp'
        tmp.write_text(text, encoding='utf-8')
        tmp.replace(self.directory / 'metadata.yaml')
