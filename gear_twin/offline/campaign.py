"""
The calibration campaign: every candidate of the chosen hypotheses, chunked over a dask cluster.

Results are appended to a JSON-lines file as they arrive (one record per candidate, see
``core.calibration.evaluate``), so an interrupted run resumes where it stopped: candidates whose
key is already in the file are skipped.
"""

from functools import partial
import json
import os

from ..core.calibration import SEARCH_SETTINGS, Candidate, evaluate, search_space
from .distributed import chunked, run_chunks


def load(path):
    """Return the records saved so far (an unreadable trailing line, from a kill, is dropped)."""
    records = []
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                try:
                    records.append(json.loads(line))
                except json.JSONDecodeError:
                    break
    return records


def run(hypotheses, path, scheduler=None, workers=None, chunk=2, settings=SEARCH_SETTINGS,
        progress=None, limit=None, candidates=None, spaces=('grid',)):
    """
    Evaluate the candidates not yet in ``path``; return all records.

    The candidates are the ``spaces`` of the ``hypotheses``, or ``candidates`` when given.
    """
    records = load(path)
    done = {r['key'] for r in records}
    pool = candidates if candidates is not None else [c for h in hypotheses for sp in spaces
                                                      for c in search_space(h, sp)]
    todo = [c for c in pool if c.key not in done]
    if limit is not None:
        todo = todo[:limit]
    if todo:
        with open(path, 'a') as f:
            for _, recs in run_chunks(partial(evaluate, settings=settings),
                                      chunked(todo, chunk), scheduler, workers):
                for rec in recs:
                    f.write(json.dumps(rec) + '\n')
                    records.append(rec)
                f.flush()
                if progress:
                    progress(len(recs))
    return records


def ranking(records, hypothesis=None):
    """Return the scored records, best first (optionally of one hypothesis)."""
    scored = [r for r in records if r.get('rejected') is None and 'score' in r
              and (hypothesis is None or r['candidate']['hypothesis'] == hypothesis)]
    return sorted(scored, key=lambda r: -r['score'])


def candidate_of(record):
    """Rebuild the Candidate of a record."""
    return Candidate(**record['candidate'])


def rescore(records, hypotheses, best, path, scheduler=None, workers=None):
    """
    Re-run the ``best`` candidates of each hypothesis with the full ``StudySettings``.

    The records go to ``<path>.rescored.jsonl`` (resumed like ``run``); return (records, file).
    """
    from ..core.study import StudySettings
    candidates = [candidate_of(r) for h in hypotheses for r in ranking(records, h)[:best]]
    out = path.replace('.jsonl', '') + '.rescored.jsonl'
    return run([], out, scheduler, workers, 1, settings=StudySettings(),
               candidates=candidates), out
