"""
Figures of the source's study (matplotlib, headless): sample-point panels and sweep diagrams.

Axes are nondimensional (z5 = p / b_c, t = omega_n tau, frequency in multiples of omega).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Optional, Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..core.analysis import spectrum  # noqa: E402
from ..core.published import label  # noqa: E402
from ..core.regime import REGIME_COLORS, REGIMES  # noqa: E402

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..core.study import PointResult

SHADE_ALPHA = 0.25
"""Regime shading behind curves: the common palette (``regime.REGIME_COLORS``), lightened."""


def regime_color(regime: str, alpha: float = 1.0) -> tuple[float, float, float, float]:
    """Return the matplotlib RGBA of ``regime`` in the common palette."""
    return tuple(c / 255.0 for c in REGIME_COLORS[regime]) + (alpha,)


def point_figure(result: PointResult, samples_per_period: int, path: str,
                 show_periods: int = 30) -> None:
    """
    Write the time history, phase portrait (z5, z6), Poincare map and spectrum of one point.

    Parameters
    ----------
    result : PointResult
        The analysed point (its ``history``, ``section`` and exponents).
    samples_per_period : int
        Samples per forcing period of ``result.history``.
    path : str
        The PNG file written.
    show_periods : int, optional
        Forcing periods of the time history drawn (the last ones).

    """
    hist = result.history
    spp = samples_per_period
    n_show = min(hist.shape[0], show_periods * spp)
    t = 2 * np.pi / result.omega * np.arange(n_show) / spp
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    ax[0, 0].plot(t, hist[-n_show:, 4], lw=0.8)
    ax[0, 0].set(xlabel='t (nondimensional, last periods)', ylabel='z5', title='Time history')
    ax[0, 1].plot(hist[:, 4], hist[:, 5], lw=0.4)
    ax[0, 1].set(xlabel='z5', ylabel='z6', title='Phase portrait')
    ax[1, 0].plot(result.section[:, 4], result.section[:, 5], '.', ms=3)
    ax[1, 0].set(xlabel='z5', ylabel='z6', title='Poincare map (once per forcing period)')
    freq, amp = spectrum(hist[:, 4], spp)
    ax[1, 1].semilogy(freq, np.maximum(amp, 1e-12), lw=0.8)
    ax[1, 1].set(xlim=(0, 4), xlabel='frequency / omega', ylabel='|Z5|', title='Spectrum of z5')
    fig.suptitle(f'omega = {result.omega:g}, b = {result.backlash:g}: '
                 f'{label(result.regime, result.period)}, '
                 f'lambda1 = {result.lle:.4f}, lambda_mesh = {result.lle_mesh:.4f}')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _shade_regimes(ax, values, results):
    edges = np.concatenate([[values[0]], 0.5 * (values[1:] + values[:-1]), [values[-1]]])
    for i, r in enumerate(results):
        ax.axvspan(edges[i], edges[i + 1], color=regime_color(r.regime, SHADE_ALPHA), lw=0)


def sweep_figure(name: str, values: ArrayLike, results: Sequence[PointResult], path: str,
                 branches: Optional[Sequence[Sequence[PointResult]]] = None) -> None:
    """
    Write the bifurcation diagram (z5 maxima) above the LLE spectrum, regimes shaded, as PNG.

    Parameters
    ----------
    name : str
        The swept parameter (axis label).
    values : array_like, shape (n,)
        Its values (nondimensional), increasing.
    results : sequence of PointResult, length n
        The point at each value.
    path : str
        The PNG file written.
    branches : sequence of sequences of PointResult, optional
        Per value, the PointResults of the other attractors found there
        (``study.analyse_attractors``): their maxima in red, their lambda_1 as red dots.

    """
    values = np.asarray(values, dtype=float)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 8), sharex=True)
    _shade_regimes(top, values, results)
    xs = np.concatenate([np.full(r.peaks.size, v) for v, r in zip(values, results)])
    ys = np.concatenate([r.peaks for r in results])
    top.plot(xs, ys, ',k', alpha=0.6)
    others = [(v, b) for v, bs in zip(values, branches or []) for b in bs]
    if others:
        top.plot(np.concatenate([np.full(b.peaks.size, v) for v, b in others]),
                 np.concatenate([b.peaks for _, b in others]), ',r', alpha=0.8)
    top.set(ylabel='local maxima of z5', title=f'Bifurcation diagram over {name}')
    _shade_regimes(bottom, values, results)
    bottom.plot(values, [r.lle for r in results], lw=0.8, label='lambda1 (full)')
    if others:
        bottom.plot([v for v, _ in others], [b.lle for _, b in others], '.r', ms=3,
                    label='lambda1 (other attractors)')
    bottom.plot(values, [r.lle_mesh for r in results], lw=0.6, label='lambda (mesh block)')
    bottom.axhline(0, color='k', lw=0.5)
    bottom.set(xlabel=name, ylabel='largest Lyapunov exponent')
    handles = [plt.Rectangle((0, 0), 1, 1, color=regime_color(r, SHADE_ALPHA))
               for r in REGIMES]
    bottom.legend(handles + bottom.get_legend_handles_labels()[0],
                  list(REGIMES) + bottom.get_legend_handles_labels()[1], fontsize=8, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
