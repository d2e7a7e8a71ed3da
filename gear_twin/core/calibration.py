"""
Calibration of the constants the source omits, against its published regime tables.

A ``Candidate`` fixes the omitted constants (k33; k13, k23 then follow from the geometry;
k11 = k22 = bearing_ratio * k33; the first stiffness harmonic kappa; a forcing scale that
multiplies the published f_at and epsilon, for the hypothesis that the source's
nondimensionalisation differs from the printed equations). Each candidate is run on both
published sweeps (a grid of points) and the eight sample points, from the static equilibrium
(the "fresh" branch; continuation branches are compared in the reproduction report).

Score (0 worst .. 1 best), documented in the README:
    score = 0.5 * S_samples + 0.25 * S_grid + 0.25 * (1 - D)
- S_samples: mean agreement at the 8 sample points (1 same label, 0.5 chaos vs intermittent);
- S_grid: mean agreement over the sweep grids with the published interval labels;
- D: mean over the 7 internal boundaries of |predicted - published| / study range (capped at 1),
  the predicted boundary being the nearest grid transition between the same two labels (none: 1).
Candidates whose in-contact linearisation is unstable (self-excited, spurious chaos) are
rejected, not scored.
"""

from dataclasses import asdict, dataclass

import numpy as np

from .presets import calibrated, preset
from .published import STUDIES, agreement, label
from .study import StudySettings, analyse_points

HYPOTHESES = ('as-printed', 'forcing-scale')
SPACES = ('grid', 'sobol')
SOBOL_POINTS = 128
GRID_POINTS = {'frequency': 46, 'backlash': 31}
SEARCH_SETTINGS = StudySettings(transient_periods=600, record_periods=150)
"""Shorter than the reports' 1000 + 200 periods, to afford the search; the best candidates are
re-scored with the full settings."""


@dataclass(frozen=True)
class Candidate:
    """One hypothesis about the omitted constants."""

    hypothesis: str
    k33: float
    bearing_ratio: float
    kappa: float
    forcing_scale: float = 1.0

    @property
    def key(self):
        return (f'{self.hypothesis}:k33={self.k33:g}:r={self.bearing_ratio:g}:'
                f'kappa={self.kappa:g}:s={self.forcing_scale:g}')

    def params(self, base):
        """Return ``base`` with this candidate's constants (``presets.calibrated``)."""
        return calibrated(base, self.k33, self.bearing_ratio, self.kappa, self.forcing_scale)


def implausibility(params):
    """Return why ``params`` is physically implausible, or None (in-contact stability)."""
    K, C = params.linear_stiffness_matrix()
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-K, -C]])
    growth = float(np.max(np.linalg.eigvals(A).real))
    if growth >= 0:
        return f'in-contact linearisation unstable (growth rate {growth:.3g})'
    return None


def grid(study):
    """Return the evaluation grid of a published study."""
    return np.linspace(study.start, study.stop, GRID_POINTS[study.name])


def lanes(params):
    """Return the parameter sets of one candidate's run: both grids, then the sample points."""
    out = []
    for study in STUDIES:
        out += [params.with_changes(**study.fixed, **{study.parameter: float(v)})
                for v in grid(study)]
    for study in STUDIES:
        out += [params.with_changes(**study.fixed, **{study.parameter: float(v)})
                for v, _ in study.samples]
    return out


def predicted_boundaries(study, values, labels):
    """
    Locate each published boundary in a predicted label sequence over ``values``.

    Returns (published value, label below, label above, predicted value or None): the predicted
    value is the grid transition between the same two labels (chaos and intermittent chaos count
    as alike) nearest the published one, at the midpoint of the two grid points.
    """
    out = []
    for value, below, above in study.boundaries:
        hits = [0.5 * (values[i] + values[i + 1]) for i in range(len(values) - 1)
                if agreement(labels[i], below) > 0 and agreement(labels[i + 1], above) > 0
                and labels[i] != labels[i + 1]]
        out.append((value, below, above, min(hits, key=lambda h: abs(h - value))
                    if hits else None))
    return out


def _boundary_distance(study, values, labels):
    span = study.stop - study.start
    return [1.0 if p is None else min(abs(p - v) / span, 1.0)
            for v, _, _, p in predicted_boundaries(study, values, labels)]


def score(results):
    """Score one candidate from the PointResults of ``lanes`` (order preserved)."""
    i = 0
    grid_agree, distances, sweeps = [], [], {}
    for study in STUDIES:
        values = grid(study)
        labels = [label(r.regime, r.period) for r in results[i:i + values.size]]
        i += values.size
        sweeps[study.name] = labels
        grid_agree += [agreement(lab, study.label_at(v)) for v, lab in zip(values, labels)]
        distances += _boundary_distance(study, values, labels)
    samples = []
    for study in STUDIES:
        for value, published in study.samples:
            r = results[i]
            i += 1
            samples.append({'study': study.name, 'value': value, 'published': published,
                            'predicted': label(r.regime, r.period), 'lle': r.lle})
    s_samples = float(np.mean([agreement(s['predicted'], s['published']) for s in samples]))
    s_grid, d = float(np.mean(grid_agree)), float(np.mean(distances))
    return {'score': 0.5 * s_samples + 0.25 * s_grid + 0.25 * (1.0 - d),
            's_samples': s_samples, 's_grid': s_grid, 'boundary_distance': d,
            'samples': samples, 'sweeps': sweeps}


def evaluate(candidates, settings=SEARCH_SETTINGS, base=None):
    """
    Evaluate candidates as one batch of lanes; return one record (dict) per candidate.

    ``base``: the GearParams the candidates' constants are applied to (default: the seed preset).
    """
    base = preset('seed') if base is None else base
    records, batch, owners = [], [], []
    for c in candidates:
        p = c.params(base)
        why = implausibility(p)
        records.append({'key': c.key, 'candidate': asdict(c), 'rejected': why})
        if why is None:
            ls = lanes(p)
            batch += ls
            owners.append((len(records) - 1, len(ls)))
    results = analyse_points(batch, settings) if batch else []
    start = 0
    for index, n in owners:
        records[index].update(score(results[start:start + n]))
        start += n
    return records


def search_space(hypothesis, space='grid'):
    """
    Return the candidates of one hypothesis (README: 'Reproduction').

    'grid': a coarse grid; 'sobol': SOBOL_POINTS scrambled-Sobol points (seeded, so the same
    every run) over wider ranges: k33 in [1.2, 8], bearing ratio in [1.25, 5], kappa in
    [0, 0.35], and for 'forcing-scale' a log-uniform scale in [0.3, 10] with k33 in [1, 6].
    """
    if hypothesis not in HYPOTHESES:
        raise ValueError(f'unknown hypothesis {hypothesis!r} (known: {", ".join(HYPOTHESES)})')
    if space == 'sobol':
        from scipy.stats import qmc
        u = qmc.Sobol(d=4, scramble=True, seed=2026).random(SOBOL_POINTS)
        out = []
        for a, b, c, d in np.round(u, 4):
            if hypothesis == 'as-printed':
                out.append(Candidate(hypothesis, round(1.2 + 6.8 * a, 3),
                                     round(1.25 + 3.75 * b, 3), round(0.35 * c, 3)))
            else:
                out.append(Candidate(hypothesis, round(1.0 + 5.0 * a, 3),
                                     round(1.25 + 3.75 * b, 3), round(0.35 * c, 3),
                                     round(float(0.3 * (10 / 0.3) ** d), 3)))
        return out
    if space != 'grid':
        raise ValueError(f'unknown search space {space!r} (known: {", ".join(SPACES)})')
    if hypothesis == 'as-printed':
        return [Candidate('as-printed', k33, r, kappa)
                for k33 in (1.0, 2.0, 3.0, 3.5, 4.0, 4.5, 5.0, 6.0, 8.0)
                for r in (1.5, 2.0, 3.0) for kappa in (0.0, 0.1, 0.2, 0.3)]
    return [Candidate('forcing-scale', k33, r, kappa, s)
            for k33 in (1.0, 1.5, 2.0) for r in (2.0, 3.0) for kappa in (0.1, 0.2)
            for s in (2.0, 4.0, 6.0, 8.0, 10.0)]
