"""The calibration, regime-map and dask machinery on small grids (no published number asserted)."""

import numpy as np
import pytest

from gear_twin.offline import campaign, regime_map
from gear_twin.core import calibration
from gear_twin.core.presets import preset
from gear_twin.core.published import BACKLASH_STUDY, FREQUENCY_STUDY, STUDIES, agreement, label
from gear_twin.core.study import PointResult, StudySettings, analyse_points, settled_attractor

TINY = StudySettings(transient_periods=20, record_periods=20, steps_per_period=64)


def test_published_tables():
    assert FREQUENCY_STUDY.label_at(2.5) == 'chaos'
    assert FREQUENCY_STUDY.label_at(3.1) == 'period-1'
    assert BACKLASH_STUDY.label_at(0.074) == 'intermittent'
    assert FREQUENCY_STUDY.label_at(2.0) is None
    assert len(FREQUENCY_STUDY.boundaries) + len(BACKLASH_STUDY.boundaries) == 7
    assert label('periodic', 4) == 'period-4' and label('chaotic', None) == 'chaos'
    assert agreement('chaos', 'intermittent') == 0.5 and agreement('period-2', 'period-4') == 0


def _fake(regime, period):
    empty = np.zeros((0, 6))
    return PointResult(0.0, 0.0, regime, period, 0.0, 0.0, 0.0, 0.0, 1.0, '', empty,
                       np.zeros(0), empty, np.zeros(6), np.zeros(0))


def _published_results(shift=0.0):
    """Make results that reproduce the published tables exactly (grids optionally shifted)."""
    def fake(lab):
        if lab in ('chaos', 'intermittent'):
            return _fake('chaotic' if lab == 'chaos' else 'intermittent', None)
        return _fake('periodic', int(lab.split('-')[1]))
    out = []
    for study in STUDIES:
        span = study.stop - study.start
        out += [fake(study.label_at(min(max(v - shift * span, study.start), study.stop)))
                for v in calibration.grid(study)]
    for study in STUDIES:
        out += [fake(lab) for _, lab in study.samples]
    return out


def test_score_is_one_for_the_published_table_and_drops_when_shifted():
    perfect = calibration.score(_published_results())
    assert perfect['s_samples'] == 1.0 and perfect['s_grid'] == 1.0
    # Boundaries can only be located to the grid spacing.
    spacing = max((s.stop - s.start) / (calibration.GRID_POINTS[s.name] - 1) for s in STUDIES)
    assert perfect['boundary_distance'] <= spacing / min(s.stop - s.start for s in STUDIES)
    shifted = calibration.score(_published_results(shift=0.1))
    assert shifted['score'] < perfect['score'] and shifted['boundary_distance'] > 0.05
    flat = calibration.score([_fake('periodic', 1)] * len(_published_results()))
    assert flat['boundary_distance'] == 1.0 and flat['score'] < shifted['score']


def test_unstable_linearisation_is_rejected():
    assert calibration.implausibility(
        calibration.Candidate('as-printed', 4.0, 1.0, 0.2).params(preset())) is not None
    assert calibration.implausibility(preset()) is None


def test_calibration_run_on_a_local_cluster_is_resumable(tmp_path):
    path = str(tmp_path / 'results.jsonl')
    cands = [calibration.Candidate('as-printed', 4.0, 2.0, 0.2),
             calibration.Candidate('as-printed', 4.0, 1.0, 0.2),    # rejected
             calibration.Candidate('forcing-scale', 1.0, 2.0, 0.1, 4.0)]
    records = campaign.run([], path, workers=1, chunk=2, settings=TINY, candidates=cands)
    assert [r['key'] for r in records] == [c.key for c in cands] or \
        sorted(r['key'] for r in records) == sorted(c.key for c in cands)
    assert sum(1 for r in records if r['rejected']) == 1
    ranked = campaign.ranking(records)
    assert len(ranked) == 2 and all(0.0 <= r['score'] <= 1.0 for r in ranked)
    # The same candidate evaluated in-process gives the same record.
    (direct,) = calibration.evaluate([cands[0]], TINY)
    saved = next(r for r in records if r['key'] == cands[0].key)
    assert direct['score'] == saved['score'] and direct['sweeps'] == saved['sweeps']
    again = campaign.run([], path, workers=1, settings=TINY, candidates=cands)
    assert len(again) == 3                              # nothing was evaluated twice
    assert campaign.candidate_of(saved) == cands[0]


def test_results_files_may_be_gzip_compressed(tmp_path):
    path = str(tmp_path / 'results.jsonl.gz')
    cands = [calibration.Candidate('as-printed', 4.0, 2.0, 0.2),
             calibration.Candidate('forcing-scale', 1.0, 2.0, 0.1, 4.0)]
    first = campaign.run([], path, workers=1, chunk=1, settings=TINY, candidates=cands[:1])
    records = campaign.run([], path, workers=1, chunk=1, settings=TINY, candidates=cands)
    assert [r['key'] for r in records] == [c.key for c in cands]     # resumed: one new
    assert records[0] == first[0] and campaign.load(path) == records
    with open(path, 'rb') as f:
        assert f.read(2) == b'\x1f\x8b'                   # gzip on disk
    data = open(path, 'rb').read()
    with open(path, 'wb') as f:                          # a kill in the last write
        f.write(data[:-20])
    assert campaign.load(path) == records[:1]
    assert campaign.sibling(path, '.robust') == str(tmp_path / 'results.robust.jsonl.gz')
    assert campaign.sibling('a/r.jsonl', '.tier1-n12') == 'a/r.tier1-n12.jsonl'


def test_regime_map_on_a_local_cluster_matches_in_process(tmp_path):
    omegas, backlashes = np.array([2.3, 2.7, 3.0]), np.array([0.5, 1.0])
    rmap = regime_map.compute_map(preset(), omegas, backlashes, TINY, workers=1, chunk=2)
    assert rmap.codes.shape == rmap.periods.shape == rmap.lle.shape == (2, 3)
    direct = analyse_points([preset().with_changes(omega=w, backlash=b)
                             for b in backlashes for w in omegas], TINY)
    # A cell whose start did not settle in TINY's budget has no attractor (no regime, NaN).
    attractor = np.array([settled_attractor(r) for r in direct])
    assert np.allclose(rmap.lle.ravel()[attractor],
                       [r.lle for r in direct if settled_attractor(r)])
    assert np.isnan(rmap.lle.ravel()[~attractor]).all()
    assert (rmap.n_attractors.ravel() == attractor).all()
    regime_map.figure(omegas, backlashes, rmap.codes, rmap.periods, str(tmp_path / 'map.png'),
                      STUDIES)
    assert (tmp_path / 'map.png').stat().st_size > 5000


@pytest.mark.parametrize('hypothesis', calibration.HYPOTHESES)
@pytest.mark.parametrize('space', calibration.SPACES)
def test_search_spaces(hypothesis, space):
    cands = calibration.search_space(hypothesis, space)
    assert len({c.key for c in cands}) == len(cands) > 10
    assert cands == calibration.search_space(hypothesis, space)     # reproducible


def test_the_campaign_takes_the_hypotheses_in_turn():
    hyps = ['as-printed', 'forcing-scale', 'fat-whole']
    pool = campaign.interleaved(hyps, ('sobol',))
    sizes = {h: len(calibration.search_space(h, 'sobol')) for h in hyps}
    assert len(pool) == sum(sizes.values())
    first = pool[:2 * len(hyps)]
    assert [c.hypothesis for c in first] == hyps * 2
    assert sorted(c.key for c in pool) == sorted(
        c.key for h in hyps for c in calibration.search_space(h, 'sobol'))
