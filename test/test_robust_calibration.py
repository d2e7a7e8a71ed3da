"""
The robust score on a small grid: branches, nudges, spread, ranking with ties.

No published number is asserted: the tests check the machinery against its own definitions
(``study.sweep`` for the branches, the documented nudge and summary formulas, the tie rule).
"""

import numpy as np
import pytest

from gear_twin.core import calibration
from gear_twin.core.presets import preset
from gear_twin.core.stepper import static_equilibrium
from gear_twin.core.study import StudySettings, analyse_points, initial_conditions, sweep
from gear_twin.offline import campaign

TINY = StudySettings(transient_periods=20, record_periods=20, steps_per_period=64)
CAND = calibration.Candidate('as-printed', 5.0, 1.7, 0.05)


@pytest.fixture
def small_grid(monkeypatch):
    """Shrink the evaluation grids to 4 frequency and 3 backlash points."""
    monkeypatch.setitem(calibration.GRID_POINTS, 'frequency', 4)
    monkeypatch.setitem(calibration.GRID_POINTS, 'backlash', 3)


def _same_results(a, b):
    assert [(r.regime, r.period) for r in a] == [(r.regime, r.period) for r in b]
    assert np.array_equal([r.lle for r in a], [r.lle for r in b], equal_nan=True)
    assert np.array_equal(np.stack([r.final_state for r in a]),
                          np.stack([r.final_state for r in b]), equal_nan=True)


@pytest.mark.parametrize('direction', calibration.CONTINUATION)
def test_lockstep_continuation_is_the_sweep_of_each_line(direction):
    base = CAND.params(preset())
    omegas, backlashes = [2.3, 2.5, 2.7], [0.06, 0.07]
    lines = [[base.with_changes(omega=w) for w in omegas],
             [base.with_changes(omega=2.3, backlash=b) for b in backlashes]]
    got = calibration.continuation(lines, TINY, direction)
    assert [len(g) for g in got] == [3, 2]
    _same_results(got[0], sweep(base, 'omega', omegas, TINY, direction))
    _same_results(got[1], sweep(base.with_changes(omega=2.3), 'backlash', backlashes, TINY,
                                direction))
    # Continuation is not the fresh start: the states handed on differ from the equilibrium.
    fresh = sweep(base, 'omega', omegas, TINY, 'fresh')
    start = 1 if direction == 'up' else 0
    assert not np.array_equal(got[0][start].final_state, fresh[start].final_state)
    with pytest.raises(ValueError, match='direction'):
        calibration.continuation(lines, TINY, 'sideways')


def test_nudges_are_seeded_small_and_common_to_all_candidates():
    rb = calibration.Robustness(nudges=3, nudge_size=1e-3, seed=7)
    other = calibration.Candidate('shared-bc', 3.0, 2.5, 0.2, 1.5)
    fields = ('k33', 'bearing_ratio', 'kappa', 'forcing_scale')
    factors = []
    for j in range(rb.nudges):
        a, b = calibration.nudged(CAND, j, rb), calibration.nudged(other, j, rb)
        assert a == calibration.nudged(CAND, j, rb)                     # reproducible
        assert a.hypothesis == CAND.hypothesis and b.hypothesis == 'shared-bc'
        fa = np.array([getattr(a, f) / getattr(CAND, f) for f in fields])
        fb = np.array([getattr(b, f) / getattr(other, f) for f in fields])
        assert np.all(np.abs(fa - 1.0) <= 1e-3) and np.any(fa != 1.0)
        assert np.allclose(fa, fb, rtol=1e-12, atol=0)                 # common random numbers
        factors.append(fa)
    assert len({tuple(f) for f in factors}) == rb.nudges
    assert calibration.nudged(CAND, 0, calibration.Robustness(seed=8)) != \
        calibration.nudged(CAND, 0, rb)
    assert calibration.nudged(CAND, 1, calibration.Robustness(nudge_size=0.0)) == CAND


def test_seeded_starts_are_the_cores_attractor_search_starts():
    p = preset().with_changes(backlash=0.8, omega=2.5)
    rb = calibration.Robustness(initial_conditions=3, seed=5)
    z = calibration.seeded_starts(p, rb)
    assert z.shape == (6, 3)
    assert np.array_equal(z, initial_conditions(p, 4, 5)[:, 1:])
    assert not np.any(np.all(z == static_equilibrium(p)[:, None], axis=0))
    assert len({tuple(c) for c in z.T}) == 3
    assert not np.array_equal(calibration.seeded_starts(
        p, calibration.Robustness(initial_conditions=3, seed=6)), z)


def test_summary_statistics():
    s = calibration.summarise([0.2, 0.4, 0.6, 0.8])
    assert s['score'] == pytest.approx(0.5)
    assert s['score_stderr'] == pytest.approx(np.std([0.2, 0.4, 0.6, 0.8], ddof=1) / 2)
    assert (s['score_q25'], s['score_q75']) == (pytest.approx(0.35), pytest.approx(0.65))
    assert (s['score_min'], s['score_max']) == (0.2, 0.8)
    assert np.isnan(calibration.summarise([0.3])['score_stderr'])


def test_robust_record_on_a_small_grid(small_grid):
    rb = calibration.Robustness(nudges=2, nudge_size=1e-3, initial_conditions=1)
    (rec,) = calibration.evaluate_robust([CAND], TINY, rb)
    assert rec['rejected'] is None and rec['key'] == calibration.robust_key(CAND, rb)
    assert set(rec['branch_scores']) == set(rb.branches) == {'fresh', 'ic1', 'up', 'down'}
    assert len(rec['nudge_scores']) == 2
    assert rec['score'] == pytest.approx(np.mean(rec['nudge_scores']))
    assert rec['score'] == pytest.approx(np.mean(list(rec['branch_scores'].values())))
    assert rec['score_stderr'] == pytest.approx(np.std(rec['nudge_scores'], ddof=1)
                                                / np.sqrt(2))
    assert [len(rec['sweeps']['up'][s]) for s in ('frequency', 'backlash')] == [4, 3]
    # The fresh branch of nudge 0 is the plain evaluation of the nudged candidate.
    (plain,) = calibration.evaluate([calibration.nudged(CAND, 0, rb)], TINY)
    assert rec['sweeps']['fresh'] == plain['sweeps']
    assert rec['samples']['fresh'] == [s['predicted'] for s in plain['samples']]
    # Its seeded branch starts every lane from seeded_starts.
    ls = calibration.lanes(calibration.nudged(CAND, 0, rb).params(preset()))
    ic1 = analyse_points(ls, TINY, state=np.stack([calibration.seeded_starts(q, rb)[:, 0]
                                                   for q in ls], axis=1))
    n_freq = calibration.GRID_POINTS['frequency']
    assert rec['sweeps']['ic1']['frequency'] == [calibration.label(r.regime, r.period)
                                                 for r in ic1[:n_freq]]
    # Its continuation branch is study.sweep along the line of grid and sample points.
    study = calibration.STUDIES[1]
    p = calibration.nudged(CAND, 0, rb).params(preset())
    values = [v for v, _ in calibration._line_order(study)]
    up = sweep(p.with_changes(**study.fixed), study.parameter, values, TINY, 'up')
    slots = [s for _, s in calibration._line_order(study)]
    grid_labels = [calibration.label(r.regime, r.period)
                   for r, s in sorted(zip(up, slots), key=lambda t: t[1][1])
                   if s[0] == 'grid']
    assert rec['sweeps']['up']['backlash'] == grid_labels


def test_identical_copies_have_no_spread_and_implausible_nudges_reject(small_grid):
    rb = calibration.Robustness(nudges=2, nudge_size=0.0, initial_conditions=0,
                                continuation=False)
    unstable = calibration.Candidate('as-printed', 4.0, 1.0, 0.2)
    rec, bad = calibration.evaluate_robust([CAND, unstable], TINY, rb)
    assert rec['nudge_scores'][0] == rec['nudge_scores'][1] and rec['score_stderr'] == 0.0
    assert list(rec['branch_scores']) == ['fresh']
    assert bad['rejected'] and 'score' not in bad


def _rec(key, mean, se, rejected=None):
    return {'key': key, 'score': mean, 'score_stderr': se, 'rejected': rejected}


def test_ranking_by_lower_bound_with_ties():
    recs = [_rec('noisy', 0.60, 0.20), _rec('a', 0.50, 0.01), _rec('b', 0.49, 0.01),
            _rec('c', 0.30, 0.01), _rec('gone', 0.9, 0.0, rejected='unstable')]
    ranked = calibration.rank(recs)
    # Lower bounds: a 0.48, b 0.47, c 0.28, noisy 0.20: the noisy mean does not lead.
    tiers = {r['key']: r['tier'] for r in ranked}
    # a and b are within their spread; the noisy one cannot be told from a; c can.
    assert tiers == {'a': 1, 'b': 1, 'noisy': 1, 'c': 2}
    assert [r['key'] for r in ranked] == ['a', 'b', 'noisy', 'c']      # by tier, then bound
    assert [r['rank'] for r in ranked] == [1, 2, 3, 4]
    assert calibration.robust_winner(ranked) is None
    assert not calibration.distinguishable(recs[1], recs[2])
    assert calibration.distinguishable(recs[1], recs[3])
    # Without the tie the leader wins robustly.
    clear = calibration.rank([_rec('a', 0.50, 0.01), _rec('c', 0.30, 0.01)])
    assert calibration.robust_winner(clear)['key'] == 'a'
    assert [r['tier_size'] for r in clear] == [1, 1]
    # A tighter confidence multiple splits a and b.
    assert {r['key']: r['tier'] for r in calibration.rank(recs[1:3], z=0.5)} == {'a': 1, 'b': 2}
    # Tiers never decrease along the ranking, even when a later leader's tier reaches back.
    chain = [_rec('p', 0.50, 0.001), _rec('q', 0.47, 0.001), _rec('r', 0.48, 0.02)]
    ranked = calibration.rank(chain)
    assert [r['tier'] for r in ranked] == sorted(r['tier'] for r in ranked)


def test_screen_agreement_finds_where_the_screen_ranked_the_robust_best():
    cands = [calibration.Candidate('as-printed', k, 2.0, 0.1) for k in (2.0, 3.0, 4.0, 5.0)]
    other = calibration.Candidate('fat-whole', 2.0, 2.0, 0.1)

    def plain(c, score):
        return {'key': c.key, 'candidate': c.__dict__, 'score': score, 'rejected': None}

    def robust(c, mean, se):
        return dict(plain(c, mean), key=c.key + '|tag', score_stderr=se)
    screen = [plain(c, s) for c, s in zip(cands, (0.4, 0.3, 0.2, 0.1))] + [plain(other, 0.5)]
    scores = [robust(c, m, 0.01) for c, m in zip(cands, (0.20, 0.35, 0.36, 0.10))]
    scores.append(robust(other, 0.30, 0.01))
    rows = campaign.screen_agreement(screen, scores, ['as-printed', 'fat-whole', 'shared-bc'])
    row = rows['as-printed']
    # The robust best (k33 = 4) was the screen's 3rd; k33 = 3 ties it: tier 1 holds both.
    assert row['best'] == cands[2].key + '|tag' and row['best_screen_rank'] == 3
    assert row['tier1'] == 2 and row['tier1_worst_screen_rank'] == 3
    # Spearman by hand: screen ranks 4 3 2 1 against robust ranks 2 3 4 1: 1 - 6 * 8 / 60.
    assert row['n'] == 4 and abs(row['spearman'] - 0.2) < 1e-12
    assert rows['fat-whole'] == {'n': 1, 'spearman': None, 'best': other.key + '|tag',
                                 'best_screen_rank': 1, 'tier1': 0,
                                 'tier1_worst_screen_rank': None}
    assert 'shared-bc' not in rows                  # nothing scored there


def test_published_boundaries_are_found_where_the_sequences_have_them():
    from gear_twin.core.published import STUDIES

    def record(key, labeller, branches=('fresh', 'up')):
        sweeps = {s.name: [labeller(s, v) for v in calibration.grid(s)] for s in STUDIES}
        return {'key': key, 'score': 0.5, 'score_stderr': 0.01, 'rejected': None,
                'sweeps': {b: sweeps for b in branches}}
    published = record('published', lambda s, v: s.label_at(v) or s.intervals[-1][2])
    chaos = record('chaos', lambda s, v: 'chaos')
    rows = campaign.published_boundaries([published, chaos])
    boundaries = [r for r in rows if 'boundary' in r]
    assert len(boundaries) == sum(len(s.boundaries) + 1 for s in STUDIES)
    for row in boundaries:           # the published sequence, on both branches; chaos: none
        assert (row['sequences'], row['total'], row['candidates']) == (2, 4, 1), row
        assert row['best']['key'] == 'published'
    assert [r['most'] for r in rows if 'most' in r] == [len(s.boundaries) for s in STUDIES]
    shifted = record('shifted', lambda s, v: s.label_at(v - 0.2 * (s.stop - s.start))
                     or s.intervals[0][2], branches=('fresh',))
    rows = campaign.published_boundaries([shifted], tolerance=0.05)
    assert all(r['sequences'] == 0 for r in rows if 'boundary' in r)   # 20 % off: too far
    assert '| frequency | P1 -> chaos at 2.35 | 0 of 1 | 0 | - |' in \
        campaign.boundaries_markdown(rows)


def test_records_without_spread_are_never_distinguishable():
    one = {'key': 'x', 'score': 0.9, 'rejected': None}
    assert not calibration.distinguishable(one, _rec('y', 0.1, 0.0))
    ranked = calibration.rank([one, _rec('y', 0.1, 0.0)])
    assert ranked[0]['key'] == 'y' and {r['tier'] for r in ranked} == {1}


def test_robust_campaign_on_a_local_cluster_is_resumable(tmp_path):
    # Full grids: the workers are other processes, a monkeypatched grid would not reach them.
    # One nudge and the fresh branch only: the machinery under test is the cluster and the
    # resume; the branches and the nudge statistics are tested on the small grid above.
    rb = calibration.Robustness(nudges=1, initial_conditions=0, continuation=False)
    path = str(tmp_path / 'robust.jsonl')
    cands = [CAND, calibration.Candidate('fat-whole', 5.0, 1.7, 0.05)]
    records = campaign.run([], path, workers=1, chunk=1, settings=TINY, candidates=cands,
                           robustness=rb)
    assert sorted(r['key'] for r in records) == sorted(calibration.robust_key(c, rb)
                                                       for c in cands)
    direct = calibration.evaluate_robust([cands[1]], TINY, rb)[0]
    saved = next(r for r in records if r['key'] == direct['key'])
    assert saved['nudge_scores'] == direct['nudge_scores']
    assert len(campaign.run([], path, workers=1, settings=TINY, candidates=cands,
                            robustness=rb)) == 2
    ranked = campaign.ranking(records)
    assert {r['tier'] for r in ranked} >= {1} and [r['rank'] for r in ranked] == [1, 2]
    assert len(campaign.ranking(records, 'fat-whole')) == 1
    core = campaign.core_version()
    assert all(r['core'] == core for r in records) and len(core['commit']) == 40


def test_verdict_markdown_lists_each_hypothesis_beside_the_published(small_grid):
    rb = calibration.Robustness(nudges=2, initial_conditions=0, continuation=False)
    recs = calibration.evaluate_robust([CAND, calibration.Candidate('shared-bc', 5.0, 1.7, 0.05)],
                                       TINY, rb)
    text = campaign.verdict_markdown(recs, ['as-printed', 'shared-bc', 'fat-whole'])
    assert text.count('| published |') == 2
    assert '| as-printed | k33 = 5' in text and '| shared-bc | k33 = 5' in text
    assert '| fat-whole |' not in text                              # no record: no row
    assert campaign.published_sequence(calibration.STUDIES[0]).startswith('P1 2.2-2.35 | chaos')
    assert campaign.sequence([1.0, 2.0, 3.0], ['period-2', 'period-2', 'chaos']) == \
        'P2 1-2 | chaos 3'


def test_calibrate_robust_top_scores_the_screens_best_robustly(small_grid, tmp_path, capsys):
    from gear_twin.cli import main
    results = str(tmp_path / 'screen.jsonl')
    args = ['calibrate', '--hypothesis', 'as-printed', '--space', 'grid', '--limit', '3',
            '--results', results, '--workers', '1', '--chunk', '3', '--no-progress']
    assert main(args + ['--robust-top', '1', '--nudges', '2', '--initial-conditions', '1']) == 0
    screen = campaign.load(results)
    robust = campaign.load(str(tmp_path / 'screen.robust.jsonl'))
    assert len(screen) == 3 and len(robust) == 1
    best = campaign.ranking(screen, 'as-printed')[0]
    assert robust[0]['candidate'] == best['candidate'] and 'score_stderr' in robust[0]
    assert 'no robust winner' not in capsys.readouterr().out      # one candidate: it wins
    assert main(args + ['--robust-top', '1', '--robust']) == 2      # one stage or the other
    capsys.readouterr()
    robust_path = str(tmp_path / 'screen.robust.jsonl')
    assert main(['calibrate', '--hypothesis', 'as-printed', '--space', 'grid', '--robust',
                 '--limit', '0', '--results', robust_path, '--screen', results,
                 '--verdict', str(tmp_path / 'verdict.md'), '--no-progress']) == 0
    out = capsys.readouterr().out
    assert '| as-printed | k33 = ' in (tmp_path / 'verdict.md').read_text()
    assert 'as-printed: 1 candidates, rank correlation n/a; robust best at screen rank 1' in out
    assert main(args + ['--screen', results]) == 2                  # a screen needs --robust
    capsys.readouterr()
    assert main(['calibrate', '--hypothesis', 'as-printed', '--space', 'grid', '--robust',
                 '--limit', '0', '--results', robust_path, '--refine-tier1', '3',
                 '--workers', '1', '--no-progress']) == 0
    refined = campaign.load(str(tmp_path / 'screen.robust.tier1-n3.jsonl'))
    assert len(refined) == 1 and refined[0]['candidate'] == robust[0]['candidate']
    assert len(refined[0]['nudge_scores']) == 3
    # new nudges: the selection's copies are not scored again
    assert refined[0]['robustness']['seed'] == robust[0]['robustness']['seed'] + 1
    assert refined[0]['nudge_scores'][:2] != robust[0]['nudge_scores']
    assert 'tier 1 scored again with 3 nudges' in capsys.readouterr().out
    assert main(args + ['--refine-tier1', '3']) == 2                # it refines robust results
