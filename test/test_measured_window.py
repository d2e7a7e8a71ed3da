"""The live model-free regime's windows (core.measured_window) on synthetic asset input."""

import itertools
import math

import numpy as np
import pytest

from gear_twin.core import measured_window as mw
from gear_twin.core import order_tracking as ot

TEETH = 43
MESH_HZ = 5700.0
"""About the seed's mesh frequency at omega 3 (5.7 kHz)."""
SPP = 16
"""Samples per mesh cycle (the cost goal's rate)."""
WINDOW = 200
REV_S = TEETH / MESH_HZ


def synth(cycles, period=1, snr_db=40.0, seed=0, t0=0.0):
    """
    Return (time_s, channel, tach_s) of a constant-speed shaft with a phase-locked waveform.

    Harmonics fall as k^-3 (a transmission error's); period 2 adds a half-order component of
    0.2; white noise at ``snr_db``; one pulse per revolution from ``t0``.
    """
    rng = np.random.default_rng(seed)
    n = int(cycles * SPP)
    t = t0 + np.arange(n) / (MESH_HZ * SPP)
    ph = 2 * np.pi * MESH_HZ * (t - t0)
    x = sum(np.cos(k * ph + 0.3 * k) / k ** 3 for k in range(1, 6))
    if period == 2:
        x = x + 0.2 * np.cos(ph / 2 + 0.1)
    x = x + rng.standard_normal(n) * np.std(x) * 10 ** (-snr_db / 20)
    return t, x, np.arange(t0, t[-1], REV_S)


def feed(windows, t, x, tach, chunk=2000):
    """Feed batches of ``chunk`` samples with the pulses up to each batch's end; return reasons."""
    reasons = []
    for k in range(0, t.size, chunk):
        lo = t[k - 1] if k else -np.inf
        hi = t[min(k + chunk, t.size) - 1]
        for p in tach[(tach > lo) & (tach <= hi)]:
            windows.add_tach(p)
        why = windows.add_batch(['time_s', 'te'], np.column_stack([t[k:k + chunk],
                                                                   x[k:k + chunk]]))
        if why:
            reasons.append(why)
    return reasons


def reads(t, x, tach, **kwargs):
    w = mw.MeasuredWindows('te', TEETH, WINDOW, cpu_share=kwargs.pop('cpu_share', 0.0),
                           **kwargs)
    reasons = feed(w, t, x, tach)
    return w, w.poll(), reasons


@pytest.mark.parametrize('period', [1, 2])
def test_every_window_of_a_periodic_channel_reads_its_period_without_a_cost_limit(period):
    t, x, tach = synth(5 * WINDOW + 50, period)
    w, got, reasons = reads(t, x, tach)
    assert not reasons
    assert [r.regime.name for r in got] == [f'period-{period}'] * 5
    assert w.skipped == 0 and w.dropped == 0
    # consecutive windows: each starts where the last ended (a cycle's margin each side)
    starts = np.array([r.t_start_s for r in got])
    assert np.all(np.diff(starts) == pytest.approx(WINDOW * SPP / (MESH_HZ * SPP), rel=0.02))


def test_noise_alone_reads_noise_not_chaos():
    t, _, tach = synth(3 * WINDOW + 50)
    x = np.random.default_rng(5).standard_normal(t.size)
    _, got, _ = reads(t, x, tach)
    assert [r.regime.label for r in got] == ['noise'] * 3


def test_the_cost_rule_keeps_the_analysis_within_its_share_by_skipping_ahead():
    """
    Each analysis costs 0.5 s on a fake clock.

    At 5 % and time_scale 0.01 the next window may
    start 0.1 s of asset time after the last one started (0.5 x 0.01 / 0.05), so the mean
    share over the run, cost / wall time between starts, is at most 5 % (to the rounding of
    the start times' sums, 1e-12 relative).
    """
    calls = itertools.count()
    t, x, tach = synth(4000)
    w = mw.MeasuredWindows('te', TEETH, WINDOW, cpu_share=0.05, time_scale=0.01,
                           cpu_time=lambda: 0.5 * ((next(calls) + 1) // 2))
    feed(w, t, x, tach)
    got = w.poll()
    assert len(got) >= 5 and all(r.cpu_s == 0.5 for r in got)
    starts = np.array([r.t_start_s for r in got])
    assert np.all(np.diff(starts) >= 0.1 * (1 - 1e-12))
    wall = (starts[-1] - starts[0]) / 0.01
    assert 0.5 * (len(got) - 1) / wall <= 0.05 * (1 + 1e-12)
    assert w.skipped > 0 and w.coverage < 0.5
    # each sample counted at most once; not counted: the buffer (under a window) and the part
    # of a cycle before each window's first whole cycle
    assert 0 <= w.received - (w.analysed + w.skipped + w.dropped) < (WINDOW + 4) * SPP


def test_the_cost_rule_counts_the_readers_intake_with_its_analyses():
    """
    Each analysis costs 0.5 s, each batch at least 0.05 s, on fake clocks (5 %, time_scale 0.01).

    Between the first and the last window start the reader's CPU, the analyses and the
    batches' intake together, stays within 5 % of the wall time; counting the analyses alone,
    the intake would come on top (2.3 % here).
    """
    calls, ticks = itertools.count(), itertools.count()
    t, x, tach = synth(8000)
    w = mw.MeasuredWindows('te', TEETH, WINDOW, cpu_share=0.05, time_scale=0.01,
                           cpu_time=lambda: 0.5 * ((next(calls) + 1) // 2),
                           intake_time=lambda: 0.05 * next(ticks))
    feed(w, t, x, tach)
    got = w.poll()
    assert len(got) >= 4 and w.intake_cpu_s >= 0.05 * t.size / 2000
    starts = np.array([r.t_start_s for r in got])
    batch_ends = t[np.minimum(np.arange(2000, t.size + 2000, 2000), t.size) - 1]
    # each batch is charged at least one tick (two when a window was analysed inside it)
    batches = np.count_nonzero((batch_ends >= starts[0]) & (batch_ends < starts[-1]))
    wall = (starts[-1] - starts[0]) / 0.01
    assert (0.5 * (len(got) - 1) + 0.05 * (batches - 2)) / wall <= 0.05 * (1 + 1e-12)


def test_the_decoding_a_caller_reports_is_counted_as_intake():
    t, x, _ = synth(10)
    w = mw.MeasuredWindows('te', TEETH, WINDOW, intake_time=lambda: 0.0)
    w.add_batch(['time_s', 'te'], np.column_stack([t, x]), decode_s=0.25)
    assert w.intake_cpu_s == 0.25


def test_the_worker_thread_reads_the_same_windows():
    t, x, tach = synth(3 * WINDOW + 50)
    w = mw.MeasuredWindows('te', TEETH, WINDOW, cpu_share=0.0, background=True)
    try:
        got = []
        for k in range(0, t.size, 2000):
            lo, hi = (t[k - 1] if k else -1), t[min(k + 2000, t.size) - 1]
            feed(w, t[k:k + 2000], x[k:k + 2000], tach[(tach > lo) & (tach <= hi)])
            w.wait()
            got += w.poll()
        w.wait()
        got += w.poll()
    finally:
        w.close()
    assert [r.regime.name for r in got] == ['period-1'] * 3


def _jitter(tach, rev_fraction, seed=1):
    return tach + np.random.default_rng(seed).standard_normal(tach.size) * rev_fraction * REV_S


BAD = {
    'a dropped pulse': lambda t, x, p: (t, x, np.delete(p, [5, 9])),
    'pulses jittered by 3e-4 revolution': lambda t, x, p: (t, x, _jitter(p, 3e-4)),
    'pulses jittered by 0.3 revolution': lambda t, x, p: (t, x, _jitter(p, 0.3)),
    'the shaft stops': lambda t, x, p: (t, x, p[p < t[-1] / 3]),
    'the shaft reverses': lambda t, x, p: (t, x, np.concatenate([p[:8], p[8:][::-1]])),
    'a constant channel': lambda t, x, p: (t, np.full_like(x, 2.0), p),
    'NaN samples': lambda t, x, p: (t, np.where((t > t[3000]) & (t < t[3100]), np.nan, x), p),
    'a NaN channel': lambda t, x, p: (t, np.full_like(x, np.nan), p),
    'NaN pulses': lambda t, x, p: (t, x, np.where(np.arange(p.size) % 7 == 3, np.nan, p)),
}
EXPECTED = {
    'a dropped pulse': None, 'NaN samples': None,
    'pulses jittered by 3e-4 revolution': 'tachometer: pulse',
    'pulses jittered by 0.3 revolution': 'tachometer:',
    'the shaft stops': 'no tachometer pulse for',
    'the shaft reverses': 'not increasing',
    'a constant channel': 'channel is constant',
    'a NaN channel': None, 'NaN pulses': None,
}


@pytest.mark.parametrize('case', list(BAD))
def test_bad_input_gives_a_reason_never_chaos(case):
    t, x, tach = BAD[case](*synth(4 * WINDOW + 50))
    w, got, reasons = reads(t, x, tach)
    assert not any(r.regime.label == 'chaotic' for r in got)
    unread = [r.regime.reason for r in got if mw.is_bad_input(r.regime)]
    want = EXPECTED[case]
    if want is not None:
        assert unread and all(want in why for why in unread[:1]), unread
    if case == 'a dropped pulse':
        assert [r.regime.name for r in got] == ['period-1'] * 4
        assert sum(r.tach_missing for r in got) == 2
    if case == 'NaN samples':
        assert reasons and 'not finite: dropped' in reasons[0]
        assert all(r.regime.name == 'period-1' for r in got) and w.dropped == 99
    if case == 'a NaN channel':
        assert not got and all('not finite: dropped' in why for why in reasons)
    if case == 'NaN pulses':                  # a pulse missing, the others counted on
        assert all(r.regime.name == 'period-1' for r in got)


def test_pulses_jittered_below_the_limit_still_read_the_period():
    t, x, tach = synth(4 * WINDOW + 50)
    tach = _jitter(tach, 3e-5)
    assert ot.tach_jitter(tach) == ''
    _, got, _ = reads(t, x, tach)
    assert [r.regime.name for r in got] == ['period-1'] * 4


def _ramp_pulses(revolutions, drop):
    """Pulse times of a shaft whose speed falls linearly by ``drop`` over ``revolutions``."""
    w0 = 2 * np.pi / REV_S
    w1 = w0 * (1 - drop)
    a = (w1 - w0) / (2 * np.pi * revolutions / (0.5 * (w0 + w1)))
    k = np.arange(revolutions + 1)
    return (-w0 + np.sqrt(w0 ** 2 + 2 * a * 2 * np.pi * k)) / a


def test_a_smooth_speed_ramp_is_no_jitter_and_a_too_fast_one_is_refused():
    """The figures order_tracking.TACH_JITTER_TOL quotes (2.4e-6 and 2.3e-4 revolution)."""
    slow, fast = _ramp_pulses(93, 0.1333), _ramp_pulses(9, 0.1333)
    assert ot.tach_jitter(slow) == ''
    assert 'off by about 0.00023 revolution' in ot.tach_jitter(fast)


def _window(name, a, b, bad=False):
    from gear_twin.core.measured_regime import MeasuredRegime
    label, period = ('periodic', int(name.split('-')[1])) if name.startswith('period-') \
        else (name, 0)
    r = MeasuredRegime(label, period, reason='bad' if bad else '',
                       p_signal=math.nan if bad else 0.0)
    return mw.MeasuredWindow(r, a, b, 0.0, 100)


def test_the_comparison_pairs_by_overlap_warns_after_hysteresis_and_skips_undecided():
    c = mw.RegimeComparison(hysteresis=2)
    assert c.level()[0] == 'stale'
    c.add_data(_window('period-1', 0.0, 1.0))
    assert c.level() == ('stale', 'waiting for the twin to cover the data window')
    c.add_twin(-0.5, 0.2, 'chaotic')            # the twin's regime over [0, 1]: the
    c.add_twin(0.1, 0.9, 'period-1')            # longest overlap wins (0.8 against 0.2)
    assert c.level()[0] == 'stale'              # not yet covered up to 1.0
    (verdict,) = c.add_twin(0.9, 1.1, 'period-1')
    assert verdict[0] == 'agree' and c.level() == ('ok', 'data and twin agree: period-1')
    c.add_twin(1.0, 3.0, 'period-2')
    c.add_data(_window('period-1', 1.0, 2.0))
    assert c.level()[0] == 'ok' and c.disagreeing == 1
    c.add_data(_window('noise', 2.0, 2.5))      # not compared: no count, no break
    assert c.level()[0] == 'stale' and c.disagreeing == 1
    c.add_data(_window('undecided', 2.5, 2.7, bad=True))
    assert c.disagreeing == 1
    c.add_data(_window('period-1', 2.0, 3.0))
    level, message = c.level()
    assert level == 'warn' and 'data period-1, twin period-2: 2 windows disagree' == message
    c.add_data(_window('noise', 2.0, 3.0))      # the WARN stands over a data window not read
    assert c.level()[0] == 'warn'
    c.add_twin(3.0, 4.0, 'period-1')
    c.add_data(_window('period-1', 3.0, 4.0))
    assert c.level()[0] == 'ok' and c.disagreeing == 0
    assert c.values()['agree'] == '2' and c.values()['not_compared'] == '3'
    assert c.level(data_missing='no asset/vibration')[0] == 'stale'
    c.add_twin(4.0, 5.0, 'periodic')            # the twin without a period: by class
    (verdict,) = c.add_data(_window('period-2', 4.0, 5.0))
    assert verdict[0] == 'agree'


def test_the_data_alert_holds_for_hysteresis_windows_and_unread_windows_do_not_count():
    a = mw.MeasuredAlert(2)
    assert a.level()[0] == 'stale'
    a.add(_window('period-1', 0, 1))
    assert a.alert is None
    a.add(_window('undecided', 1, 2, bad=True))
    assert a.level() == ('warn', 'measured window not read: bad')
    assert a.add(_window('period-1', 2, 3)) and a.alert == 'period-1'
    assert a.level() == ('ok', 'period-1')
    a.add(_window('noise', 3, 4))
    a.add(_window('noise', 4, 5))
    assert a.level()[0] == 'warn' and 'noise' in a.level()[1]


def test_the_joint_states_give_the_phase_and_a_reversal_is_named():
    """At a constant speed the Hermite interpolant of angle and speed is exact."""
    t, x, _ = synth(2 * WINDOW + 50)
    w = mw.MeasuredWindows('te', TEETH, WINDOW, cpu_share=0.0, phase_source='joint')
    speed = 2 * np.pi / REV_S
    assert w.add_joint_state(t[0] - 1e-3, speed * (t[0] - 1e-3), speed) == ''
    for k in range(0, t.size, 2000):
        hi = t[min(k + 2000, t.size) - 1]
        w.add_joint_state(hi, speed * hi, speed)       # one joint state per batch, at its end
        w.add_batch(['time_s', 'te'], np.column_stack([t[k:k + 2000], x[k:k + 2000]]))
    assert [r.regime.name for r in w.poll()] == ['period-1'] * 2
    assert 'not after' in w.add_joint_state(0.0, 0.0, speed)
    assert 'not all finite' in w.add_joint_state(t[-1] + 1, math.nan, speed)
    w.add_joint_state(t[-1] + 0.01, speed * t[-1] - 1.0, -speed)   # reversed
    t2 = t[-1] + (1 + np.arange(4000)) / (MESH_HZ * SPP)
    w.add_batch(['time_s', 'te'], np.column_stack([t2, x[:4000]]))
    (r,) = w.poll()
    assert mw.is_bad_input(r.regime) and 'stopped or reversed' in r.regime.reason
