"""
The calibration campaign: every candidate of the chosen hypotheses, chunked over a dask cluster.

Results are appended to a JSON-lines file as they arrive (gzip-compressed when its name ends in
``.gz``; one record per candidate, see
``core.calibration.evaluate``, or ``evaluate_robust`` with ``robustness``), so an interrupted run
resumes where it stopped: candidates whose key is already in the file are skipped (a robust
record's key carries its ``Robustness`` tag, so other robust settings are evaluated anew).
"""

from __future__ import annotations

from functools import partial
import gzip
from itertools import zip_longest
import hashlib
import json
import os
import subprocess
from typing import TYPE_CHECKING, Any, Callable, Iterable, Optional, Sequence
import zlib

from ..core.calibration import (SEARCH_SETTINGS, Candidate, evaluate, evaluate_robust, grid,
                                label_runs, predicted_boundaries, rank, robust_key,
                                search_space)
from ..core.published import STUDIES
from .distributed import chunked, run_chunks

if TYPE_CHECKING:
    from ..core.calibration import Robustness
    from ..core.published import Study
    from ..core.study import StudySettings

    Record = dict[str, Any]     # one candidate's record in a results file


def _open(path, mode):
    """Open a results file as text: gzip-compressed when its name ends in ``.gz``."""
    return gzip.open(path, mode + 't') if path.endswith('.gz') else open(path, mode)


def sibling(path: str, suffix: str) -> str:
    """Return the results file beside ``path`` with ``suffix`` before ``.jsonl`` (``.gz`` kept)."""
    gz = path.endswith('.gz')
    stem = path[:-3] if gz else path
    stem = stem[:-len('.jsonl')] if stem.endswith('.jsonl') else stem
    return stem + suffix + '.jsonl' + ('.gz' if gz else '')


def load(path: str) -> list[Record]:
    """Return the records saved so far (an unreadable tail, from a kill, is dropped)."""
    records = []
    if os.path.exists(path):
        with _open(path, 'r') as f:
            try:
                for line in f:
                    records.append(json.loads(line))
            except (json.JSONDecodeError, EOFError, gzip.BadGzipFile, zlib.error):
                pass
    return records


def core_version() -> dict[str, Optional[str]]:
    """
    Return the core the records come from: {'commit', 'core_diff_sha1'}.

    'commit': the git HEAD of the checkout gear_twin runs from (None outside git);
    'core_diff_sha1': SHA-1 of ``git diff HEAD -- gear_twin/core`` when the core has uncommitted
    changes (None when clean), so numbers from a core being edited are marked as such.
    """
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

    def git(*args):
        return subprocess.run(['git', '-C', root, *args], capture_output=True,
                              check=True).stdout
    try:
        commit = git('rev-parse', 'HEAD').decode().strip()
        diff = git('diff', 'HEAD', '--', 'gear_twin/core')
    except (OSError, subprocess.CalledProcessError):
        return {'commit': None, 'core_diff_sha1': None}
    return {'commit': commit, 'core_diff_sha1': hashlib.sha1(diff).hexdigest() if diff else None}


def interleaved(hypotheses: Iterable[str], spaces: Sequence[str]) -> list[Candidate]:
    """
    Return the candidates of the ``spaces`` of the ``hypotheses``, taken in turn.

    The first of each hypothesis, then the second ...: a run cut short by ``limit`` or a kill has
    covered every hypothesis evenly.
    """
    per_hypothesis = ([c for sp in spaces for c in search_space(h, sp)] for h in hypotheses)
    return [c for turn in zip_longest(*per_hypothesis) for c in turn if c is not None]


def run(hypotheses: Iterable[str], path: str, scheduler: Optional[str] = None,
        workers: Optional[int] = None, chunk: int = 2,
        settings: StudySettings = SEARCH_SETTINGS,
        progress: Optional[Callable[[int], object]] = None, limit: Optional[int] = None,
        candidates: Optional[Sequence[Candidate]] = None, spaces: Sequence[str] = ('grid',),
        robustness: Optional[Robustness] = None) -> list[Record]:
    """
    Evaluate the candidates not yet in ``path``; return all records.

    Parameters
    ----------
    hypotheses : iterable of str
        Hypothesis names (``calibration.HYPOTHESES``).
    path : str
        The JSON-lines results file, appended to (gzip when it ends in ``.gz``).
    scheduler : str, optional
        A dask scheduler address; None for a local cluster (``distributed.run_chunks``).
    workers : int, optional
        Workers of the local cluster.
    chunk : int, optional
        Candidates per task.
    settings : StudySettings, optional
        Run lengths, in forcing periods.
    progress : callable, optional
        Called with the number of records of each finished task.
    limit : int, optional
        Evaluate at most this many candidates.
    candidates : sequence of Candidate, optional
        The candidates, in their order; default ``interleaved(hypotheses, spaces)``.
    spaces : sequence of str, optional
        Search spaces (``calibration.SPACES``).
    robustness : calibration.Robustness, optional
        For the robust score (``evaluate_robust``); None for the single fresh-branch score
        (``evaluate``).

    Returns
    -------
    list of dict
        The records of ``path`` (loaded and new), each new one with 'core'
        (``core_version``).

    """
    records = load(path)
    done = {r['key'] for r in records}
    pool = candidates if candidates is not None else interleaved(hypotheses, spaces)
    key = (lambda c: c.key) if robustness is None else (lambda c: robust_key(c, robustness))
    todo = [c for c in pool if key(c) not in done]
    if limit is not None:
        todo = todo[:limit]
    fn = partial(evaluate, settings=settings) if robustness is None else \
        partial(evaluate_robust, settings=settings, robustness=robustness)
    if todo:
        core = core_version()
        with _open(path, 'a') as f:
            for _, recs in run_chunks(fn, chunked(todo, chunk), scheduler, workers):
                for rec in recs:
                    rec['core'] = core
                    f.write(json.dumps(rec) + '\n')
                    records.append(rec)
                f.flush()
                if progress:
                    progress(len(recs))
    return records


def ranking(records: Iterable[Record], hypothesis: Optional[str] = None,
            z: float = 2.0) -> list[Record]:
    """
    Return the scored records, best first (optionally of one hypothesis): ``calibration.rank``.

    Robust records rank by mean - z standard errors, with tiers of indistinguishable
    candidates ('tier', 'tier_size'); plain records (no standard error) by their score, all in
    one tier.
    """
    chosen = [r for r in records
              if hypothesis is None or r['candidate']['hypothesis'] == hypothesis]
    if all('score_stderr' not in r for r in chosen):
        ranked = sorted((dict(r) for r in chosen if r.get('rejected') is None and 'score' in r),
                        key=lambda r: -r['score'])
        for i, r in enumerate(ranked, start=1):
            r.update(rank=i, tier=1, tier_size=len(ranked))
        return ranked
    return rank(chosen, z)


def screen_agreement(screen: Sequence[Record], robust: Sequence[Record],
                     hypotheses: Iterable[str], z: float = 2.0) -> dict[str, dict[str, Any]]:
    """
    Compare a single-branch screen with robust scores of the same candidates, per hypothesis.

    ``screen``: plain records (``evaluate``); ``robust``: robust records (``evaluate_robust``);
    candidates match by their constants. Per hypothesis with matched candidates a dict: 'n',
    'spearman' (scipy's rank correlation of the two scores), 'best' (the key of the hypothesis's
    robust best: the first of ``ranking(robust, hypothesis)``), 'best_screen_rank' (where the
    screen ranked it among that hypothesis's candidates, 1 = the screen's best), 'tier1' (how
    many of the hypothesis's candidates share tier 1 of the robust ranking of all) and
    'tier1_worst_screen_rank' (the screen's worst rank among them, None without any): a
    two-stage campaign that takes the screen's best K per hypothesis robustly misses a tier-1
    candidate exactly when K is below that rank.
    """
    from scipy.stats import spearmanr
    screen_rank, screen_score = {}, {}
    for h in hypotheses:
        for r in ranking(screen, h):
            key = candidate_of(r).key
            screen_rank[key], screen_score[key] = r['rank'], r['score']
    tier1 = {candidate_of(r).key for r in ranking(robust, z=z) if r['tier'] == 1}
    rows = {}
    for h in hypotheses:
        ranked = [r for r in ranking(robust, h, z) if candidate_of(r).key in screen_rank]
        if not ranked:
            continue
        keys = [candidate_of(r).key for r in ranked]
        best = ranked[0]
        first = [screen_rank[k] for k in keys if k in tier1]
        rows[h] = {'n': len(ranked),
                   'spearman': float(spearmanr([screen_score[k] for k in keys],
                                               [r['score'] for r in ranked])[0])
                   if len(ranked) > 2 else None,
                   'best': best['key'], 'best_screen_rank': screen_rank[candidate_of(best).key],
                   'tier1': len(first), 'tier1_worst_screen_rank': max(first, default=None)}
    return rows


def candidate_of(record: Record) -> Candidate:
    """Rebuild the Candidate of a record."""
    return Candidate(**record['candidate'])


def rescore(records: Sequence[Record], hypotheses: Iterable[str], best: int, path: str,
            scheduler: Optional[str] = None, workers: Optional[int] = None,
            robustness: Optional[Robustness] = None, settings: Optional[StudySettings] = None,
            suffix: str = '.rescored') -> tuple[list[Record], str]:
    """
    Re-run the ``best`` candidates of each hypothesis with other settings or robustly.

    ``settings``: default the full ``StudySettings``; robustly when ``robustness`` is given
    (the second stage of a campaign: a single-branch screen picks, the robust score ranks).

    The records go to ``sibling(path, suffix)`` (resumed like ``run``); return (records, file).
    """
    from ..core.study import StudySettings
    candidates = [candidate_of(r) for h in hypotheses for r in ranking(records, h)[:best]]
    out = sibling(path, suffix)
    return run([], out, scheduler, workers, 1, settings=settings or StudySettings(),
               candidates=candidates, robustness=robustness), out


def refine_tier1(records: Sequence[Record], path: str, nudges: int,
                 scheduler: Optional[str] = None, workers: Optional[int] = None,
                 z: float = 2.0) -> tuple[list[Record], str]:
    """
    Score tier 1 of robust ``records`` again with ``nudges`` new nudged copies each.

    More copies narrow the standard error (4 nudges give it 3 degrees of freedom). The nudges
    are new ones (the records' seed + 1), common to the refined candidates: tier 1 was picked
    on the records' own nudges, and scoring on them again would carry that selection's luck
    into the refined means. The other robust settings are the records' (``robustness``). The
    records go to ``sibling(path, '.tier1-n<nudges>')`` (resumed like ``run``); return
    (records, file).
    """
    from ..core.calibration import Robustness
    first = [r for r in ranking(records, z=z) if r['tier'] == 1]
    if not first:
        raise ValueError('no robust records to refine')
    settings = dict(first[0]['robustness'], nudges=int(nudges))
    settings['seed'] += 1
    out = sibling(path, f'.tier1-n{int(nudges)}')
    return run([], out, scheduler, workers, 1, candidates=[candidate_of(r) for r in first],
               robustness=Robustness(**settings)), out


def _short(lab):
    if lab.startswith('period-'):
        return 'P' + lab.split('-')[1]
    return {'periodic (long)': 'P?', 'quasi-periodic': 'QP', 'intermittent': 'int'}.get(lab, lab)


def sequence(values: Iterable[float], labels: Iterable[str]) -> str:
    """Return a label sequence as text runs, e.g. 'P1 2.2-2.34 | chaos 2.36-2.52'."""
    return ' | '.join(f'{_short(lab)} {a:g}' + (f'-{b:g}' if b != a else '')
                      for a, b, lab in label_runs(values, labels))


def published_sequence(study: Study) -> str:
    """Return a published study's intervals in the form of ``sequence``."""
    return ' | '.join(f'{_short(lab)} {lo:g}-{hi:g}' for lo, hi, lab in study.intervals)


def published_boundaries(records: Sequence[Record], tolerance: float = 0.05,
                         z: float = 2.0) -> list[dict[str, Any]]:
    """
    Return where the published boundaries appear in the records' regime sequences.

    Every branch sequence of every scored record (nudge 0) counts. A boundary appears in a
    sequence when ``calibration.predicted_boundaries`` finds the same two labels next to each
    other within ``tolerance`` x the study's range of the published value. Per study, one dict
    per boundary ('study', 'boundary' as text, 'sequences' with it, 'total' sequences,
    'candidates' with it on every branch, 'best': the best ranked of those or None), then one
    'all' row for sequences with every boundary of the study, and 'most': the most boundaries of
    the study in one sequence.
    """
    ranked = ranking(records, z=z)
    out = []
    for study in STUDIES:
        values, span = grid(study), study.stop - study.start
        n = len(study.boundaries)
        seen = [0] * (n + 1)
        everywhere = [[] for _ in range(n + 1)]
        total, most = 0, 0
        for r in ranked:
            sweeps = r['sweeps'] if 'fresh' in r['sweeps'] else {'fresh': r['sweeps']}
            on_all = [True] * (n + 1)
            for sweep in sweeps.values():
                if study.name not in sweep:
                    continue
                total += 1
                hit = [p is not None and abs(p - v) <= tolerance * span
                       for v, _, _, p in predicted_boundaries(study, values, sweep[study.name])]
                hit.append(all(hit))
                most = max(most, sum(hit[:n]))
                for i, h in enumerate(hit):
                    seen[i] += h
                    on_all[i] &= h
            for i in range(n + 1):
                if on_all[i]:
                    everywhere[i].append(r)
        names = [f'{_short(below)} -> {_short(above)} at {value:g}'
                 for value, below, above in study.boundaries] + ['all of them']
        for i, name in enumerate(names):
            best = everywhere[i][0] if everywhere[i] else None
            out.append({'study': study.name, 'boundary': name, 'sequences': seen[i],
                        'total': total, 'candidates': len(everywhere[i]),
                        'best': None if best is None else
                        {'key': best['key'], 'score': best['score'],
                         'score_stderr': best.get('score_stderr'), 'tier': best['tier']}})
        out.append({'study': study.name, 'most': most, 'of': n})
    return out


def boundaries_markdown(rows: Iterable[dict[str, Any]], tolerance: float = 0.05) -> str:
    """Return ``published_boundaries``' rows as a markdown table (README: 'Reproduction')."""
    lines = [f'Published boundaries in the regime sequences (within {tolerance:g} x the '
             "study's range; every branch of nudge 0):", '',
             '| study | boundary | sequences | candidates, every branch | best of those |',
             '|---|---|---|---|---|']
    for row in rows:
        if 'most' in row:
            lines.append(f"| {row['study']} | most in one sequence | {row['most']} of "
                         f"{row['of']} | | |")
            continue
        b = row['best']
        best = '-' if b is None else (f"{b['key'].split('|')[0]}: {b['score']:.3f} +- "
                                      f"{b['score_stderr'] or 0:.3f}, tier {b['tier']}")
        lines.append(f"| {row['study']} | {row['boundary']} | {row['sequences']} of "
                     f"{row['total']} | {row['candidates']} | {best} |")
    return '\n'.join(lines)


def verdict_markdown(records: Sequence[Record], hypotheses: Iterable[str], branch: str = 'fresh',
                     z: float = 2.0) -> str:
    """
    Return README-ready markdown: per hypothesis its best robust record and regime sequences.

    One table row per hypothesis (best by ``ranking``: score mean +- standard error, quartiles,
    tier, the candidate's constants, the branch scores), then the sequences of nudge 0 on
    ``branch`` along both published lines beside the published ones.
    """
    lines = ['| hypothesis | best candidate | score (mean +- SE) | IQR | tier of all | '
             'fresh / ic / up / down |', '|---|---|---|---|---|---|']
    overall = {r['key']: r for r in ranking(records, z=z)}
    best = {}
    for h in hypotheses:
        ranked = ranking(records, h, z)
        if not ranked:
            continue
        r = best[h] = overall[ranked[0]['key']]
        c = r['candidate']
        bs = r.get('branch_scores', {})
        ic = [v for k, v in bs.items() if k.startswith('ic')]
        branches = ' / '.join('-' if v is None else f'{v:.2f}' for v in (
            bs.get('fresh'), sum(ic) / len(ic) if ic else None, bs.get('up'), bs.get('down')))
        lines.append(f"| {h} | k33 = {c['k33']:g}, r = {c['bearing_ratio']:g}, kappa = "
                     f"{c['kappa']:g}, s = {c['forcing_scale']:g} | {r['score']:.3f} +- "
                     f"{r.get('score_stderr', float('nan')):.3f} | "
                     f"{r.get('score_q25', float('nan')):.3f}-"
                     f"{r.get('score_q75', float('nan')):.3f} | {r['tier']} | {branches} |")
    for study in STUDIES:
        lines += ['', f'Along {study.parameter} ({study.name} study, {branch} branch of nudge 0):',
                  '', '| | sequence |', '|---|---|',
                  f'| published | {published_sequence(study)} |']
        values = grid(study)
        for h, r in best.items():
            sweeps = r['sweeps'][branch] if branch in r['sweeps'] else r['sweeps']
            if study.name in sweeps:
                lines.append(f'| {h} | {sequence(values, sweeps[study.name])} |')
    return '\n'.join(lines)
