"""
2-D regime map over (omega, backlash): chunks of grid points analysed on a dask cluster.

Each point is analysed as in a sweep (fresh start at the static equilibrium); the map stores the
regime code (index in ``core.regime.REGIMES``), the period (0 = none) and lambda_1 per point.
"""

from functools import partial
import os

import numpy as np

from ..core.regime import REGIMES
from ..core.study import analyse_points
from .distributed import chunked, run_chunks


def _summaries(params_chunk, settings):
    return [(REGIMES.index(r.regime), r.period or 0, r.lle)
            for r in analyse_points(params_chunk, settings)]


def compute(base, omegas, backlashes, settings, scheduler=None, workers=None, chunk=64,
            progress=None):
    """Return (regime_code, period, lle) arrays of shape (len(backlashes), len(omegas))."""
    points = [base.with_changes(omega=float(w), backlash=float(b))
              for b in backlashes for w in omegas]
    chunks = chunked(points, chunk)
    out = [None] * len(chunks)
    for i, res in run_chunks(partial(_summaries, settings=settings), chunks, scheduler, workers):
        out[i] = res
        if progress:
            progress(len(res))
    flat = np.array([x for part in out for x in part], dtype=float)
    shape = (len(backlashes), len(omegas))
    return (flat[:, 0].astype(int).reshape(shape), flat[:, 1].astype(int).reshape(shape),
            flat[:, 2].reshape(shape))


def figure(omegas, backlashes, codes, periods, path, studies=()):
    """Draw the map (regimes coloured, period-n in shades) with the published sweep lines."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from .figures import regime_color
    # Categories: periodic split by period 1, 2, 4, other; then the non-periodic regimes.
    cat = np.where(codes == 0, np.select([periods == 1, periods == 2, periods == 4], [0, 1, 2], 3),
                   codes + 3)
    colours = (['#a1d99b', '#41ab5d', '#006d2c', '#c7e9c0']
               + [regime_color(r) for r in REGIMES[1:]])
    names = ['period-1', 'period-2', 'period-4', 'other periodic'] + list(REGIMES[1:])
    fig, ax = plt.subplots(figsize=(10, 7))
    ax.pcolormesh(omegas, backlashes, cat, shading='nearest', cmap=ListedColormap(colours),
                  vmin=-0.5, vmax=len(colours) - 0.5)
    ax.set_yscale('log')
    for study in studies:
        if study.parameter == 'omega':
            ax.plot([study.start, study.stop], [study.fixed['backlash']] * 2, 'k-', lw=2)
        else:
            ax.plot([study.fixed['omega']] * 2, [study.start, study.stop], 'k-', lw=2)
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colours]
    ax.legend(handles, names, fontsize=8, loc='upper right')
    ax.set(xlabel='omega', ylabel='backlash b', title='Regime map (black: the published sweeps)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(out, omegas, backlashes, codes, periods, lle, studies=()):
    """Write ``regime_map.npz``, ``.png`` (with the ``studies``' lines) and ``.rrd`` to ``out``."""
    from ..io.rerun_log import log_regime_map
    np.savez_compressed(os.path.join(out, 'regime_map.npz'), omega=omegas, backlash=backlashes,
                        regime=codes, period=periods, lle=lle)
    figure(omegas, backlashes, codes, periods, os.path.join(out, 'regime_map.png'), studies)
    log_regime_map(omegas, backlashes, codes, periods, lle, os.path.join(out, 'regime_map.rrd'))
