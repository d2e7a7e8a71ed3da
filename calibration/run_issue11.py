"""
The small robust-scoring run of issue 11 (README, "Reproduction").

Candidates: the two presets ('seed' as an 'as-printed' candidate, 'seed-forcing-scaled' as a
'forcing-scale' one), the best two of each hypothesis in the earlier single-branch results
(``results.jsonl``, older core), and the best three of each hypothesis in the single-branch
screen of this core (``screen-issue11.jsonl``, written by
``gear-twin calibrate --space grid --results calibration/screen-issue11.jsonl``). Each is scored
robustly (``core.calibration.Robustness``: 4 nudges of 0.1 %, the static equilibrium and 2
seeded starts, up and down continuation) with the search settings, on a 2-worker LocalCluster.

Run: ``nice -n 19 ./run python calibration/run_issue11.py [WORKERS]``; writes
``calibration/robust-issue11.jsonl`` (resumable) and ``calibration/robust-issue11.md``.

Refinement: ``... run_issue11.py WORKERS refine NUDGES`` re-scores tier 1 of that ranking and
the ``seed`` preset with NUDGES nudges (same size, branches and seed) into
``calibration/robust-issue11-n<NUDGES>.jsonl`` / ``.md``.
"""

from dataclasses import replace
import os
import sys
import time

from gear_twin.core.calibration import HYPOTHESES, SEARCH_SETTINGS, Candidate, Robustness
from gear_twin.core.geometry import SEED_K33
from gear_twin.offline import campaign

HERE = os.path.dirname(os.path.abspath(__file__))
PRESETS = [Candidate('as-printed', SEED_K33, 1.652, 0.028),
           Candidate('forcing-scale', 5.33, 2.748, 0.255, 0.65)]
ROBUSTNESS = Robustness(nudges=4, nudge_size=1e-3, initial_conditions=2, continuation=True)


def candidates():
    """Return the presets and the best screened candidates per hypothesis (no duplicates)."""
    old = campaign.load(os.path.join(HERE, 'results.jsonl'))
    screen = campaign.load(os.path.join(HERE, 'screen-issue11.jsonl'))
    out = list(PRESETS)
    for h in HYPOTHESES:
        out += [campaign.candidate_of(r) for r in campaign.ranking(old, h)[:2]]
        out += [campaign.candidate_of(r) for r in campaign.ranking(screen, h)[:3]]
    seen, unique = set(), []
    for c in out:
        if c.key not in seen:
            seen.add(c.key)
            unique.append(c)
    return unique


def refined(nudges):
    """Return (candidates, Robustness) of the refinement: tier 1 and the seed, more nudges."""
    first = campaign.ranking(campaign.load(os.path.join(HERE, 'robust-issue11.jsonl')))
    cands = [campaign.candidate_of(r) for r in first if r['tier'] == 1]
    cands += [c for c in PRESETS[:1] if c not in cands]
    return cands, replace(ROBUSTNESS, nudges=nudges)


def main(workers=2, refine=None):
    """Run the robust scores and write the markdown summary."""
    name = 'robust-issue11' if refine is None else f'robust-issue11-n{refine}'
    path = os.path.join(HERE, name + '.jsonl')
    cands, rb = (candidates(), ROBUSTNESS) if refine is None else refined(refine)
    t0 = time.perf_counter()
    records = campaign.run([], path, workers=workers, chunk=1, settings=SEARCH_SETTINGS,
                           candidates=cands, robustness=rb,
                           progress=lambda n: print('.', end='', flush=True))
    wall = time.perf_counter() - t0
    core = records[0].get('core', {}) if records else {}
    ranked = campaign.ranking(records)
    lines = [f'# Robust scores, issue 11 ({len(records)} candidates, {rb.tag})', '',
             f"Core: commit {core.get('commit')}, uncommitted core diff "
             f"{core.get('core_diff_sha1')}; settings {SEARCH_SETTINGS}; "
             f'{wall:.0f} s this invocation on {workers} workers.', '',
             campaign.verdict_markdown(records, HYPOTHESES), '',
             '## All candidates, ranked (mean - 2 SE), tiers of ties', '',
             '| rank | tier (size) | score +- SE | IQR | min-max | key |',
             '|---|---|---|---|---|---|']
    for r in ranked:
        lines.append(f"| {r['rank']} | {r['tier']} ({r['tier_size']}) | {r['score']:.3f} +- "
                     f"{r['score_stderr']:.3f} | {r['score_q25']:.3f}-{r['score_q75']:.3f} | "
                     f"{r['score_min']:.3f}-{r['score_max']:.3f} | {r['key'].split('|')[0]} |")
    with open(os.path.join(HERE, name + '.md'), 'w') as f:
        f.write('\n'.join(lines) + '\n')
    print(f'\n{len(records)} records, {wall:.0f} s')


if __name__ == '__main__':
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2,
         int(sys.argv[3]) if len(sys.argv) > 3 and sys.argv[2] == 'refine' else None)
