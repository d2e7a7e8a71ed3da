"""Classification of clear gear points, sweeps, and the gear-twin command line."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from gear_twin.core.presets import preset
from gear_twin.core.study import (StudySettings, analyse_attractors, analyse_points,
                                  initial_conditions, sweep)
from gear_twin.testing.rrd import assert_valid_rrd

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_clear_points_of_the_seed_preset():
    """Points well inside regions of one regime of the project's seed ω sweep."""
    p = preset()
    res = analyse_points([p.with_changes(omega=w) for w in (2.4, 2.8, 3.0)],
                         StudySettings(record_periods=1000))
    chaos, p1a, p1b = res
    assert chaos.regime == 'chaotic' and chaos.lle > 0.05 and chaos.zero_one > 0.8
    for r in (p1a, p1b):
        assert (r.regime, r.period) == ('periodic', 1)
        # Bearing modes pin lambda_1 near -zeta11; the mesh block decays near -zeta33.
        assert r.lle == pytest.approx(-p.zeta11, abs=3e-3)
        assert r.lle_mesh < -0.03
        assert np.unique(np.round(r.peaks, 4)).size == 1


def test_batch_equals_single_lane():
    p = preset()
    settings = StudySettings(transient_periods=100, record_periods=100)
    batch = analyse_points([p.with_changes(omega=w) for w in (2.5, 2.7, 2.9)], settings)
    (single,) = analyse_points([p.with_changes(omega=2.7)], settings)
    assert np.array_equal(batch[1].section, single.section)     # bit-identical
    assert (batch[1].regime, batch[1].lle, batch[1].lle_stderr) == \
        (single.regime, single.lle, single.lle_stderr)


def test_continuation_sweeps_carry_the_state():
    p = preset()
    settings = StudySettings(transient_periods=50, record_periods=20)
    values = np.array([2.8, 2.9, 3.0])
    up = sweep(p, 'omega', values, settings, mode='up')
    down = sweep(p, 'omega', values, settings, mode='down')
    assert [r.omega for r in up] == list(values) == [r.omega for r in down]
    fresh = sweep(p, 'omega', values, settings, mode='fresh')
    # The first point of an up-sweep starts fresh, later ones do not.
    assert np.allclose(up[0].section, fresh[0].section, atol=1e-12)
    assert not np.allclose(up[1].section, fresh[1].section, atol=1e-9)


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, '-m', 'gear_twin.cli', *args], capture_output=True,
                          text=True, env=env, timeout=600)


@pytest.mark.parametrize('args', [
    ['point', '--backlash', '-0.5'], ['point', '--omega', '0'], ['point', '--omega', 'nan'],
    ['point', '--omega', '-2'], ['point', '--preset', 'nope'], ['sweep', 'omega', '3.1', '2.2'],
    ['sweep', 'backlash', '-0.1', '0.2'], ['sweep', 'omega', '2', '3', '--points', '1'],
    ['sweep', 'speed', '1', '2'], ['point', '--periods', '-3'], ['point', '--omega', 'abc']])
def test_bad_arguments_give_one_line_and_nonzero_exit(args):
    proc = _cli(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'error' in lines[0]
    assert 'Traceback' not in proc.stderr


def test_point_json_and_figure(tmp_path):
    # From rest, omega 3.0 needs about 800 periods to settle (a chaotic transient first).
    proc = _cli('point', '--omega', '3.0', '--transient', '1500', '--periods', '60', '--json',
                '--out', str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out) == {'omega', 'backlash', 'regime', 'period', 'lle', 'lle_stderr', 'lle2',
                        'lle2_stderr', 'settled'}
    assert out['regime'] == 'periodic' and out['period'] == 1 and out['settled'] is True
    assert 0 < out['lle_stderr'] < 0.03 * abs(out['lle'])
    assert (tmp_path / 'point_omega3_b1.png').stat().st_size > 10_000


def test_sweep_outputs(tmp_path):
    proc = _cli('sweep', 'omega', '2.2', '3.1', '--points', '10', '--transient', '100',
                '--periods', '40', '--json', '--no-progress', '--out', str(tmp_path),
                '--rerun', str(tmp_path / 'sweep.rrd'))
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert len(rows) == 10 and set(rows[0]) == {'parameter', 'regime', 'period', 'lle',
                                                'lle_stderr'}
    data = np.load(tmp_path / 'sweep_omega.npz')
    assert data['parameter'].size == 10 and data['poincare_z5z6'].shape == (10, 40, 2)
    assert data['lle_stderr'].shape == data['lle2_stderr'].shape == (10,)
    assert (tmp_path / 'sweep_omega.csv').read_text().count('\n') == 11
    assert (tmp_path / 'sweep_omega.png').stat().st_size > 10_000
    assert_valid_rrd(tmp_path / 'sweep.rrd')


def test_settling_and_two_coexisting_attractors():
    """
    At omega 2.74 twelve seeded starts find the period-1 orbit and a coexisting period-3 one.

    Both are attractors by an independent check: their Floquet exponents (DOP853 monodromy
    matrix of one and of three periods) are all negative. Each start settled by the settle test
    (period found) well before the maximum; the basin fractions add up to 1. The long-run truth
    (every start continued 20 000 periods, docs/results/label_truth) is period-1 10/12 and
    period-3 2/12: four starts pass a chaotic transient of 1300-1800 periods that the settle
    test takes for an attractor; it ends while the exponents are measured, and the record
    starts again on the period-1 orbit, so no start reads a mixed exponent.
    """
    import reference_model
    p = preset().with_changes(omega=2.74)
    (atts,) = analyse_attractors([p], 12)
    assert sum(a.basin_fraction for a in atts) == pytest.approx(1.0)
    assert not atts.unsettled
    assert sorted((a.period, len(a.starts)) for a in atts) == [(1, 10), (3, 2)]
    p1 = [r for r in analyse_points([p] * 12, state=initial_conditions(p, 12)) if r.period == 1]
    ended = [r for r in p1 if r.transient_ended]
    assert ended and all('transient (ended after' in r.reason for r in ended)
    assert max(r.lle for r in p1) - min(r.lle for r in p1) < 1e-4
    periodic = {a.period: a for a in atts if a.regime == 'periodic' and a.period}
    assert {1, 3} <= set(periodic)
    assert atts[0].period == 1 and atts[0].basin_fraction >= 0.5   # the main branch
    for n, a in periodic.items():
        if n in (1, 3):
            assert a.settled and a.example.settle_periods < StudySettings().transient_periods
            exps, _ = reference_model.floquet_exponents(p, a.example.final_state, periods=n)
            assert exps[0] < 0, (n, exps)
            assert a.lle == pytest.approx(exps[0], rel=0.03, abs=3e-4)
    # The default single start (the static equilibrium) is start 0 of the search.
    (alone,) = analyse_points([p])
    assert alone.period == next(a.period for a in atts if 0 in a.starts)


def test_unsettled_starts_are_reported_not_grouped():
    """A budget shorter than some starts' transients: those are unsettled, not attractors."""
    p = preset().with_changes(omega=2.74)
    (atts,) = analyse_attractors([p], 12, StudySettings(transient_periods=300))
    assert atts.unsettled and atts.starts == 12
    assert all(why.startswith('unsettled after 300 periods') for _, why in atts.unsettled)
    assert all(a.period is not None for a in atts)
    assert sum(a.basin_fraction for a in atts) + len(atts.unsettled) / 12 == pytest.approx(1.0)
    assert atts.summary()['unsettled'] == len(atts.unsettled)


def test_an_unsettled_point_is_reported_as_such():
    """
    A budget shorter than a point's settling time is reported unsettled, with that budget.

    From rest the seed's points go through a chaotic transient whose length depends on every
    rounding (600-2000 periods at omega 2.727 and 3.0 in different kernels), so the budget is
    taken from the point's own settling time.
    """
    p = next(q for q in (preset().with_changes(omega=w) for w in (2.727, 3.0, 2.8))
             if analyse_points([q], StudySettings(transient_periods=3000))[0].settle_periods
             >= 400)
    (settled,) = analyse_points([p], StudySettings(transient_periods=3000))
    assert settled.settled is True
    budget = settled.settle_periods - 100
    (short,) = analyse_points([p], StudySettings(transient_periods=budget))
    assert short.settled is False and short.settle_periods == budget
    assert short.reason.startswith(f'unsettled after {budget} periods') and short.confidence <= 0.3


def test_settling_schedule_is_per_lane():
    """A point settles, records and labels the same alone and beside slower-settling points."""
    p = preset()
    settings = StudySettings(transient_periods=1500)
    points = [p.with_changes(omega=w) for w in (3.0, 2.727, 2.52, 2.8)]
    batch = analyse_points(points, settings)
    assert len({r.settle_periods for r in batch}) > 1          # the lanes settle apart
    for q, b in zip(points, batch):
        (alone,) = analyse_points([q], settings)
        assert b.settle_periods == alone.settle_periods
        assert np.array_equal(b.section, alone.section)
        assert b.lle == alone.lle and b.lle_stderr == alone.lle_stderr


def test_point_ics_reports_every_attractor_with_its_basin():
    """gear-twin point --omega 2.74 --ics 12: the period-1 and the period-3 attractor."""
    proc = _cli('point', '--omega', '2.74', '--ics', '12', '--json')
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    atts = out['attractors']
    assert sum(a['basin_fraction'] for a in atts) == pytest.approx(1.0)
    assert {1, 3} <= {a['period'] for a in atts if a['regime'] == 'periodic'}
    assert all({'basin_fraction', 'regime', 'period', 'lle', 'lle_stderr'} <= set(a)
               for a in atts)
    assert (out['regime'], out['period']) == (atts[0]['regime'], atts[0]['period'])
    assert out['starts'] == 12 and out['unsettled'] == len(out['unsettled_starts'])


def test_sweep_ics_writes_every_branch(tmp_path):
    """gear-twin sweep --ics 6: per point its attractors in JSON, the other branches in the NPZ."""
    proc = _cli('sweep', 'omega', '2.72', '2.76', '--points', '3', '--ics', '6', '--json',
                '--no-progress', '--out', str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert len(rows) == 3
    for row in rows:
        assert sum(a['basin_fraction'] for a in row['attractors']) == pytest.approx(1.0)
        assert (row['regime'], row['period']) == (row['attractors'][0]['regime'],
                                                  row['attractors'][0]['period'])
    data = np.load(tmp_path / 'sweep_omega.npz')
    others = sum(len(r['attractors']) - 1 for r in rows)
    assert data['branch_parameter'].size == data['branch_lle'].size == others
    assert (tmp_path / 'sweep_omega.png').stat().st_size > 10_000
    bad = _cli('sweep', 'omega', '2.72', '2.76', '--points', '3', '--ics', '6', '--mode', 'up')
    assert bad.returncode == 2 and 'error' in bad.stderr


def test_suspects_and_the_transient_confidence():
    """Non-periodic labels beside periodic ones are suspect; long survival raises confidence."""
    from gear_twin.core.study import PointResult, suspects, transient_confidence

    def res(regime, period=None):
        return PointResult(2.5, 1.0, regime, period, 0.1, -0.01, -0.05, 0.9, 0.9, '',
                           np.empty((0, 6)), np.empty(0), np.empty((0, 6)), np.zeros(6),
                           np.empty(0))
    labels = ['chaotic'] * 8 + ['periodic'] * 3 + ['chaotic', 'periodic'] + ['chaotic'] * 6
    out = suspects([res(r, 2 if r == 'periodic' else None) for r in labels])
    assert out == [5, 6, 7, 11, 13, 14, 15]
    assert transient_confidence(20_000, []) == 1.0
    short, long_ = (transient_confidence(n, [3000, 5000]) for n in (2000, 20_000))
    assert 0.5 < short < long_ < 1.0
    assert transient_confidence(20_000, [15_000]) < long_
