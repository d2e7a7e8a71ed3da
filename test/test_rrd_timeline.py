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
