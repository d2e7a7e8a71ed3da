"""
The recorder's loss accounting without a ROS graph: stream continuity, a failed disk, the counts.

The continuity check reads serialized batches as the recorder receives them; the failed writes
are real OSErrors (an output stream that refuses bytes after a budget, as a full disk does).
"""

import errno
from pathlib import Path

import numpy as np
import pytest

from gear_twin.core import streams
from gear_twin.io.bag import McapLogWriter, read_log
from gear_twin.io.bag.losses import Continuity, COUNTS_KEY, counts_text, describe_counts, \
    recorder_counts, TopicCounts
from gear_twin.io.bag.writer import LogWriteError

serialization = pytest.importorskip('rclpy.serialization')
batch = pytest.importorskip('gear_twin.io.batch')
from std_msgs.msg import String  # noqa: E402

SPP = 4


def state_batch(first_sample, rows=8, spp=SPP):
    """Return the CDR bytes of a STATE batch of ``rows`` samples from sample ``first_sample``."""
    data = np.zeros((rows, len(streams.STATE)))
    data[:, streams.STATE['cycle']] = (first_sample + np.arange(rows)) / spp
    data[:, streams.STATE['t']] = data[:, streams.STATE['cycle']]
    return serialization.serialize_message(batch.batch_message(streams.STATE.channels, data))


def test_continuity_counts_each_gap_and_the_batches_it_lost():
    c = Continuity()
    topic = '/a/' + streams.STATE_TOPIC
    sent = [k for k in range(30) if k not in (5, 6, 7, 20)]
    found = [c.check(streams.STATE_TOPIC, topic, state_batch(8 * k)) for k in sent]
    assert sum(g for g, _ in found) == 2
    assert sum(lost for _, lost in found) == 4
    # another topic of the same stream is followed on its own
    assert c.check(streams.STATE_TOPIC, '/b/' + streams.STATE_TOPIC, state_batch(0)) == (0, 0)


def test_continuity_takes_a_change_of_sample_step_and_flags_a_repeat():
    c = Continuity()
    topic = streams.resolve(streams.STATE_TOPIC)
    assert c.check(streams.STATE_TOPIC, topic, state_batch(0, spp=4)) == (0, 0)
    # 8 samples at 1/4 end at cycle 1.75; the next epoch samples at 1/8 from cycle 2
    assert c.check(streams.STATE_TOPIC, topic, state_batch(16, spp=8)) == (0, 0)
    assert c.check(streams.STATE_TOPIC, topic, state_batch(16, spp=8)) == (1, 0)


def test_continuity_of_the_params_epoch_and_foreign_bytes():
    c = Continuity()
    topic = streams.resolve(streams.PARAMS_TOPIC)

    def params(epoch):
        return serialization.serialize_message(String(data=f'{{"epoch": {epoch}}}'))
    assert [c.check(streams.PARAMS_TOPIC, topic, params(e)) for e in (0, 0, 1, 4)] == \
        [(0, 0), (0, 0), (0, 0), (1, 2)]
    nested = serialization.serialize_message(String(data='[' * 100000))
    assert c.check(streams.PARAMS_TOPIC, topic, nested) == (0, 0)
    assert c.check(streams.STATE_TOPIC, '/x', b'\x00\x01\x00\x00garbage') == (0, 0)


def test_continuity_of_the_regime_status_sequence():
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    c = Continuity()
    topic = streams.resolve(streams.REGIME_TOPIC)

    def status(sequence):
        values = [KeyValue(key='regime', value='periodic')]
        if sequence is not None:
            values.append(KeyValue(key='sequence', value=str(sequence)))
        return serialization.serialize_message(DiagnosticStatus(values=values))
    assert not c.follows(topic)
    assert c.check(streams.REGIME_TOPIC, topic, status(None)) == (0, 0)
    assert not c.follows(topic)                  # a foreign status: nothing known
    # 7 then 8: the first received sets the start (history before it is not owed); 11: 9 and
    # 10 lost; 1: a restarted monitor
    assert [c.check(streams.REGIME_TOPIC, topic, status(k)) for k in (7, 8, 11, 1, 2)] == \
        [(0, 0), (0, 0), (1, 2), (0, 0), (0, 0)]
    assert c.follows(topic)


class _FullDisk:
    """A binary stream that takes ``budget`` bytes, then raises ENOSPC as a full disk does."""

    def __init__(self, stream, budget):
        self._stream, self._budget = stream, budget

    def write(self, data):
        if len(data) > self._budget:
            raise OSError(errno.ENOSPC, 'No space left on device')
        self._budget -= len(data)
        return self._stream.write(data)

    def __getattr__(self, name):
        return getattr(self._stream, name)


@pytest.mark.parametrize('budget', [1000, 60000])
def test_a_full_disk_ends_the_file_readably_with_its_counts(tmp_path, budget):
    bag = tmp_path / 'bag'
    w = McapLogWriter(bag, flush_interval_s=0.0)
    w.add_topic('/gear/state', streams.BATCH_TYPE)
    w.flush()
    full = _FullDisk(w._stream, budget)
    w._stream = full
    w._writer._Writer__stream = full       # the stream mcap's writer writes to
    written = 0
    with pytest.raises(LogWriteError, match='No space left on device'):
        for k in range(1000):
            w.write('/gear/state', state_batch(8 * k))
            written += 1
    assert w.error == 'No space left on device'
    with pytest.raises(LogWriteError):
        w.write('/gear/state', state_batch(0))
    w.flush()                                  # nothing to do, no second error
    counts = {'/gear/state': TopicCounts(received=written + 1, written=w.message_count)}
    w.custom_data[COUNTS_KEY] = counts_text(counts, w.error)
    assert w.close() == [bag / 'bag_0.mcap']
    assert not any(p.name.endswith('.reserve') for p in tmp_path.rglob('*'))
    got, report = read_log(bag)
    assert report.ok, str(report)
    assert len(got) == w.message_count == w.topic_counts()['/gear/state'] <= written
    highlevel = pytest.importorskip('rosbags.highlevel')
    with highlevel.AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == len(got)
    stored = recorder_counts(bag)
    assert stored['error'] == 'No space left on device'
    assert stored['topics']['/gear/state']['written'] == len(got)
    assert 'writing stopped: No space left on device' in describe_counts(stored)


def test_counts_are_read_from_a_bare_file_and_from_a_file_cut_short(tmp_path):
    path = tmp_path / 'x.mcap'
    with McapLogWriter(path) as w:
        w.add_topic('/gear/state', streams.BATCH_TYPE)
        w.write('/gear/state', state_batch(0))
        w.custom_data[COUNTS_KEY] = counts_text({'/gear/state': TopicCounts(2, 1, 1, 1)})
    stored = recorder_counts(path)
    assert stored['total'] == {'received': 2, 'written': 1, 'lost': 1, 'gaps': 1}
    assert '/gear/state' in describe_counts(stored)
    assert recorder_counts(Path(tmp_path / 'none.mcap')) is None
    plain = tmp_path / 'plain.mcap'
    with McapLogWriter(plain) as w:
        w.add_topic('/gear/state', streams.BATCH_TYPE)
    assert recorder_counts(plain) is None
    assert describe_counts(None) == 'recorder counts: none stored'


def bag_with_counts(path, counts):
    """Write a rosbag2 directory ``path``: one state batch and the given TopicCounts stored."""
    with McapLogWriter(path) as w:
        w.add_topic('/gear/state', streams.BATCH_TYPE)
        w.write('/gear/state', state_batch(0))
        w.custom_data[COUNTS_KEY] = counts_text({'/gear/state': counts})
    return path


def test_reindex_keeps_the_recorder_counts(tmp_path):
    from gear_twin.io.bag.reindex import reindex
    bag = bag_with_counts(tmp_path / 'bag', TopicCounts(3, 1, 2, 1))
    reindex(bag)
    assert recorder_counts(bag)['topics']['/gear/state']['lost'] == 2


@pytest.mark.parametrize('text', ['[' * 100_000 + ']' * 100_000, '{"topics": {"/a": 3}}',
                                  '{"shed": [1]}', '{"total": []}', 'not json'])
def test_foreign_counts_in_a_recording_read_as_none_stored(tmp_path, text):
    path = tmp_path / 'x.mcap'
    with McapLogWriter(path) as w:
        w.add_topic('/gear/state', streams.BATCH_TYPE)
        w.custom_data[COUNTS_KEY] = text
    assert recorder_counts(path) is None


def test_replay_and_reindex_print_the_stored_counts(tmp_path):
    import subprocess
    import sys
    bag = bag_with_counts(tmp_path / 'bag', TopicCounts(5, 3, 2, 1))
    gear_twin = Path(sys.executable).with_name('gear-twin')
    for command in (['replay', str(bag)], ['reindex', str(bag)]):
        proc = subprocess.run([str(gear_twin), *command], capture_output=True, text=True,
                              timeout=120)
        assert 'Traceback' not in proc.stderr, proc.stderr
        assert ('recorder counts: 5 received, 3 written, 2 lost in 1 gap(s) on /gear/state'
                in proc.stdout), (command, proc.stdout, proc.stderr)
