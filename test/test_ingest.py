"""
One ingest for the live monitor and the offline re-analysis (``core.ingest``).

The same batches, with NaN rows and repeated batches among them, go to an in-process
gear_monitor (its subscription callbacks called directly: no discovery, no timing) and, written
to a recording, to ``offline.reanalyse.replay``: both must find the same windows.
"""

import numpy as np
import pytest

from gear_twin.core import streams
from gear_twin.core.ingest import StreamIngest
from gear_twin.core.presets import preset
from gear_twin.core.window import WindowTracker
from in_process import (deliver_params, deliver_state, monitors, params_text, state_log,
                        stream_rows)

SPP, STEPS = 8, 256
WINDOW, HOP = 30, 10


def faulty_batches(rows, size=20, nan_every=23, repeat_every=10):
    """Split ``rows`` into batches: NaN in every ``nan_every``-th, ``repeat_every``-th twice."""
    out = []
    for k, batch in enumerate(np.array_split(rows, max(1, rows.shape[0] // size))):
        batch = batch.copy()
        if nan_every and k % nan_every == nan_every - 1:
            batch[batch.shape[0] // 2, streams.STATE['z5']] = np.nan
        out.append(batch)
        if repeat_every and k % repeat_every == repeat_every - 1:
            out.append(batch.copy())
    return out


def ingest_windows(p, batches):
    tracker = WindowTracker(WINDOW, HOP, 2)
    tracker.set_params(p, STEPS, SPP, epoch=0)
    ingest = StreamIngest(tracker, '/gear/state')
    events = [e for b in batches for e in ingest.add(b).events]
    return events, ingest.counts


def test_repeated_batches_change_nothing_and_non_finite_rows_are_dropped_and_counted():
    p = preset().with_changes(omega=2.21)
    rows = stream_rows(p, 120)
    clean, _ = ingest_windows(p, faulty_batches(rows, nan_every=0, repeat_every=0))
    repeated, counts = ingest_windows(p, faulty_batches(rows, nan_every=0))
    assert counts.repeated_batches == len(faulty_batches(rows, nan_every=0)) \
        - len(faulty_batches(rows, nan_every=0, repeat_every=0)) > 0
    assert [(e.t_end, e.result.lle) for e in repeated] == [(e.t_end, e.result.lle) for e in clean]
    with_nan, counts = ingest_windows(p, faulty_batches(rows, nan_every=19, repeat_every=0))
    assert counts.non_finite_rows == counts.non_finite_batches > 0
    assert counts.analysed_rows == rows.shape[0] - counts.non_finite_rows
    # the windows restart after a NaN row: none spans one, fewer than in the clean stream
    assert 0 < len(with_nan) < len(clean)
    assert all(np.isfinite(e.rows).all() for e in with_nan)


@pytest.fixture
def monitor():
    pytest.importorskip('rclpy')
    with monitors() as make:
        yield make


def test_the_monitor_and_the_replay_find_the_same_windows(monitor, tmp_path):
    pytest.importorskip('rclpy')
    from gear_twin.offline.reanalyse import replay
    p = preset().with_changes(omega=2.21)
    batches = faulty_batches(stream_rows(p, 240))
    node = monitor(window_periods=WINDOW, hop_periods=HOP, hysteresis_windows=2)
    deliver_params(node, params_text(p))
    for batch in batches:
        deliver_state(node, batch)
    live = {e.t_end: e.result.regime for e in node.published}
    path = state_log(tmp_path / 'faulty.mcap', params_text(p), batches,
                     t0_ns=1_700_000_000 * 10 ** 9, step_ns=10 ** 6)
    offline = replay(path, WINDOW, HOP, 2)
    assert len(live) == len(node.published) == offline.windows > 0
    assert live == offline.offline_windows
    assert [e.result.lle for e in node.published] == \
        [e.result.lle for e in ingest_windows(p, batches)[0]]
