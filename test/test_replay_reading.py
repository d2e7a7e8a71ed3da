"""
The replay's reading shortcuts give what the general readers give.

The indexed MCAP reader yields mcap's ``iter_messages`` messages in its order (ties included,
chunks overlapping in time); a batch decodes to rosbags' numbers, and a damaged one is
decoded only where rosbags decodes it; the stream-start pre-pass that stops early finds the
starts a read of the whole log finds.
"""

import glob
import json
import os
import random

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from std_msgs.msg import String

from gear_twin.core import streams
from gear_twin.core.presets import preset
from gear_twin.io.bag import decoding, LogReader, McapLogWriter, reader
from gear_twin.io.batch import batch_message, read_batch
from gear_twin.offline import reanalyse

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BAGS = sorted(glob.glob(os.path.join(ROOT, 'bags', '*')))


def overlapping_log(path, seed=3):
    """Write an MCAP whose chunks overlap in log time, with many equal log times; return it."""
    rng = random.Random(seed)
    with open(path, 'wb') as f:
        w = Writer(f, chunk_size=700, compression=CompressionType.ZSTD)
        w.start()
        schema = w.register_schema('s', 'ros2msg', b'string data')
        channels = [w.register_channel(f'/t{k}', 'cdr', schema) for k in range(3)]
        for k in range(400):
            t = 100 + 10 * (k // 7) + rng.choice((0, 0, 5, -30, 40))   # back and forth, ties
            w.add_message(channels[k % 3], log_time=t, data=bytes([k % 251]) * rng.randint(0, 90),
                          publish_time=t + 1, sequence=k)
        w.finish()
    return path


def as_tuples(items):
    return [(c.topic, m.channel_id, m.log_time, m.publish_time, m.sequence, bytes(m.data),
             s.id if s else None) for s, c, m in items]


@pytest.mark.parametrize('topics', [None, ['/t1'], ['/t0', '/t2']])
def test_the_indexed_reader_yields_mcaps_messages_in_mcaps_order(tmp_path, topics):
    path = overlapping_log(tmp_path / 'o.mcap')
    with open(path, 'rb') as f:
        r = make_reader(f, validate_crcs=True)
        want = as_tuples(r.iter_messages(topics=topics, log_time_order=True))
        summary = r.get_summary()
        assert len({ci.message_start_time for ci in summary.chunk_indexes}) > 10
        got = as_tuples(reader._iter_indexed(f, summary, topics))
    assert got == want and len(want) > 100
    times = [m[2] for m in want]
    assert len(set(times)) < len(times)                # ties were ordered


@pytest.mark.parametrize('path', BAGS, ids=os.path.basename)
def test_a_recorded_batch_decodes_to_rosbags_numbers(path):
    store = decoding._batch_store(None)
    n = 0
    for m in LogReader(path, topics={'/gear/state', '/gear/force'}):
        fast = decoding._parse_stock_batch(m.data)
        slow = store.deserialize_cdr(bytes(m.data), streams.BATCH_TYPE)
        assert [tuple(d) for d in fast.layout.dim] == [
            (d.label, d.size, d.stride) for d in slow.layout.dim]
        (c1, r1), (c2, r2) = read_batch(fast), read_batch(slow)
        assert c1 == c2 and r1.shape == r2.shape and r1.tobytes() == r2.tobytes()
        n += 1
    assert n > 100


def test_a_damaged_batch_is_decoded_only_where_rosbags_decodes_it():
    rows = np.arange(24.0).reshape(4, 6)
    good = bytes(serialize_message(batch_message(['a', 'b', 'c', 'd', 'e', 'f'], rows)))
    store = decoding._batch_store(None)
    variants = [good[:k] for k in range(len(good))] + [good + b'\0' * k for k in range(1, 9)]
    variants += [good[:k] + bytes([good[k] ^ 0xff]) + good[k + 1:] for k in range(len(good))]
    accepted = 0
    for data in variants:
        try:
            slow = store.deserialize_cdr(data, streams.BATCH_TYPE)
        except Exception:   # noqa: B902 - whatever rosbags raises: the fast path must decline
            slow = None
        fast = decoding._parse_stock_batch(data)
        if fast is None:
            continue
        accepted += 1
        assert slow is not None
        assert [tuple(d) for d in fast.layout.dim] == [
            (d.label, d.size, d.stride) for d in slow.layout.dim]
        assert fast.layout.data_offset == slow.layout.data_offset
        assert fast.data.tobytes() == np.asarray(slow.data).tobytes()
    assert accepted > 3                              # trailing padding, changed values


def status_message(epoch, stream_start, t_end):
    values = streams.RegimeStatus(regime='periodic', epoch=epoch, stream_start=stream_start,
                                  t_end=t_end, window_regime='periodic').to_values()
    return DiagnosticStatus(name='gear_monitor: regime',
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])


def starts_log(path, plan):
    """Write /gear/params and /gear/regime messages: plan [('params', epoch) | (epoch, start)]."""
    text = {'params': preset().as_dict(), 'steps_per_period': 256, 'samples_per_period': 16,
            'since_cycle': 0.0}
    with McapLogWriter(path, chunk_size=400) as w:
        w.add_topic('/gear/params', 'std_msgs/msg/String')
        w.add_topic('/gear/regime', 'diagnostic_msgs/msg/DiagnosticStatus')
        for k, item in enumerate(plan):
            t = (k + 1) * 10 ** 6
            if item[0] == 'params':
                data = json.dumps(dict(text, epoch=item[1]))
                w.write('/gear/params', serialize_message(String(data=data)), t)
            else:
                w.write('/gear/regime', serialize_message(status_message(item[0], item[1], k)),
                        t)
    return path


@pytest.mark.parametrize('plan', [
    [('params', 0), (0, None), (0, 17), (0, 99)] + [(0, 5)] * 40,
    [('params', 0), (0, 17), (1, 3), ('params', 1), (1, 44)] + [(1, 1)] * 40,
    [('params', 0), (0, None)] * 20 + [('params', 2), (2, 8), (0, 30)],
    [('params', 3)] + [(3, None)] * 30,
])
def test_the_early_stopping_pre_pass_finds_the_starts_of_a_whole_read(
        tmp_path, plan, monkeypatch):
    path = str(starts_log(tmp_path / 'log.mcap', plan))
    fast = reanalyse._live_stream_starts(path, '/gear/regime', '/gear/params', None)
    monkeypatch.setattr(LogReader, 'message_counts', lambda self: None)   # read to the end
    whole = reanalyse._live_stream_starts(path, '/gear/regime', '/gear/params', None)
    assert fast == whole
    first = {}
    for item in plan:
        if item[0] != 'params' and item[1] is not None:
            first.setdefault(item[0], item[1])
    assert whole == first
