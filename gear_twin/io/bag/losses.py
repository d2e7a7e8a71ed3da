"""
What a recording lacks: the stream continuity a recorder checks, and the counts it stores.

``Continuity`` follows every batch stream whose layout has a ``cycle`` channel
(``streams.BATCH_LAYOUTS``: state, poincare, displacement) topic by topic, from the serialized
messages as they arrive: a batch whose first cycle does not follow the last one of the batch
before it by one sample step is a *gap* (one or more lost batches, or a batch out of order), the
same test an independent reader of the file makes. ``epoch`` (/gear/params) and the regime
status's ``sequence`` (/gear/regime) must not skip either. The recorder stores its counts in
the recording (``COUNTS_KEY`` in the rosbag2 metadata's ``custom_data``: every file's
``rosbag2`` metadata record and metadata.yaml); ``recorder_counts`` reads them back and
``describe_counts`` says them in one line.
"""

from dataclasses import asdict, dataclass
import json
import math
import os
from pathlib import Path
from typing import Dict, Optional, Union

import yaml

from ...core import streams
from ..batch import read_batch

CYCLE = 'cycle'
"""The forcing-cycle channel of the batch layouts (``streams.STATE`` ...)."""
EPOCH = 'epoch'
SEQUENCE = 'sequence'
"""The regime status's number on /gear/regime (``streams.RegimeStatus.sequence``)."""
"""The parameter epoch: a field of /gear/params (and a channel where a layout has one)."""
COUNTS_KEY = 'gear_twin.recorder'
"""The ``custom_data`` key of the recorder's counts (JSON)."""
CONTINUITY_STREAMS = tuple(name for name, layout in streams.BATCH_LAYOUTS.items()
                           if CYCLE in layout.channels)
"""The batch streams checked for gaps: those whose layout has a ``cycle`` channel."""
STEP_RTOL = 1e-6
"""Relative tolerance on the cycle step (cycles are step_index / steps_per_period)."""
MAX_CHECKED_BYTES = 1 << 20
"""Longest /gear/params or /gear/regime message read for its epoch or sequence (the sim's
params are about 1.5 kB, a regime status under 1 kB)."""
MAX_COUNTS_CHARS = 1 << 22
"""The longest stored counts text read (4 Mi characters: thousands of topics)."""


@dataclass
class TopicCounts:
    """
    One recorded topic's counts (messages).

    ``received``: delivered to the recorder; ``written``: in the files; ``lost``: missing from
    the recording (published but never received, as the stream's continuity or DDS tells, plus
    received but not written); ``gaps``: discontinuities in the recorded stream (what a reader
    of the file finds); ``shed``: the recorder stopped subscribing on purpose (overload).
    """

    received: int = 0
    written: int = 0
    lost: int = 0
    gaps: int = 0
    shed: bool = False


def _store():
    from rosbags.typesys import get_typestore, Stores
    global _STORE
    if _STORE is None:
        _STORE = get_typestore(Stores.ROS2_JAZZY)
    return _STORE


_STORE = None


class Continuity:
    """
    Check the continuity of recorded streams from their CDR bytes; ``check`` returns the loss.

    Batches are read with rosbags' CDR deserialiser (one numpy view, no copy of the rows);
    only the first two and the last cycle of each batch are looked at. A batch that is not
    the stock batch type, has no ``cycle`` channel or fewer than one row is not checked.
    """

    def __init__(self):
        self._last = {}          # topic -> (last cycle, sample step in cycles or None)
        self._epochs = {}        # params topic -> last epoch
        self._sequences = {}     # regime topic -> last status sequence

    def follows(self, topic: str) -> bool:
        """Return whether ``topic``'s continuity is known (a checkable message arrived)."""
        return topic in self._last or topic in self._epochs or topic in self._sequences

    def check(self, stream: str, topic: str, data: bytes) -> tuple:
        """
        Return (gaps, lost messages) that the message ``data`` on ``topic`` reveals.

        ``stream``: the topic's stream name (``streams.stream_name``): a batch stream of
        CONTINUITY_STREAMS, streams.PARAMS_TOPIC (its epoch) or streams.REGIME_TOPIC (the
        status's sequence), else nothing is checked.
        """
        if stream == streams.PARAMS_TOPIC:
            return self._params(topic, data)
        if stream == streams.REGIME_TOPIC:
            return self._regime(topic, data)
        if stream not in CONTINUITY_STREAMS:
            return 0, 0
        try:
            channels, rows = read_batch(_store().deserialize_cdr(data, streams.BATCH_TYPE))
            column = channels.index(CYCLE)
        except Exception:   # noqa: B902 - any foreign bytes or layout: nothing to check
            return 0, 0
        n = rows.shape[0]
        if n == 0:
            return 0, 0
        first, last = float(rows[0, column]), float(rows[-1, column])
        step = float(rows[1, column] - rows[0, column]) if n > 1 else None
        step = step if step is not None and step > 0 and math.isfinite(step) else None
        previous = self._last.get(topic)
        if step is None and previous is not None:
            step = previous[1]
        if step is None and stream == streams.POINCARE_TOPIC:
            step = 1.0                         # one section sample per forcing cycle
        self._last[topic] = (last, step)
        if previous is None or not math.isfinite(first):
            return 0, 0
        before, before_step = previous
        expected = max(s for s in (step, before_step, 0.0) if s is not None)
        if not expected:
            return 0, 0
        delta = first - before
        if abs(delta - expected) <= STEP_RTOL * expected or (
                step != before_step and 0 < delta <= expected * (1 + STEP_RTOL)):
            return 0, 0                        # continuous (across a change of step too)
        if not delta > 0:
            return 1, 0                        # backwards or repeated: out of order
        missing = round(delta / expected) - 1
        return 1, max(1, math.ceil(missing / n)) if missing > 0 else 1

    def _params(self, topic, data):
        if len(data) > MAX_CHECKED_BYTES:
            return 0, 0
        try:
            info = json.loads(_store().deserialize_cdr(data, 'std_msgs/msg/String').data)
            epoch = info.get(EPOCH)
        except (Exception, RecursionError):   # noqa: B902 - foreign text: nothing to check
            return 0, 0
        if isinstance(epoch, bool) or not isinstance(epoch, int):
            return 0, 0
        before = self._epochs.get(topic)
        self._epochs[topic] = epoch
        if before is None or epoch in (before, before + 1):
            return 0, 0
        return 1, max(0, epoch - before - 1)

    def _regime(self, topic, data):
        if len(data) > MAX_CHECKED_BYTES:
            return 0, 0
        try:
            status = _store().deserialize_cdr(data, streams.TOPIC_TYPES[streams.REGIME_TOPIC])
            sequence = int(next(kv.value for kv in status.values if kv.key == SEQUENCE))
        except Exception:   # noqa: B902 - foreign bytes or no sequence: nothing to check
            return 0, 0
        before = self._sequences.get(topic)
        self._sequences[topic] = sequence
        if before is None or sequence <= before + 1:
            return 0, 0                        # continuous, repeated, or a restarted monitor
        return 1, sequence - before - 1


def counts_text(topics: Dict[str, TopicCounts], error: Optional[str] = None) -> str:
    """Return the JSON stored under COUNTS_KEY: per-topic counts, totals and the write error."""
    total = {k: sum(getattr(c, k) for c in topics.values())
             for k in ('received', 'written', 'lost', 'gaps')}
    return json.dumps({'topics': {t: asdict(c) for t, c in sorted(topics.items())},
                       'total': total, 'shed': sorted(t for t, c in topics.items() if c.shed),
                       'error': error}, sort_keys=True)


def recorder_counts(path: Union[str, os.PathLike]) -> Optional[dict]:
    """
    Return the recorder's counts stored in the recording at ``path`` (None: none stored).

    A dict: ``topics`` (topic -> TopicCounts fields), ``total`` (received, written, lost,
    gaps), ``shed`` (topics), ``error`` (why writing stopped, or None). Read from
    metadata.yaml's custom_data in a rosbag2 directory, else from the ``rosbag2`` metadata
    record of the last file that has one (a bare file, or a directory without metadata.yaml).
    """
    path = Path(path)
    if path.is_dir() and (path / 'metadata.yaml').exists():
        try:
            info = yaml.safe_load((path / 'metadata.yaml').read_text(encoding='utf-8'))
            text = info['rosbag2_bagfile_information'].get('custom_data', {}).get(COUNTS_KEY)
            if text:
                return _parse_counts(text)
        except (OSError, ValueError, KeyError, TypeError, AttributeError, yaml.YAMLError):
            pass
    files = sorted(path.glob('*.mcap')) if path.is_dir() else [path]
    for f in reversed(files):
        text = _metadata_counts(f)
        if text:
            return _parse_counts(text)
    return None


def _parse_counts(text):
    """Return the counts in a stored JSON ``text``, or None where it is not the recorder's."""
    try:
        counts = streams.load_json_object(text, max_chars=MAX_COUNTS_CHARS)
    except ValueError:
        return None
    topics, total, shed = counts.get('topics', {}), counts.get('total', {}), counts.get('shed', [])
    if not (isinstance(topics, dict) and all(isinstance(c, dict) for c in topics.values())
            and isinstance(total, dict) and isinstance(shed, list)
            and all(isinstance(t, str) for t in shed)):
        return None
    return counts


def _metadata_counts(path):
    """Return the COUNTS_KEY text of the last ``rosbag2`` metadata record in ``path``."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap.records import Metadata
    from mcap.stream_reader import StreamReader
    found = None
    try:
        with open(path, 'rb') as f:
            try:
                records = list(make_reader(f).iter_metadata())
            except (McapError, ValueError, EOFError, AssertionError, KeyError):
                f.seek(0)
                records = [r for r in _records(StreamReader(f, skip_magic=False))
                           if isinstance(r, Metadata)]
    except OSError:
        return None
    for record in records:
        if record.name == 'rosbag2':
            try:
                info = yaml.safe_load(record.metadata.get('serialized_metadata', ''))
                found = info.get('custom_data', {}).get(COUNTS_KEY) or found
            except (yaml.YAMLError, AttributeError):
                continue
    return found


def _records(reader):
    """Yield the records of a stream up to the first that does not read (a cut file)."""
    try:
        yield from reader.records
    except Exception:   # noqa: B902 - a damaged tail raises anything in mcap's reader
        return


def describe_counts(counts: Optional[dict]) -> str:
    """Return one line about the recorder's counts (``recorder_counts``)."""
    if counts is None:
        return 'recorder counts: none stored'
    total = counts.get('total', {})
    line = (f"recorder counts: {total.get('received', 0)} received, "
            f"{total.get('written', 0)} written, {total.get('lost', 0)} lost in "
            f"{total.get('gaps', 0)} gap(s)")
    lossy = sorted(t for t, c in counts.get('topics', {}).items() if c.get('lost'))
    if lossy:
        line += ' on ' + ', '.join(lossy)
    if counts.get('shed'):
        line += '; shed under overload: ' + ', '.join(counts['shed'])
    if counts.get('error'):
        line += f"; writing stopped: {counts['error']}"
    return line
