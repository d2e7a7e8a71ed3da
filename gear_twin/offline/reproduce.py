"""
``gear-twin reproduce``: the source's whole study with a preset, side by side with the published.

Writes into one folder: both sweep figures (bifurcation diagram above the LLE spectrum) for the
fresh, up and down branches, the eight sample-point figures, the 2-D regime map with its contact
regimes and coexisting attractors (``regime_map.write_map``: PNG, CSV, NPZ, JSON and .rrd),
the sweep data (NPZ) and ``reproduction.md``: for every sample point and every published
boundary, published vs gear_twin. The comparison branch is "fresh" (every point from the static
equilibrium, as the calibration); the continuation branches are listed beside it because the
model has coexisting attractors.
"""

from __future__ import annotations

import os
import time
from typing import Callable, Optional

import numpy as np

from . import regime_map
from ..core.calibration import predicted_boundaries
from ..core.presets import preset
from ..core.published import STUDIES, agreement, label
from ..core.study import SWEEP_MODES, StudySettings, analyse_points, sweep
from .figures import point_figure, sweep_figure

SWEEP_POINTS = {'frequency': 901, 'backlash': 301}


def _fmt(value):
    return '-' if value is None else f'{value:.5g}'


def run(out: str, preset_name: str = 'seed', settings: StudySettings = StudySettings(),
        map_points: tuple[int, int] = (46, 41), map_ics: int = 1,
        scheduler: Optional[str] = None, workers: Optional[int] = None,
        log: Callable[[str], object] = print) -> str:
    """
    Run the study into folder ``out``; return the text of reproduction.md.

    Parameters
    ----------
    out : str
        The folder (created if missing).
    preset_name : str, optional
        The parameter preset (``presets.PRESET_NAMES``).
    settings : StudySettings, optional
        Run lengths, in forcing periods, and RK4 steps per period.
    map_points : (int, int), optional
        The regime map's grid: points in omega and in backlash.
    map_ics : int, optional
        Starts per map cell (``regime_map.compute_map``, with every attractor found and the
        contact regimes).
    scheduler, workers
        The dask cluster of the map (``distributed.run_chunks``).
    log : callable, optional
        Called with one line per stage.

    Returns
    -------
    str
        The markdown of reproduction.md, also written into ``out``.

    """
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    base = preset(preset_name)
    lines = [f'# Reproduction of the source study with preset `{preset_name}`', '',
             f'Settings: {settings.transient_periods} transient + {settings.record_periods} '
             f'recorded periods, {settings.steps_per_period} RK4 steps per period. Branch '
             'compared: fresh (static equilibrium); up / down: continuation sweeps.', '']
    sample_rows, boundary_rows = [], []
    for study in STUDIES:
        values = np.linspace(study.start, study.stop, SWEEP_POINTS[study.name])
        fixed = base.with_changes(**study.fixed)
        labels = {}
        for mode in SWEEP_MODES:
            log(f'{study.name} sweep, {mode} branch ({values.size} points) ...')
            res = sweep(fixed, study.parameter, values, settings, mode)
            labels[mode] = [label(r.regime, r.period) for r in res]
            sweep_figure(study.parameter, values, res,
                         os.path.join(out, f'sweep_{study.name}_{mode}.png'))
            np.savez_compressed(os.path.join(out, f'sweep_{study.name}_{mode}.npz'),
                                parameter=values, lle=[r.lle for r in res],
                                lle_mesh=[r.lle_mesh for r in res],
                                regime=np.array([r.regime for r in res]),
                                period=[r.period or 0 for r in res])
        found = {m: predicted_boundaries(study, values, labels[m]) for m in SWEEP_MODES}
        for i, (value, below, above, fresh) in enumerate(found['fresh']):
            boundary_rows.append((study.name, study.parameter, value, f'{below} / {above}',
                                  fresh, found['up'][i][3], found['down'][i][3]))
        spp = 64
        points = analyse_points([fixed.with_changes(**{study.parameter: v})
                                 for v, _ in study.samples],
                                StudySettings(settings.transient_periods, settings.record_periods,
                                              settings.steps_per_period, spp))
        for (value, published), r in zip(study.samples, points):
            point_figure(r, spp, os.path.join(out, f'point_{study.name}_{value:g}.png'))
            nearest = int(np.argmin(np.abs(values - value)))
            ours = label(r.regime, r.period)
            sample_rows.append((study.name, study.parameter, value, published, ours, r.lle,
                                r.lle_mesh, labels['up'][nearest], labels['down'][nearest],
                                agreement(ours, published)))
    log(f'regime map {map_points[0]} x {map_points[1]} ...')
    omegas = np.linspace(2.2, 3.1, map_points[0])
    backlashes = np.geomspace(0.04, 1.2, map_points[1])
    rmap = regime_map.compute_map(base, omegas, backlashes, settings, scheduler, workers,
                                  ics=map_ics)
    log(regime_map.format_timing(regime_map.write_map(out, rmap, STUDIES)))
    matched = sum(row[-1] for row in sample_rows)
    lines += ['## Sample points', '',
              f'Agreement {matched:g} of {len(sample_rows)} (1 per same label, 0.5 for chaos vs '
              'intermittent chaos). lambda_1: full 6-D system; lambda_mesh: the (z5, z6) block; '
              'up / down: the continuation branches at the nearest sweep point.', '',
              '| study | point | published | gear_twin (fresh) | lambda_1 | lambda_mesh | up | '
              'down |', '|---|---|---|---|---|---|---|---|']
    for study, par, value, pub, ours, lle1, llem, up, down, _ in sample_rows:
        lines.append(f'| {study} | {par} = {value:g} | {pub} | {ours} | {lle1:.4f} | '
                     f'{llem:.4f} | {up} | {down} |')
    lines += ['', '## Boundaries', '',
              'The published boundary and the nearest predicted transition between the same two '
              'labels (midpoint of the two sweep points); - where the sweep has no such '
              'transition.', '',
              '| study | published boundary | between | fresh | up | down |',
              '|---|---|---|---|---|---|']
    for study, par, value, between, fresh, up, down in boundary_rows:
        lines.append(f'| {study} | {par} = {value:g} | {between} | {_fmt(fresh)} | {_fmt(up)} | '
                     f'{_fmt(down)} |')
    lines += ['', f'Generated by `gear-twin reproduce` in {time.perf_counter() - t0:.0f} s.', '']
    text = '\n'.join(lines)
    with open(os.path.join(out, 'reproduction.md'), 'w') as f:
        f.write(text)
    return text
