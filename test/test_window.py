"""The monitor's window analysis against the study's batch analysis of the same trajectory."""

import numpy as np
import pytest
import reference_model

from gear_twin.core import streams
from gear_twin.core.presets import preset
from gear_twin.core.stepper import GearStepper
from gear_twin.core.study import StudySettings, analyse_points
from gear_twin.core.window import analyse_window, section_indices


def _received(p, periods, samples_per_period=8, transient=400):
    """Make what the sim would publish: states and forcing cycles after a transient."""
    s = GearStepper(p, 256)
    s.advance_periods(transient)
    start = s.state
    res = s.advance_periods(periods, record_every=256 // samples_per_period)
    cycles = res.record_steps / 256.0
    states = np.concatenate([start[None], res.records[:, :, 0]])
    return states, np.concatenate([[transient], cycles]), start


@pytest.mark.parametrize('omega, regime', [(2.21, 'chaotic'), (3.0, 'periodic')])
def test_window_matches_the_batch_analysis(omega, regime):
    p = preset().with_changes(omega=omega)
    states, cycles, start = _received(p, 64)
    win = analyse_window(p, 256, states, cycles)
    (batch,) = analyse_points([p], StudySettings(transient_periods=0, record_periods=64,
                                                 tangent_transient_periods=0,
                                                 steps_per_period=256), state=start)
    assert win.regime == regime == batch.regime
    # Same trajectory, same tangent vectors: the exponents agree to rounding.
    assert win.lle == pytest.approx(batch.lle, abs=1e-9)
    assert win.lle_mesh == pytest.approx(batch.lle_mesh, abs=1e-9)
    # The twin's one-period prediction reproduces the plant exactly when they are the same model.
    assert np.max(win.residual) < 1e-12


def test_residual_grows_when_the_plant_drifts():
    p = preset().with_changes(omega=3.0)
    states, cycles, _ = _received(p, 40)
    drifted = analyse_window(p.with_changes(k33=p.k33 * 1.01), 256, states, cycles)
    assert np.median(drifted.residual) > 1e-4


def test_short_window_and_section_indices():
    p = preset()
    states, cycles, _ = _received(p, 10)
    assert section_indices(cycles).size == 11
    with pytest.raises(ValueError, match='section samples'):
        analyse_window(p, 256, states, cycles)


def _rows(p, periods, samples_per_period=8, transient=300):
    states, cycles, _ = _received(p, periods, samples_per_period, transient)
    t = cycles * 2 * np.pi / p.omega
    return np.column_stack([t, states, cycles, np.full_like(t, p.omega),
                            np.full_like(t, p.backlash)])


def test_tracker_is_data_driven_and_resets_on_gaps():
    from gear_twin.core.window import WindowTracker
    p = preset().with_changes(omega=2.21)
    rows = _rows(p, 100)

    def run(chunks):
        tr = WindowTracker(window_periods=30, hop_periods=10, hysteresis_windows=2)
        tr.set_params(p, 256, 8, epoch=0, since_cycle=0.0)
        events = [e for c in chunks for e in tr.add(c)]
        return tr, events

    tr_all, all_at_once = run([rows])
    _, in_pieces = run(np.array_split(rows, 37))
    assert [e.t_end for e in all_at_once] == [e.t_end for e in in_pieces]
    assert [e.result.lle for e in all_at_once] == [e.result.lle for e in in_pieces]
    assert len(all_at_once) == 1 + (100 - 30) // 10
    # The alert changes only after two consecutive windows agree.
    assert all_at_once[0].alert is None
    changes = [i for i, e in enumerate(all_at_once) if e.alert_changed]
    assert changes and all(all_at_once[i - 1].result.regime == all_at_once[i].result.regime
                           == all_at_once[i].alert for i in changes)
    assert tr_all.alert in ('chaotic', 'intermittent')
    # A gap (a dropped batch) restarts the window instead of spanning it.
    tr_gap, with_gap = run([rows[:400], rows[420:]])
    assert any('not continuous' in why for why in tr_gap.resets)
    assert all(np.allclose(np.diff(e.rows[:, streams.STATE['cycle']]), 1 / 8) for e in with_gap)


def test_a_window_event_holds_its_rows_read_only_and_unchanged_by_later_batches():
    from gear_twin.core.window import WindowTracker
    p = preset().with_changes(omega=2.21)
    rows = _rows(p, 100)
    tr = WindowTracker(window_periods=30, hop_periods=10, hysteresis_windows=2)
    tr.set_params(p, 256, 8, epoch=0, since_cycle=0.0)
    events = [e for chunk in np.array_split(rows, 23) for e in tr.add(chunk)]
    assert len(events) == 1 + (100 - 30) // 10
    t = streams.STATE['t']
    for e in events:                            # each window's own rows, after every batch
        first = int(np.searchsorted(rows[:, t], e.rows[0, t]))
        np.testing.assert_array_equal(e.rows, rows[first:first + e.rows.shape[0]])
        assert e.rows.shape[0] == 30 * 8 + 1
        with pytest.raises(ValueError, match='read-only'):
            e.rows[0, t] = 0.0


@pytest.mark.parametrize('omega, regime', [(2.4, 'chaotic'), (3.0, 'periodic')])
def test_data_mode_from_z5_alone(omega, regime):
    from gear_twin.core.window import analyse_series
    p = preset().with_changes(omega=omega)
    states, cycles, start = _received(p, 64, samples_per_period=32, transient=1000)
    res = analyse_series(states[:, 4], cycles, 32, omega)
    assert res.regime == regime
    if regime == 'chaotic':
        # The 64-period time-series estimate against the attractor's tangent lambda_1 (1000
        # periods; finite 64-period tangent estimates themselves range 0.12-0.19 here).
        (batch,) = analyse_points([p], StudySettings(transient_periods=0, record_periods=1000,
                                                     steps_per_period=256), state=start)
        assert res.lle == pytest.approx(batch.lle, rel=0.35)
    else:
        assert res.period == 1


def test_data_mode_tracker_gives_the_same_windows_as_the_twin_grid():
    """
    Both modes end their windows on the same cycles; the data mode detects the chaos.

    At the data mode's documented operating point (``window.DATA_LLE_ZERO_BAND``: 64-period
    windows, 32 samples per period); with 30-period windows of 8 samples Rosenstein's estimate
    read 0.0003-0.13 on this chaotic stretch.
    """
    from gear_twin.core.window import WindowTracker
    p = preset().with_changes(omega=2.21)
    rows = _rows(p, 112, samples_per_period=32, transient=1000)
    twin = WindowTracker(window_periods=64, hop_periods=16)
    data = WindowTracker(window_periods=64, hop_periods=16, mode='data')
    for tr in (twin, data):
        tr.set_params(p, 256, 32, epoch=0)
    ev_twin = twin.add(rows)
    ev_data = data.add(rows[:, [0, 5, 7]])
    assert len(ev_twin) == 3
    assert [e.t_end for e in ev_twin] == [e.t_end for e in ev_data]
    assert all(e.result.regime in ('chaotic', 'intermittent') for e in ev_data)


def test_stream_exponent_is_negative_on_the_period_1_branch_next_to_period_doubling():
    """
    At omega 2.728, on the period-1 branch 5e-4 above period doubling (2.72755), read negative.

    Windows that restart the tangent vectors from the same seed read lambda_1 = +0.0039 there
    (a false positive); carried along the stream, every window reads negative and
    agrees with the Floquet exponent of the orbit (DOP853 monodromy) within 3 standard errors.
    Measured: -0.0019 .. -0.0029 with standard errors 0.0001 .. 0.0017, Floquet -0.00220.
    """
    from gear_twin.core.window import WindowTracker
    p = preset().with_changes(omega=2.728)
    rows = _rows(p, 260, transient=3000)
    tracker = WindowTracker(window_periods=64, hop_periods=16)
    tracker.set_params(p, 256, 8, epoch=0)
    events = tracker.add(rows)
    assert len(events) >= 10
    floquet = reference_model.floquet_exponents(p, rows[-1, 1:7])[0][0]
    assert -0.004 < floquet < 0
    for e in events:
        assert (e.result.regime, e.result.period) == ('periodic', 1)
        assert e.result.lle < 0
        assert abs(e.result.lle - floquet) < 3 * e.result.lle_stderr + 2e-4
        fresh = analyse_window(p, 256, e.rows[:, 1:7], e.rows[:, 7])
        assert fresh.lle > 0 > e.result.lle          # the restart bias this replaces


def test_tracker_integrates_each_received_batch_in_one_compiled_call():
    """The monitor's shadow: one kernel call per received batch, however many section samples."""
    from gear_twin.core.window import WindowTracker
    p = preset().with_changes(omega=3.0)
    rows = _rows(p, 60)
    tracker = WindowTracker(window_periods=30, hop_periods=10)
    tracker.set_params(p, 256, 8, epoch=0)
    calls = []
    advance = tracker._shadow.advance

    def counting(*args, **kwargs):
        calls.append(args[0])
        return advance(*args, **kwargs)

    tracker._shadow.advance = counting
    for batch in np.array_split(rows, 6):
        before = len(calls)
        tracker.add(batch)
        assert len(calls) - before == 1
    assert sum(calls) == 60 * 256                  # every period once: 61 samples, 60 periods
