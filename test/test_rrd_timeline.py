"""
The Rerun export's ``sim_time_s`` timeline spans the recording's simulated time, in seconds.

The bags/ ramp recording holds monitor messages (gear/lle, gear/regime) logged before its first
gear/params: their nondimensional times must still be divided by omega_n. The .rrd is read back
chunk by chunk with rerun's own reader.
"""

import json
import os

import numpy as np
import pyarrow as pa
import pytest

rr_chunk = pytest.importorskip('rerun.chunk', reason='rerun-sdk not installed')

from gear_twin.core import streams  # noqa: E402
from gear_twin.io.bag import decode_message, LogReader  # noqa: E402
from gear_twin.io.batch import read_batch  # noqa: E402
from gear_twin.io.rerun_log import log_recording, TIMELINE  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BAG = os.path.join(ROOT, 'bags', 'ramp_omega_3.0_to_2.3')


def recorded_range_s(path):
    """Return (omega_n, last state time in s) of a recording, from its messages."""
    omega_n, last_t = None, -np.inf
    for m in LogReader(path):
        name = streams.stream_name(m.topic)
        if name == streams.PARAMS_TOPIC and omega_n is None:
            omega_n = json.loads(decode_message(m).data)['omega_n_rad_s']
        elif name == streams.STATE_TOPIC:
            names, rows = read_batch(decode_message(m))
            last_t = max(last_t, rows[:, names.index('t')].max())
    return omega_n, last_t / omega_n


def timeline_values_s(rrd):
    """Return {entity: (min, max)} of the ``TIMELINE`` values (s) in an .rrd."""
    out = {}
    for chunk in rr_chunk.RrdReader(rrd).stream():
        if TIMELINE not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        ns = batch.column(batch.schema.get_field_index(TIMELINE)).cast(pa.int64())
        values = np.array(ns.to_pylist(), dtype=float) / 1e9
        low, high = out.get(chunk.entity_path, (np.inf, -np.inf))
        out[chunk.entity_path] = (min(low, values.min()), max(high, values.max()))
    return out


def test_the_timeline_ends_where_the_recording_ends(tmp_path):
    omega_n, end_s = recorded_range_s(BAG)
    assert omega_n > 1000 and 0 < end_s < 10
    log_recording(BAG, tmp_path / 'ramp.rrd', spectrum_periods=16)
    ranges = timeline_values_s(tmp_path / 'ramp.rrd')
    assert {'/series/z5', '/lle/lambda1', '/log/regime'} <= set(ranges), ranges
    late = {e: r for e, r in ranges.items() if not 0 <= r[0] <= r[1] <= end_s + 1e-6}
    assert not late, (end_s, late)
    assert ranges['/series/z5'][1] == pytest.approx(end_s, abs=1e-6)


def test_a_twin_of_an_asset_shows_the_estimate_beside_the_asset(tmp_path):
    """The observer's backlash and the asset's true z5 and backlash land on the same timeline."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from gear_twin.io.bag import McapLogWriter
    from gear_twin.io.batch import batch_message
    omega_n, n = 1000.0, 50
    time_s = np.linspace(0.0, 0.5, n)
    true_rows = np.zeros((n, len(streams.ASSET_TRUE_STATE)))
    true_rows[:, streams.ASSET_TRUE_STATE['time_s']] = time_s
    true_rows[:, streams.ASSET_TRUE_STATE['backlash']] = 1.05
    estimate = np.zeros((n, len(streams.OBSERVER)))
    estimate[:, streams.OBSERVER['t']] = omega_n * time_s
    estimate[:, streams.OBSERVER['backlash']] = np.linspace(1.0, 1.05, n)
    path = tmp_path / 'asset.mcap'
    with McapLogWriter(path) as writer:
        for topic, msg in (
                ('/gear/params', String(data=json.dumps({'omega_n_rad_s': omega_n}))),
                ('/asset/true_state', batch_message(streams.ASSET_TRUE_STATE.channels,
                                                    true_rows)),
                ('/gear/observer', batch_message(streams.OBSERVER.channels, estimate))):
            writer.add_topic(topic, type(msg).__module__.split('.')[0] + '/msg/'
                             + type(msg).__name__)
            writer.write(topic, serialize_message(msg), 10 ** 9)
    log_recording(path, tmp_path / 'asset.rrd')
    ranges = timeline_values_s(tmp_path / 'asset.rrd')
    for entity in ('/series/z5/asset', '/observer/asset', '/observer/backlash'):
        assert ranges[entity] == pytest.approx((0.0, 0.5)), (entity, ranges)
