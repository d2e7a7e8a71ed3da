"""
Calibration of the constants the source omits, against its published regime tables.

A ``Candidate`` fixes the omitted constants (k33; k13, k23 then follow from the geometry;
k11 = k22 = bearing_ratio * k33; the first stiffness harmonic kappa; a forcing scale that
multiplies the published f_at and epsilon) under one named ``HYPOTHESES`` reading of the
source (how its printed model and study lines become GearParams; ``Hypothesis``). Each
candidate is run on both published sweeps (a grid of points) and the eight sample points.

Score of one run (0 worst .. 1 best), documented in the README:
    score = 0.5 * S_samples + 0.25 * S_grid + 0.25 * (1 - D)
- S_samples: mean agreement at the 8 sample points (1 same label, 0.5 chaos vs intermittent);
- S_grid: mean agreement over the sweep grids with the published interval labels;
- D: mean over the 7 internal boundaries of |predicted - published| / study range (capped at 1),
  the predicted boundary being the nearest grid transition between the same two labels (none: 1).
Candidates whose in-contact linearisation is unstable (self-excited, spurious chaos) are
rejected, not scored.

``evaluate`` scores one run per candidate: the "fresh" branch (every point from the static
equilibrium). ``evaluate_robust`` is the robust score (``Robustness``): the candidate's constants
nudged by small seeded relative amounts, each nudge scored on several branches (the static
equilibrium, seeded initial states, the up and down continuation sweeps), the branch scores
averaged per nudge and the nudges summarised by mean, standard error and interquartile range;
``rank`` orders candidates by a lower confidence bound and groups those it cannot tell apart
into tiers.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Callable, Iterable, Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .presets import calibrated, preset
from .published import BACKLASH_STUDY, STUDIES, agreement, label
from .stepper import static_equilibrium
from .study import StudySettings, analyse_points, initial_conditions

if TYPE_CHECKING:
    from .params import GearParams
    from .published import Study
    from .study import PointResult

    Record = dict[str, Any]     # a scored candidate, as written to a results file (JSON lines)

SPACES = ('grid', 'sobol')
SOBOL_POINTS = 128
GRID_POINTS = {'frequency': 46, 'backlash': 31}
SEARCH_SETTINGS = StudySettings(transient_periods=600, record_periods=150)
"""Shorter than the reports' settings, to afford the search; the best candidates are re-scored
with the full settings."""

CLEARANCE = 0.5
"""Half bearing clearance b_1 = b_2 of the 'bearing-clearances' hypothesis (the seed's choice,
half the frequency study's backlash; the source gives none)."""
BACKLASH_REFERENCE = BACKLASH_STUDY.start
"""b = 0.06, the first backlash of the published backlash study: the characteristic length of the
'bc-equals-b' and 'shared-bc' readings."""


# -- hypotheses ---------------------------------------------------------------------------------

def _as_printed(study, params):
    return params


def _fat_whole(study, params):
    return params.with_changes(epsilon=0.0)


def _bearing_clearances(study, params):
    if study.name != 'frequency':
        return params
    return params.with_changes(bearing_clearances=True, clearance_1=CLEARANCE,
                               clearance_2=CLEARANCE)


def _bc_equals_b(study, params):
    if study.name != 'backlash':
        return params
    return params.with_changes(backlash=params.backlash / BACKLASH_REFERENCE)


def _fat_no_omega2(study, params):
    return params.with_changes(f_at=params.f_at / params.omega ** 2)


def _shared_bc(study, params):
    if study.name != 'frequency':
        return params
    return params.with_changes(backlash=params.backlash * BACKLASH_REFERENCE)


@dataclass(frozen=True)
class Hypothesis:
    """
    One reading of the source: how a published study point becomes the model's GearParams.

    ``lane(study, params)`` receives the candidate's GearParams with the study's fixed and swept
    values already set (as printed) and returns the parameters actually integrated. No kernel
    change: every option is a transformation of the GearParams of each lane (each grid point is
    its own lane, so an omega-dependent change is exact).
    """

    name: str
    summary: str
    lane: Callable[[Study, GearParams], GearParams]


HYPOTHESIS_INFO = {h.name: h for h in (
    Hypothesis('as-printed', 'the printed equations and constants: F(t) = f_m + omega^2 (f_at '
               'sin + epsilon cos), bearing clearances off, b as printed', _as_printed),
    Hypothesis('forcing-scale', 'as printed, f_at and epsilon times the candidate\'s forcing '
               'scale s (the source\'s nondimensionalisation of the forcing may differ)',
               _as_printed),
    Hypothesis('fat-whole', 'F_aT = f_at omega^2 sin(omega t) is the whole excitation: '
               'epsilon = 0 (the source may count the transmission error\'s inertial term '
               'inside F_aT)', _fat_whole),
    Hypothesis('bearing-clearances', 'bearing clearances on (b_1 = b_2 = CLEARANCE) in the '
               'frequency study: the source switches them off for the backlash study only',
               _bearing_clearances),
    Hypothesis('bc-equals-b', 'the backlash study in units of its first backlash: b_c = 0.06, '
               'so the model\'s b = b / 0.06 runs over [1, 1.25]; the frequency study as '
               'printed', _bc_equals_b),
    Hypothesis('fat-no-omega2', 'F_aT = f_at sin(omega t) without the printed omega^2: f_at / '
               'omega^2 per lane; epsilon keeps its omega^2 (it is the kinematic -e\'\' term)',
               _fat_no_omega2),
    Hypothesis('shared-bc', 'both studies in one length unit, the backlash study\'s: the '
               'frequency study\'s b = 1 read as b = b_c = 0.06 (model b = 0.06); the backlash '
               'study as printed', _shared_bc),
)}
"""The named hypotheses (README, 'Reproduction'). 'shared-bc' is the project's own: the
printed forcing gives a free swing of z5 of about 0.11, of the order of the backlash study's
2b = 0.12-0.15 but far below the frequency study's 2b = 2, so the two studies cannot both be
in the printed units; a source that normalised the frequency study by its own backlash would
print b = 1 there. Its omega = 2.3 point then coincides with the backlash study's first point,
and both are published period-1."""
COMPOSITES = ('fat-whole+shared-bc',)
"""Combinations searched as hypotheses of their own. 'fat-whole+shared-bc': at the printed
forcing scale the backlash study shows chaos inside the published window only without the
epsilon term, and 'shared-bc' makes the frequency study's omega = 2.3 the same
point as the backlash study's b = 0.06; together both published lines are read in one
consistent model."""
HYPOTHESES = tuple(HYPOTHESIS_INFO) + COMPOSITES


def _compose(parts):
    def lane(study, params):
        for part in parts:
            params = part.lane(study, params)
        return params
    return lane


def hypothesis(name: str) -> Hypothesis:
    """
    Return the named Hypothesis; ValueError for an unknown name.

    'a+b' composes named options: a's transformation first, then b's.
    """
    try:
        parts = [HYPOTHESIS_INFO[n] for n in name.split('+')]
    except (KeyError, AttributeError):
        raise ValueError(f'unknown hypothesis {name!r} (known: {", ".join(HYPOTHESES)})') \
            from None
    if len(parts) == 1:
        return parts[0]
    return Hypothesis(name, '; then '.join(p.summary for p in parts),
                      _compose(parts))


def label_runs(values: Iterable[float],
               labels: Iterable[str]) -> list[tuple[float, float, str]]:
    """
    Compress a label sequence into runs: [(first value, last value, label), ...].

    For the README's regime sequences: ``values`` the grid, ``labels`` the labels at them.

    Examples
    --------
    >>> label_runs([2.2, 2.3, 2.4], ['period-1', 'period-1', 'chaos'])
    [(2.2, 2.3, 'period-1'), (2.4, 2.4, 'chaos')]

    """
    runs = []
    for v, lab in zip(values, labels):
        if runs and runs[-1][2] == lab:
            runs[-1] = (runs[-1][0], float(v), lab)
        else:
            runs.append((float(v), float(v), lab))
    return runs


@dataclass(frozen=True)
class Candidate:
    """One hypothesis about the omitted constants."""

    hypothesis: str
    k33: float
    bearing_ratio: float
    kappa: float
    forcing_scale: float = 1.0

    @property
    def key(self) -> str:
        """Return the candidate's key in a results file (hypothesis and coordinates)."""
        return (f'{self.hypothesis}:k33={self.k33:g}:r={self.bearing_ratio:g}:'
                f'kappa={self.kappa:g}:s={self.forcing_scale:g}')

    def params(self, base: GearParams) -> GearParams:
        """Return ``base`` with this candidate's constants (``presets.calibrated``)."""
        return calibrated(base, self.k33, self.bearing_ratio, self.kappa, self.forcing_scale)


def implausibility(params: GearParams) -> Optional[str]:
    """
    Return why ``params`` is physically implausible, or None (in-contact stability).

    Implausible: an eigenvalue of the in-contact linearisation (6 x 6, from
    ``GearParams.linear_stiffness_matrix``) with a real part >= 0, per unit of nondimensional
    time.
    """
    K, C = params.linear_stiffness_matrix()
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-K, -C]])
    growth = float(np.max(np.linalg.eigvals(A).real))
    if growth >= 0:
        return f'in-contact linearisation unstable (growth rate {growth:.3g})'
    return None


def grid(study: Study) -> NDArray[np.float64]:
    """Return the evaluation grid of a published study: GRID_POINTS values over its range."""
    return np.linspace(study.start, study.stop, GRID_POINTS[study.name])


def study_point(params: GearParams, study: Study, value: float,
                hypothesis_name: str = 'as-printed') -> GearParams:
    """Return the GearParams integrated at ``value`` of ``study`` under a hypothesis."""
    printed = params.with_changes(**study.fixed, **{study.parameter: float(value)})
    return hypothesis(hypothesis_name).lane(study, printed)


def lanes(params: GearParams, hypothesis_name: str = 'as-printed') -> list[GearParams]:
    """Return the parameter sets of one candidate's run: both grids, then the sample points."""
    out = []
    for study in STUDIES:
        out += [study_point(params, study, v, hypothesis_name) for v in grid(study)]
    for study in STUDIES:
        out += [study_point(params, study, v, hypothesis_name) for v, _ in study.samples]
    return out


def predicted_boundaries(study: Study, values: Sequence[float], labels: Sequence[str]
                         ) -> list[tuple[float, str, str, Optional[float]]]:
    """
    Locate each published boundary in a predicted label sequence over ``values``.

    Parameters
    ----------
    study : published.Study
        The published sweep (its ``boundaries``).
    values : sequence of float, shape (n,)
        The grid of the swept parameter (nondimensional), increasing.
    labels : sequence of str, shape (n,)
        The predicted published-style labels at them (``published.label``).

    Returns
    -------
    list of (float, str, str, float or None)
        Per published boundary: (published value, label below, label above, predicted value or
        None). The predicted value is the grid transition between the same two labels (chaos
        and intermittent chaos count as alike) nearest the published one, at the midpoint of
        the two grid points.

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


def score(results: Sequence[PointResult]) -> Record:
    """
    Score one candidate from the PointResults of ``lanes`` (order preserved).

    Returns
    -------
    dict
        'score' (0 worst .. 1 best, module docstring), its parts 's_samples', 's_grid',
        'boundary_distance' (fraction of the study range), 'samples' (one dict per sample
        point: study, value, published, predicted, lle) and 'sweeps' (the grid labels per
        study).

    """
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


def evaluate(candidates: Iterable[Candidate], settings: StudySettings = SEARCH_SETTINGS,
             base: Optional[GearParams] = None) -> list[Record]:
    """
    Evaluate candidates as one batch of lanes; return one record (dict) per candidate.

    Parameters
    ----------
    candidates : iterable of Candidate
        The candidates, each run on ``lanes`` (the "fresh" branch).
    settings : StudySettings, optional
        Run lengths, in forcing periods.
    base : GearParams, optional
        The parameters the candidates' constants are applied to (default: the seed preset).

    Returns
    -------
    list of dict
        'key', 'candidate', 'rejected' (``implausibility``'s reason or None), and for a
        candidate not rejected the fields of ``score``.

    """
    base = preset('seed') if base is None else base
    records, batch, owners = [], [], []
    for c in candidates:
        p = c.params(base)
        why = implausibility(p)
        records.append({'key': c.key, 'candidate': asdict(c), 'rejected': why})
        if why is None:
            ls = lanes(p, c.hypothesis)
            batch += ls
            owners.append((len(records) - 1, len(ls)))
    results = analyse_points(batch, settings) if batch else []
    start = 0
    for index, n in owners:
        records[index].update(score(results[start:start + n]))
        start += n
    return records


# -- the robust score ---------------------------------------------------------------------------

CONTINUATION = ('up', 'down')


@dataclass(frozen=True)
class Robustness:
    """
    How ``evaluate_robust`` scores a candidate.

    ``nudges`` copies of the candidate, each calibration coordinate (k33, bearing ratio, kappa,
    forcing scale) multiplied by 1 + ``nudge_size`` u, u uniform in [-1, 1] from
    ``numpy.random.default_rng([seed, j])`` for nudge j (the same factors for every candidate:
    common random numbers); ``nudge_size`` 0 gives identical copies. Each copy is scored on the
    branches: 'fresh' (static equilibrium), 'ic1' .. 'ic<initial_conditions>' (seeded starts,
    ``seeded_starts``), and 'up', 'down' when ``continuation`` (each point starting from the
    previous point's final state, as ``study.sweep``). A copy's score is the mean over its
    branches; the candidate reports mean, standard error and quartiles over the copies.
    ``z``: the confidence multiple of ``rank``.
    """

    nudges: int = 4
    nudge_size: float = 1e-3
    initial_conditions: int = 2
    continuation: bool = True
    seed: int = 2026
    z: float = 2.0

    def __post_init__(self):
        if int(self.nudges) != self.nudges or self.nudges < 1:
            raise ValueError(f'nudges must be an integer >= 1, got {self.nudges!r}')
        if not 0 <= self.nudge_size < 0.5:
            raise ValueError(f'nudge_size must be in [0, 0.5), got {self.nudge_size!r}')
        if int(self.initial_conditions) != self.initial_conditions or \
                self.initial_conditions < 0:
            raise ValueError('initial_conditions must be an integer >= 0, '
                             f'got {self.initial_conditions!r}')
        if not self.z > 0:
            raise ValueError(f'z must be > 0, got {self.z!r}')

    @property
    def branches(self) -> tuple[str, ...]:
        """Return the branch names scored per nudge."""
        return (('fresh',) + tuple(f'ic{k}' for k in range(1, self.initial_conditions + 1))
                + (CONTINUATION if self.continuation else ()))

    @property
    def tag(self) -> str:
        """Return a short text naming these settings (part of a robust record's key)."""
        return (f'n{self.nudges}:d{self.nudge_size:g}:ic{self.initial_conditions}:'
                f'c{int(self.continuation)}:seed{self.seed}')


def nudged(candidate: Candidate, j: int, robustness: Robustness) -> Candidate:
    """Return nudge ``j`` of ``candidate`` (``Robustness``)."""
    u = np.random.default_rng([robustness.seed, j]).uniform(-1.0, 1.0, 4)
    f = 1.0 + robustness.nudge_size * u
    c = candidate
    return Candidate(c.hypothesis, c.k33 * f[0], c.bearing_ratio * f[1], c.kappa * f[2],
                     c.forcing_scale * f[3])


def seeded_starts(params: GearParams, robustness: Robustness) -> NDArray[np.float64]:
    """
    Return the states, shape (6, initial_conditions), of the 'ic1' .. 'icK' branches.

    ``study.initial_conditions`` (the core's attractor-search box: z5 within 2 b of the static
    equilibrium, z6 within +-1, the bearings near theirs) with ``robustness.seed``, less its
    start 0 (the static equilibrium, the 'fresh' branch). The same seed at every point gives
    the same relative start along a study line.
    """
    n = robustness.initial_conditions
    return initial_conditions(params, n + 1, robustness.seed)[:, 1:]


def _line_order(study):
    """
    Return the points of one study's continuation line: (value, slot), sorted by value.

    Slots index the study's part of ``lanes``: 'grid', i or 'sample', i.
    """
    pts = [(float(v), ('grid', i)) for i, v in enumerate(grid(study))]
    pts += [(float(v), ('sample', i)) for i, (v, _) in enumerate(study.samples)]
    return sorted(pts, key=lambda p: p[0])


def continuation(lines: Sequence[Sequence[GearParams]], settings: StudySettings,
                 direction: str = 'up') -> list[list[PointResult]]:
    """
    Run continuation sweeps of many lines in lockstep; return their results per line.

    Each point starts from the final state of the point before it on its line (the static
    equilibrium for the first one, or after a non-finite state), exactly as ``study.sweep``
    modes 'up' / 'down'. All lines' k-th points run as one batch of ``analyse_points`` (lanes
    are independent: the same result as one sweep per line).

    Parameters
    ----------
    lines : sequence of sequences of GearParams
        Each line in increasing order of the swept parameter.
    settings : StudySettings
        Run lengths, in forcing periods.
    direction : {'up', 'down'}, optional
        'up' walks each line upwards, 'down' downwards.

    Returns
    -------
    list of list of PointResult
        Per line, in its given (increasing) order.

    """
    if direction not in CONTINUATION:
        raise ValueError(f'unknown direction {direction!r} (known: {", ".join(CONTINUATION)})')
    walks = [list(line) if direction == 'up' else list(line)[::-1] for line in lines]
    out = [[] for _ in lines]
    states = [None] * len(lines)
    for k in range(max((len(w) for w in walks), default=0)):
        active = [i for i, w in enumerate(walks) if k < len(w)]
        params = [walks[i][k] for i in active]
        state = np.stack([static_equilibrium(p) if states[i] is None else states[i]
                          for i, p in zip(active, params)], axis=1)
        for i, r in zip(active, analyse_points(params, settings, state=state)):
            out[i].append(r)
            states[i] = r.final_state if np.all(np.isfinite(r.final_state)) else None
    return [o if direction == 'up' else o[::-1] for o in out]


def _lanes_from_lines(line_results):
    """Reorder per-study continuation results (``_line_order``) into the order of ``lanes``."""
    grids, samples = [], []
    for study, results in zip(STUDIES, line_results):
        g = [None] * GRID_POINTS[study.name]
        s = [None] * len(study.samples)
        for (_, (kind, i)), r in zip(_line_order(study), results):
            (g if kind == 'grid' else s)[i] = r
        grids += g
        samples += s
    return grids + samples


def summarise(values: ArrayLike) -> dict[str, float]:
    """
    Return mean, standard error (NaN for one value), quartiles, min and max of ``values``.

    The keys: 'score', 'score_stderr', 'score_q25', 'score_q75', 'score_min', 'score_max'.
    """
    v = np.asarray(values, dtype=float)
    se = float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float('nan')
    q25, q75 = np.percentile(v, [25, 75])
    return {'score': float(v.mean()), 'score_stderr': se, 'score_q25': float(q25),
            'score_q75': float(q75), 'score_min': float(v.min()), 'score_max': float(v.max())}


def robust_key(candidate: Candidate, robustness: Robustness) -> str:
    """Return the key of a candidate's robust record (candidate key plus settings tag)."""
    return f'{candidate.key}|{robustness.tag}'


def evaluate_robust(candidates: Iterable[Candidate], settings: StudySettings = SEARCH_SETTINGS,
                    robustness: Robustness = Robustness(),
                    base: Optional[GearParams] = None) -> list[Record]:
    """
    Robust score of each candidate (``Robustness``); return one record (dict) per candidate.

    Parameters
    ----------
    candidates : iterable of Candidate
        The candidates.
    settings : StudySettings, optional
        Run lengths, in forcing periods.
    robustness : Robustness, optional
        Nudges and branches.
    base : GearParams, optional
        The parameters the candidates' constants are applied to (default: the seed preset).

    Returns
    -------
    list of dict
        'key' (``robust_key``), 'candidate', 'rejected' (the reason if any nudge is
        implausible), 'robustness' (the settings), the ``summarise`` fields over the per-nudge
        scores ('score' is their mean), 'nudge_scores' (per nudge, mean over branches),
        'branch_scores' (per branch, mean over nudges), and the label sequences and samples of
        nudge 0 per branch ('sweeps', 'samples').

    """
    base = preset('seed') if base is None else base
    rb = robustness
    records, runs = [], []          # runs: (record index, nudge, hypothesis, params)
    for c in candidates:
        rec = {'key': robust_key(c, rb), 'candidate': asdict(c), 'rejected': None,
               'robustness': asdict(rb)}
        copies = [nudged(c, j, rb).params(base) for j in range(rb.nudges)]
        whys = [w for w in map(implausibility, copies) if w]
        rec['rejected'] = whys[0] if whys else None
        records.append(rec)
        if not whys:
            runs += [(len(records) - 1, j, c.hypothesis, p) for j, p in enumerate(copies)]
    branch_results = {}              # (run index, branch) -> results in lanes order
    batch, owners = [], []
    for n, (_, _, h, p) in enumerate(runs):
        ls = lanes(p, h)
        starts = [seeded_starts(q, rb) for q in ls]
        batch += [(q, static_equilibrium(q)) for q in ls]
        owners.append((n, 'fresh', len(ls)))
        for k in range(rb.initial_conditions):
            batch += [(q, z[:, k]) for q, z in zip(ls, starts)]
            owners.append((n, f'ic{k + 1}', len(ls)))
    if batch:
        results = analyse_points([q for q, _ in batch], settings,
                                 state=np.stack([z for _, z in batch], axis=1))
        start = 0
        for n, branch, size in owners:
            branch_results[n, branch] = results[start:start + size]
            start += size
    if rb.continuation and runs:
        lines = [[study_point(p, study, v, h) for v, _ in _line_order(study)]
                 for _, _, h, p in runs for study in STUDIES]
        for direction in CONTINUATION:
            done = continuation(lines, settings, direction)
            for n in range(len(runs)):
                branch_results[n, direction] = _lanes_from_lines(
                    done[len(STUDIES) * n:len(STUDIES) * (n + 1)])
    per_record = {}
    for n, (index, j, _, _) in enumerate(runs):
        scored = {b: score(branch_results[n, b]) for b in rb.branches}
        per_record.setdefault(index, []).append((j, scored))
    for index, nudges in per_record.items():
        nudges.sort(key=lambda t: t[0])
        per_nudge = [float(np.mean([s['score'] for s in scored.values()]))
                     for _, scored in nudges]
        rec = records[index]
        rec.update(summarise(per_nudge))
        rec['nudge_scores'] = per_nudge
        rec['branch_scores'] = {b: float(np.mean([scored[b]['score'] for _, scored in nudges]))
                                for b in rb.branches}
        first = nudges[0][1]
        rec['sweeps'] = {b: s['sweeps'] for b, s in first.items()}
        rec['samples'] = {b: [x['predicted'] for x in s['samples']] for b, s in first.items()}
    return records


def distinguishable(a: Record, b: Record, z: float = 2.0) -> bool:
    """
    Return whether two scored records differ by more than their spread allows.

    |mean_a - mean_b| > z sqrt(se_a^2 + se_b^2); a record without a finite standard error
    (one run, or a plain ``evaluate`` record) is indistinguishable from any other unless both
    have zero spread and different means.
    """
    diff = abs(a['score'] - b['score'])
    se_a, se_b = (r.get('score_stderr', float('nan')) for r in (a, b))
    if not (np.isfinite(se_a) and np.isfinite(se_b)):
        return False
    return diff > z * np.hypot(se_a, se_b)


def lower_bound(record: Record, z: float = 2.0) -> float:
    """Return mean - z * standard error of a scored record (-inf without a finite error)."""
    se = record.get('score_stderr', float('nan'))
    return record['score'] - z * se if np.isfinite(se) else -np.inf


def rank(records: Iterable[Record], z: float = 2.0) -> list[Record]:
    """
    Rank scored records: best first by ``lower_bound``, grouped into tiers of ties.

    Rejected or unscored records are dropped. Tier 1 is the best record and every other one
    not ``distinguishable`` from it; tier 2 starts at the best record left, and so on. The
    order (and 'rank', 1-based) is by tier, then by ``lower_bound`` within a tier, so a rank
    never puts a record above one of a better tier. Returns new dicts with 'rank', 'tier' and
    'tier_size' added; a candidate wins robustly (``robust_winner``) only when it is alone in
    tier 1.
    """
    scored = [dict(r) for r in records if r.get('rejected') is None and 'score' in r]
    scored.sort(key=lambda r: (-lower_bound(r, z), -r['score'], r['key']))
    tier, left = 0, list(range(len(scored)))
    while left:
        tier += 1
        leader = scored[left[0]]
        members = [i for i in left if i == left[0] or not distinguishable(leader, scored[i], z)]
        for i in members:
            scored[i]['tier'] = tier
            scored[i]['tier_size'] = len(members)
        left = [i for i in left if i not in members]
    scored.sort(key=lambda r: (r['tier'], -lower_bound(r, z), -r['score'], r['key']))
    for i, r in enumerate(scored, start=1):
        r['rank'] = i
    return scored


def robust_winner(ranked: Sequence[Record]) -> Optional[Record]:
    """Return the record that wins robustly (alone in tier 1 of ``rank``), or None."""
    return ranked[0] if ranked and ranked[0]['tier_size'] == 1 else None


def search_space(hypothesis_name: str, space: str = 'grid') -> list[Candidate]:
    """
    Return the candidates of one hypothesis (README: 'Reproduction').

    'grid': a coarse grid; 'sobol': SOBOL_POINTS scrambled-Sobol points (seeded, so the same
    every run) over wider ranges: k33 in [1.2, 8], bearing ratio in [1.25, 5], kappa in
    [0, 0.35], and for 'forcing-scale' a log-uniform scale in [0.3, 10] with k33 in [1, 6].
    The hypotheses beyond 'as-printed' and 'forcing-scale' search the 'as-printed' space.
    """
    hypothesis(hypothesis_name)
    if space == 'sobol':
        from scipy.stats import qmc
        u = qmc.Sobol(d=4, scramble=True, seed=2026).random(SOBOL_POINTS)
        out = []
        for a, b, c, d in np.round(u, 4):
            if hypothesis_name != 'forcing-scale':
                out.append(Candidate(hypothesis_name, round(1.2 + 6.8 * a, 3),
                                     round(1.25 + 3.75 * b, 3), round(0.35 * c, 3)))
            else:
                out.append(Candidate(hypothesis_name, round(1.0 + 5.0 * a, 3),
                                     round(1.25 + 3.75 * b, 3), round(0.35 * c, 3),
                                     round(float(0.3 * (10 / 0.3) ** d), 3)))
        return out
    if space != 'grid':
        raise ValueError(f'unknown search space {space!r} (known: {", ".join(SPACES)})')
    if hypothesis_name != 'forcing-scale':
        return [Candidate(hypothesis_name, k33, r, kappa)
                for k33 in (1.0, 2.0, 3.0, 3.5, 4.0, 4.5, 5.0, 6.0, 8.0)
                for r in (1.5, 2.0, 3.0) for kappa in (0.0, 0.1, 0.2, 0.3)]
    return [Candidate('forcing-scale', k33, r, kappa, s)
            for k33 in (1.0, 1.5, 2.0) for r in (2.0, 3.0) for kappa in (0.1, 0.2)
            for s in (2.0, 4.0, 6.0, 8.0, 10.0)]
