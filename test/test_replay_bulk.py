"""
The re-analysis ingests a recording's batches together (``StreamIngest.add_batches``).

Its windows must be those of the batches ingested one by one, as the live monitor receives them
(``StreamIngest.add``): the same exponents, periods, regimes, resets and counts, on every sample
log and on a stream with every kind of fault the ingest policy handles.
"""

import dataclasses
import glob
import os

import numpy as np
import pytest

from gear_twin.core import streams
from gear_twin.core.ingest import StreamIngest
from gear_twin.core.presets import preset
from gear_twin.core.window import WindowTracker
from gear_twin.offline.reanalyse import replay
from in_process import params_text, state_log, stream_rows

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BAGS = sorted(glob.glob(os.path.join(ROOT, 'bags', '*')))
SPP, STEPS = 8, 256


def _replay_view(result):
    """Return what a replay found, wall-clock time left out (repr: exact, NaN equal to NaN)."""
    return repr((result.window_summaries, [dataclasses.astuple(s) for s in result.timeline],
                 result.resets, result.state_rows, result.periods, result.windows,
                 result.offline_windows, result.live_windows, str(result.report)))


@pytest.mark.parametrize('path', BAGS, ids=os.path.basename)
def test_the_replay_of_a_sample_log_finds_the_windows_of_the_batch_by_batch_ingest(path):
    together, one_by_one = replay(path), replay(path, batchwise=True)
    assert together.windows > 0 and together.window_summaries
    assert _replay_view(together) == _replay_view(one_by_one)


def faulty_stream(p, periods=300, size=13):
    """Return batches of a stream with NaN rows, repeats, gaps, a foreign stream, bad omega."""
    rows = stream_rows(p, periods, samples_per_period=SPP, steps=STEPS)
    other = stream_rows(p.with_changes(omega=p.omega * 1.01), periods // 3,
                        samples_per_period=SPP, steps=STEPS)
    batches = [b.copy() for b in np.array_split(rows, rows.shape[0] // size)]
    out = []
    for k, batch in enumerate(batches):
        if k % 29 == 28:                        # a non-finite sample
            batch[batch.shape[0] // 2, streams.STATE['z5']] = np.nan
        if k % 31 == 30:                        # a gap inside the batch
            batch = np.delete(batch, [3, 4], axis=0)
        if k % 37 == 36:                        # parameters the model rejects
            batch[-2:, streams.STATE['omega']] = -1.0
        out.append(batch)
        if k % 11 == 10:                        # a repeated delivery
            out.append(batch.copy())
        if 40 <= k < 60:                        # a second publisher on the topic
            out.append(other[(k - 40) * size:(k - 39) * size])
        if k == 80:                             # an empty batch
            out.append(batch[:0])
    return out


def _ingest(p, batches, together, from_cycle=None):
    tracker = WindowTracker(30, 10, 2)
    tracker.set_params(p, STEPS, SPP, epoch=0, since_cycle=310.0)
    ingest = StreamIngest(tracker, '/gear/state')
    if together:
        got = ingest.add_batches(batches, from_cycle)
        events, t = got.events, (got.t_first, got.t_last)
    else:
        gots = [ingest.add(b, from_cycle) for b in batches]
        events = [e for g in gots for e in g.events]
        ts = [(g.t_first, g.t_last) for g in gots if g.t_last is not None]
        t = (ts[0][0], ts[-1][1])
    return repr(([(e.t_end, e.alert, e.alert_changed, e.result.summary()) for e in events],
                 ingest.counts, tracker.resets, tracker.discontinuities, t)), ingest.counts, \
        tracker, events


@pytest.mark.parametrize('from_cycle', [None, 340.0])
def test_batches_ingested_together_give_the_events_counts_and_resets_of_one_by_one(from_cycle):
    p = preset().with_changes(omega=2.21)
    batches = faulty_stream(p)
    together, counts, tracker, events = _ingest(p, batches, True, from_cycle)
    assert together == _ingest(p, batches, False, from_cycle)[0]
    assert events and tracker.discontinuities > 0 and counts.non_finite_rows > 0
    assert counts.repeated_batches > 0 and counts.rejected_batches > 0


def test_a_long_run_of_batches_is_cut_into_blocks_with_the_same_windows(monkeypatch):
    from gear_twin.core import ingest
    p = preset().with_changes(omega=2.21)
    batches = np.array_split(stream_rows(p, 200, samples_per_period=SPP, steps=STEPS), 90)
    whole, _, _, events = _ingest(p, batches, True)
    monkeypatch.setattr(ingest, 'BLOCK_ROWS', 50)
    assert _ingest(p, batches, True)[0] == whole == _ingest(p, batches, False)[0]
    assert events


def _state_log(path, p, periods):
    """Write /gear/params and ``periods`` periods of /gear/state in batches of 4 periods."""
    rows = stream_rows(p, periods, samples_per_period=SPP, steps=STEPS)
    text = params_text(p, since_cycle=300.0, samples_per_period=SPP, steps=STEPS)
    return state_log(path, text, [rows[a:a + 4 * SPP] for a in range(0, rows.shape[0], 4 * SPP)])


def test_the_replay_keeps_no_rows_of_its_windows(tmp_path):
    """The memory a replay needs grows with its windows' results, not with their rows."""
    import tracemalloc
    p = preset().with_changes(omega=2.52)
    window, peaks, windows = 64, [], []
    for periods in (300, 900):
        path = str(_state_log(tmp_path / f'{periods}.mcap', p, periods))
        replay(path, window_periods=window, hop_periods=1)      # compiled, caches filled
        tracemalloc.start()
        try:
            before = tracemalloc.get_traced_memory()[0]
            windows.append(replay(path, window_periods=window, hop_periods=1).windows)
            peaks.append(tracemalloc.get_traced_memory()[1] - before)
        finally:
            tracemalloc.stop()
    rows_bytes = (window * SPP + 1) * len(streams.STATE) * 8     # one window's rows
    per_window = (peaks[1] - peaks[0]) / (windows[1] - windows[0])
    assert windows[1] - windows[0] >= 500
    assert per_window < rows_bytes / 4, (per_window, rows_bytes)
