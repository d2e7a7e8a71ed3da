"""The regime map's starts per cell, contact regime and task timings (offline.regime_map)."""

from dataclasses import replace
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from gear_twin.core.presets import preset
from gear_twin.core.regime import REGIMES
from gear_twin.core.study import StudySettings, analyse_attractors
from gear_twin.offline import regime_map
from gear_twin.offline.distributed import RunTiming, projected_seconds
from gear_twin.testing.rrd import assert_valid_rrd

ENV = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TINY = StudySettings(transient_periods=20, record_periods=20, steps_per_period=64,
                     samples_per_period=8)


def test_contact_fractions_and_regimes_of_constructed_histories():
    """Front z5 > b, free |z5| <= b (b itself free), back z5 < -b; classes as documented."""
    b = 0.5
    assert regime_map.contact_fractions([0.6, 0.7, 0.9, 2.0], b) == (1.0, 0.0, 0.0)
    assert regime_map.contact_fractions([0.6, 0.5, -0.5, 0.0], b) == (0.25, 0.75, 0.0)
    assert regime_map.contact_fractions([0.6, 0.1, -0.6, -1.0], b) == (0.25, 0.25, 0.5)
    assert regime_map.contact_fractions([0.6, np.nan, -0.6, 0.0], b) == (1 / 3, 1 / 3, 1 / 3)
    assert all(np.isnan(regime_map.contact_fractions([np.nan], b)))
    cases = {(1.0, 0.0, 0.0): 'no-impact', (0.9, 0.1, 0.0): 'one-flank',
             (0.0, 1.0, 0.0): 'one-flank', (0.5, 0.3, 0.2): 'two-flank',
             (0.999, 0.0, 0.001): 'two-flank'}
    for fractions, name in cases.items():
        assert regime_map.CONTACT_REGIMES[regime_map.contact_regime(*fractions)] == name
    assert regime_map.contact_regime(np.nan, np.nan, np.nan) == -1
    # The threshold: fractions at or below it do not count; arrays broadcast.
    assert regime_map.contact_regime(0.99, 0.005, 0.005, min_fraction=0.01) == 0
    assert regime_map.contact_regime(0.98, 0.0, 0.02, min_fraction=0.01) == 2
    codes = regime_map.contact_regime(np.array([1.0, 0.9, 0.5]), np.array([0.0, 0.1, 0.3]),
                                      np.array([0.0, 0.0, 0.2]))
    assert codes.tolist() == [0, 1, 2]


def test_map_contact_fractions_match_the_history(tmp_path):
    """
    On a 3 x 2 grid (2 starts per cell, on a LocalCluster) the map repeats a direct run.

    With a settling budget the starts settle in (TINY's 20 periods leave every start unsettled,
    and an unsettled start is no attractor: a cell without one has no regime, code -1).
    """
    omegas, backlashes = np.array([2.3, 2.7, 3.0]), np.array([0.05, 1.0])
    settings = replace(TINY, transient_periods=1500, continuation_periods=1000)
    m = regime_map.compute_map(preset(), omegas, backlashes, settings, workers=1, chunk=2,
                               ics=2)
    assert m.codes.shape == m.n_attractors.shape == (2, 3)
    assert m.attractor_contact.shape == (2, 3, 2, 3)
    params = [preset().with_changes(omega=w, backlash=b) for b in backlashes for w in omegas]
    direct = analyse_attractors(params, 2, settings)
    assert sum(len(atts) for atts in direct) >= 6
    for k, (p, atts) in enumerate(zip(params, direct)):
        i, j = divmod(k, omegas.size)
        assert m.n_attractors[i, j] == len(atts)
        if not atts:
            assert m.codes[i, j] == -1
            continue
        assert m.codes[i, j] == REGIMES.index(atts[0].regime)
        assert m.lle[i, j] == atts[0].lle
        for slot, a in enumerate(atts):
            z5 = a.example.history[:, 4]
            assert z5.size == settings.record_periods * settings.samples_per_period
            expected = (np.mean(z5 > p.backlash), np.mean(np.abs(z5) <= p.backlash),
                        np.mean(z5 < -p.backlash))
            assert np.allclose(m.attractor_contact[i, j, slot], expected)
            assert m.attractor_basin[i, j, slot] == a.basin_fraction
        assert np.all(m.attractor_regime[i, j, len(atts):] == -1)
    assert np.allclose(m.contact.sum(axis=-1), 1.0)
    assert m.contact_class.shape == (2, 3) and set(m.contact_class.ravel()) <= {0, 1, 2}
    # One task per chunk of 2 cells, each timed on its worker.
    assert len(m.timing.task_s) == 3 and all(s >= 0 for s in m.timing.task_s)
    assert m.timing.workers == 1 and m.timing.wall_s > 0
    summary = regime_map.write_map(str(tmp_path), m)
    for ext in ('npz', 'csv', 'json', 'png', 'rrd'):
        assert (tmp_path / f'regime_map.{ext}').stat().st_size > 0
    saved = np.load(tmp_path / 'regime_map.npz')
    assert np.array_equal(saved['contact_class'], m.contact_class)
    assert np.array_equal(saved['task_s'], m.timing.task_s)
    assert json.loads((tmp_path / 'regime_map.json').read_text()) == summary
    rows = (tmp_path / 'regime_map.csv').read_text().splitlines()
    assert len(rows) == 1 + 6 and rows[0].startswith('omega,backlash,regime')
    assert_valid_rrd(tmp_path / 'regime_map.rrd')


def test_several_starts_find_both_attractors_at_omega_2_74():
    """At omega 2.74, b = 1 twelve seeded starts find period-1 and period-3 (test_study's case)."""
    settings = StudySettings(samples_per_period=16)
    m = regime_map.compute_map(preset(), [2.74], [1.0], settings, workers=1, ics=12)
    assert m.n_attractors[0, 0] >= 2
    found = {(REGIMES[c], int(n)) for c, n in zip(m.attractor_regime[0, 0],
                                                  m.attractor_period[0, 0]) if c >= 0}
    assert {('periodic', 1), ('periodic', 3)} <= found
    assert (m.codes[0, 0], m.periods[0, 0]) == (0, 1)          # the main branch
    assert m.attractor_basin[0, 0].sum() == pytest.approx(1.0)


def test_runtime_projection_arithmetic():
    """Projected time on W workers = sum(task) / W + max(task); the summary carries it."""
    tasks = [1.0, 2.0, 3.0, 6.0]
    assert projected_seconds(tasks, 1) == 12.0 + 6.0
    assert projected_seconds(tasks, 4) == 3.0 + 6.0
    assert projected_seconds(tasks, 100) == pytest.approx(0.12 + 6.0)
    assert projected_seconds([], 8) == 0.0
    for bad in (0, 1.5, -2):
        with pytest.raises(ValueError):
            projected_seconds(tasks, bad)
    with pytest.raises(ValueError):
        projected_seconds([1.0, -1.0], 2)
    t = RunTiming(wall_s=7.0, startup_s=1.0, workers=2, task_s=tasks,
                  task_workers=['a', 'b', 'a', 'b'])
    s = t.summary(project=(2, 8))
    assert s['projected_s'] == {'2': 12.0, '8': 7.5}
    assert s['task_s_sum'] == 12.0 and s['task_s_max'] == 6.0 and s['tasks'] == 4
    assert s['worker_busy_s'] == {'a': 4.0, 'b': 8.0}


def test_map_command_with_starts_per_cell(tmp_path):
    """gear-twin map --points 3 2 --ics 2 ... --json: the documented options, files, timing."""
    proc = subprocess.run(
        [sys.executable, '-m', 'gear_twin.cli', 'map', '--points', '3', '2', '--ics', '2',
         '--seed', '1', '--samples-per-period', '8', '--chunk', '3', '--transient', '20',
         '--periods', '20', '--workers', '1', '--project-workers', '4', '16',
         '--no-progress', '--json', '--out', str(tmp_path)],
        capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out['ics'] == 2 and out['seed'] == 1 and out['cells'] == 6
    assert out['timing']['tasks'] == 2 and set(out['timing']['projected_s']) == {'4', '16'}
    assert sum(out['contact_counts'].values()) <= 6
    assert (tmp_path / 'regime_map.png').stat().st_size > 5000
    bad = subprocess.run([sys.executable, '-m', 'gear_twin.cli', 'map', '--samples-per-period',
                          '7', '--out', str(tmp_path)], capture_output=True, text=True, env=ENV,
                         timeout=120)
    assert bad.returncode == 2 and 'samples-per-period' in bad.stderr
