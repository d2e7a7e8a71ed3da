"""
Repair a recording, as ``ros2 bag reindex`` does: rewrite what is readable, indexed and finished.

A file cut by kill -9 (or truncated, or with a damaged chunk) is readable by ``LogReader``'s
recovery scan only; other readers (rosbags, for one) need the summary, the chunk index and
metadata.yaml. ``reindex`` reads every readable message and writes it again with
``McapLogWriter``: same topics, recorded definitions, QoS, type hashes, log and publish times and
sequence numbers, and the recorder's counts (``losses.recorder_counts``); a rosbag2 directory
keeps one file per input file, under the writer's names.
Own code: rosbag2_py (behind ``ros2 bag reindex``) is not on PyPI, and no maintained Python
library rewrites an unfinished MCAP (mcapfixindex has a single 0.1.0 release).
"""

import json
import os
from pathlib import Path
import shutil
from typing import Optional, Union

import yaml

from .losses import COUNTS_KEY, recorder_counts
from .reader import LogReader, LogReadError, ReadReport
from .writer import McapLogWriter

_WRITE_OPTIONS = dict(flush_interval_s=1e9)
"""A rewrite needs no timed flushes (the original's chunking is not kept)."""


def reindex(path: Union[str, os.PathLike],
            output: Optional[Union[str, os.PathLike]] = None) -> ReadReport:
    """
    Rewrite the log at ``path`` with summary, index and metadata.yaml; return the ReadReport.

    ``output``: where to write (a bare ``.mcap`` file or a rosbag2 directory, which must not
    exist or be empty); default: replace ``path`` (the rewrite is written beside it first, then
    moved over the original files, so an interrupted reindex leaves the original). The report
    says what was unreadable and is therefore not in the rewrite. LogReadError for no log.
    """
    path = Path(path)
    reader = LogReader(path)
    files = [Path(f) for f in reader.report.files]
    in_place = output is None
    bag_dir = path.is_dir()
    if in_place:
        target = path.with_name(f'.{path.name}.reindex{"" if bag_dir else ".mcap"}')
        _remove(target)
    else:
        target = Path(output)
        if target.exists() and not (target.is_dir() and bag_dir and not any(target.iterdir())):
            raise ValueError(f'{target}: exists (give a new path, or an empty directory for a '
                             f'rosbag2 directory)')
    counts = recorder_counts(path)
    writer = McapLogWriter(target, rosbag2=bag_dir,
                           name=path.name if bag_dir else None, **_WRITE_OPTIONS)
    if counts is not None:                    # the recorder's account stays with the data
        writer.custom_data[COUNTS_KEY] = json.dumps(counts, sort_keys=True)
    try:
        try:
            metadata, schemas = reader.channel_metadata(), reader.schemas()
            for topic, type_name in reader.topics_and_types().items():
                _declare(writer, topic, type_name, schemas[topic], metadata.get(topic, {}))
            current = None
            for source, msg in reader.messages_by_file():
                if bag_dir and current is not None and source != current:
                    writer.split()
                current = source
                writer.write(msg.topic, msg.data, msg.log_time_ns, msg.publish_time_ns,
                             msg.sequence)
        finally:
            written = writer.close()
    except BaseException:
        if in_place:                          # the original stays; no half rewrite beside it
            _remove(target)
        raise
    report = reader.report
    if in_place:
        if not report.messages and not report.ok:
            _remove(target)
            raise LogReadError(f'{path}: nothing readable to rewrite, left as it is: '
                               f'{report.problem_lines()[-1]}')
        _replace(path, target, files, written, bag_dir)
    return report


def _remove(target):
    if target.is_dir():
        shutil.rmtree(target)
    elif target.exists():
        target.unlink()


def _declare(writer, topic, type_name, schema, metadata):
    """Declare ``topic`` with its recorded definition, QoS and type hash (installed if none)."""
    try:
        profiles = yaml.safe_load(metadata.get('offered_qos_profiles') or '[]')
    except yaml.YAMLError:
        profiles = []
    profiles = [p for p in profiles if isinstance(p, dict)] if isinstance(profiles, list) else []
    writer.add_topic(topic, type_name, profiles,
                     definition=schema.data.decode('utf-8', 'replace')
                     if schema is not None and schema.data else None,
                     type_hash=metadata.get('topic_type_hash') or None)


def _replace(path, target, originals, written, bag_dir):
    """Move the rewrite over the original: new files first, then drop the ones not rewritten."""
    if not bag_dir:
        os.replace(target, path)
        return
    names = set()
    for f in written:
        os.replace(f, path / f.name)
        names.add(f.name)
    os.replace(target / 'metadata.yaml', path / 'metadata.yaml')
    for f in originals:
        if f.name not in names and f.parent == path:
            f.unlink()
    shutil.rmtree(target)
