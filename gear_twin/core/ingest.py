"""
The one way received sample batches reach a ``window.WindowTracker``, live and offline.

The live monitor and the offline re-analysis both feed their trackers through ``StreamIngest``.
Every batch, already in the tracker's row layout (``streams.STATE`` or ``streams.SERIES``), is
checked before the tracker sees it; the policy:

- a batch received before the first parameter announcement is not analysed (counted);
- rows before ``from_cycle`` (where an analysis chooses to start) are skipped;
- a batch equal to one of the last ``RECENT_BATCHES`` accepted (a repeated delivery) is
  dropped and counted, so a repeat does not break the stream;
- rows holding NaN or inf are dropped and counted: the rows before the first of them are
  analysed, the window resets there (the reason names the non-finite samples), the finite rows
  after it go on (a gap among them resets the window as any gap does);
- rows the model rejects (ValueError, ArithmeticError from the tracker) reset the window.

``add`` returns what happened (``Ingested``): the WindowEvents that became due and, for the
caller's log, one line on what was dropped. The counters (``IngestCounts``) add up over the
stream, for a report. ``add_batches`` ingests many consecutive batches at once (a recording's):
the same events, counters and resets as ``add`` batch by batch, in fewer tracker calls.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from . import streams
from .window import CYCLE_TOL, WindowEvent, WindowTracker

RECENT_BATCHES = 16
"""Accepted batches remembered to recognise a repeated one."""
BLOCK_ROWS = 1 << 16
"""Most rows ``add_batches`` hands to the tracker in one call (whole batches; at least one)."""


@dataclass
class IngestCounts:
    """Counters over a stream: batches and rows received, analysed and dropped (and why)."""

    batches: int = 0
    rows: int = 0
    analysed_rows: int = 0
    early_rows: int = 0            # before the first parameters
    non_finite_rows: int = 0
    non_finite_batches: int = 0
    repeated_batches: int = 0
    rejected_batches: int = 0      # rejected by the model


@dataclass
class Ingested:
    """What one batch gave: due windows, and a line on what was dropped (None if nothing)."""

    events: list = field(default_factory=list)
    problem: Optional[str] = None
    kind: Optional[str] = None     # 'non-finite', 'repeated' or 'model' with ``problem``
    t_first: Optional[float] = None   # nondimensional time of the first row analysed
    t_last: Optional[float] = None    # ... and of the last


class StreamIngest:
    """
    Validate received batches and feed them to ``tracker`` (module docstring: the policy).

    ``source``: the received topic, named in the reset reasons and problem lines.
    """

    def __init__(self, tracker: WindowTracker, source: str) -> None:
        self.tracker = tracker
        self.source = source
        self.layout = tracker.layout
        self.counts = IngestCounts()
        self._recent = deque(maxlen=RECENT_BATCHES)

    def _repeated(self, rows: np.ndarray) -> bool:
        """Return whether ``rows`` equal a recently accepted batch; remember them if not."""
        key = (rows.shape, hash(rows.tobytes()))
        if key in self._recent:
            return True
        self._recent.append(key)
        return False

    def add(self, rows: np.ndarray, from_cycle: Optional[float] = None) -> Ingested:
        """
        Ingest one batch ``rows`` (n, len(layout)) in the tracker's layout; return Ingested.

        ``from_cycle``: rows at earlier forcing cycles are skipped (not counted as dropped).
        """
        rows = np.asarray(rows, dtype=float).reshape(-1, len(self.layout))
        counts, tracker = self.counts, self.tracker
        counts.batches += 1
        counts.rows += rows.shape[0]
        out = Ingested()
        if not rows.shape[0]:
            return out
        if self._repeated(rows):
            counts.repeated_batches += 1
            out.problem, out.kind = (f'a repeated {self.source} batch ({rows.shape[0]} rows) '
                                     'dropped'), 'repeated'
            return out
        cycle = self.layout['cycle']
        finite = np.isfinite(rows).all(axis=1)
        bad = np.flatnonzero(~finite)
        if bad.size:
            counts.non_finite_rows += int(bad.size)
            counts.non_finite_batches += 1
        if tracker.params is None:
            counts.early_rows += int(finite.sum())
            return out
        if from_cycle is not None:
            keep = rows[:, cycle] >= from_cycle - CYCLE_TOL
            rows, finite = rows[keep], finite[keep]
            bad = np.flatnonzero(~finite)
        if not bad.size:
            out.events = self._feed(rows, out)
            return out
        first = rows[bad[0]]
        why = (f'{bad.size} non-finite sample(s) on {self.source} (first at cycle '
               f'{float(first[cycle]):g}, t {float(first[self.layout["t"]]):g}): dropped')
        out.events = self._feed(rows[:bad[0]], out)
        tracker.reset(why)
        rest = rows[bad[0]:]
        out.events += self._feed(rest[finite[bad[0]:]], out)
        if out.problem is None:
            out.problem, out.kind = f'window reset: {why}', 'non-finite'
        return out

    def add_batches(self, batches: Sequence[np.ndarray],
                    from_cycle: Optional[float] = None) -> Ingested:
        """
        Ingest consecutive batches (each (n, len(layout))) as ``add`` would one by one.

        Returns one Ingested: all due events in order, the last problem line, the first and last
        analysed times. The events, counters and resets are those of ``add`` batch by batch:
        runs of plain batches (finite, not repeated, valid parameters in every row, continuous
        within themselves) go to the tracker together, cut where two of them do not join (there
        ``tracker.add`` resets as it would between them); any other batch goes through ``add``.
        The tests that make a batch plain run on all the batches at once (``_plain_batches``).
        """
        out = Ingested()
        batches = [np.asarray(rows, dtype=float).reshape(-1, len(self.layout))
                   for rows in batches]
        plain, joins = self._plain_batches(batches, from_cycle)
        run, size = [], 0              # the current run's rows after from_cycle, their count
        for i, rows in enumerate(batches):
            # a plain batch is remembered for the repeat test (as ``add`` remembers every batch
            # it does not find repeated) and counted; a repeated one is left to add, which
            # counts it
            if plain[i] is not None and not self._repeated(rows):
                self.counts.batches += 1
                self.counts.rows += rows.shape[0]
                if run and (not joins[i] or size + plain[i].shape[0] > BLOCK_ROWS):
                    self.merge(out, self._block(run))
                    run, size = [], 0
                run.append(plain[i])
                size += plain[i].shape[0]
            else:
                if run:
                    self.merge(out, self._block(run))
                    run, size = [], 0
                self.merge(out, self.add(rows, from_cycle))
        if run:
            self.merge(out, self._block(run))
        return out

    def _plain_batches(self, batches, from_cycle):
        """
        Return (fed or None per batch, joins per batch): which batches ``add`` hands whole.

        ``fed``: the batch's rows after ``from_cycle`` (what ``add`` feeds), None when ``add``
        would not feed the batch whole: no parameters yet, no rows, a non-finite one, no row
        the tracker keeps (from its since_cycle), a break among those or a row whose parameters
        the model rejects. ``joins[i]``: the rows batch i - 1 keeps continue into those batch i
        keeps (``tracker.broken``). The repeat test is left to the caller (it is sequential).
        Computed on the batches' concatenation, column by column: the same elementwise tests
        as batch by batch.
        """
        n = len(batches)
        tracker, layout = self.tracker, self.layout
        if tracker.params is None or not n:
            return [None] * n, np.zeros(n, bool)
        sizes = np.array([b.shape[0] for b in batches])
        bounds = np.concatenate([[0], np.cumsum(sizes)])
        rows = np.concatenate(batches) if n > 1 else batches[0]
        cycles = rows[:, layout['cycle']]
        fed = None if from_cycle is None else cycles >= from_cycle - CYCLE_TOL
        keep = cycles >= tracker.since_cycle - CYCLE_TOL
        if fed is not None:
            keep &= fed

        def per_batch(count):
            """Return the per-batch sums of a per-row 0/1 array."""
            c = np.concatenate([[0], np.cumsum(count)])
            return c[bounds[1:]] - c[bounds[:-1]]

        non_finite = per_batch(~np.isfinite(rows).all(axis=1))
        kept = np.flatnonzero(keep)                   # batch i keeps rows[kept[ka[i]:kb[i]]]
        k_bounds = np.concatenate([[0], np.cumsum(per_batch(keep))])
        ka, kb = k_bounds[:-1], k_bounds[1:]
        brk = tracker.broken(cycles[kept], rows[kept, layout['t']])
        b_cum = np.concatenate([[0], np.cumsum(brk)])
        inner = b_cum[np.maximum(kb - 1, ka)] - b_cum[ka]  # breaks between a batch's own rows
        candidate = (sizes > 0) & (non_finite == 0) & (kb > ka) & (inner == 0)
        joins = np.zeros(n, bool)
        later = np.flatnonzero((ka[1:] > 0) & (kb[1:] > ka[1:])) + 1
        joins[later] = ~brk[ka[later] - 1]
        if candidate.any():
            candidate &= self._batches_valid(rows, kept, ka, kb, candidate)
        out = [None] * n
        for i in np.flatnonzero(candidate):
            a, b = bounds[i], bounds[i + 1]
            out[i] = rows[a:b] if fed is None else rows[a:b][fed[a:b]]
        return out, joins

    def _batches_valid(self, rows, kept, ka, kb, candidate):
        """
        Return, per batch, whether the model accepts the parameters of every row it keeps.

        ``tracker.rows_valid`` on each candidate batch's kept rows ``rows[kept[ka:kb]]`` (the
        others: False), through the runs of equal parameters of all the candidates at once.
        """
        tracker = self.tracker
        valid = np.zeros(ka.size, bool)
        if tracker.mode != 'twin':
            valid[candidate] = True
            return valid
        which = np.flatnonzero(candidate)
        at = kept[np.repeat(candidate, kb - ka)]
        keys = np.stack([rows[at, streams.STATE['omega']], rows[at, streams.STATE['backlash']]],
                        axis=1)
        row_ok = np.ones(at.size, bool)
        cuts = np.concatenate([[0], np.flatnonzero(np.any(keys[1:] != keys[:-1], axis=1)) + 1,
                               [at.size]])
        for a, b in zip(cuts[:-1], cuts[1:]):
            if not tracker.rows_valid(rows[at[a]:at[a] + 1]):
                row_ok[a:b] = False
        bad = np.concatenate([[0], np.cumsum(~row_ok)])
        lengths = kb[which] - ka[which]
        ends = np.cumsum(lengths)
        valid[which] = bad[ends] == bad[ends - lengths]
        return valid

    def _block(self, run):
        """Feed one block of plain batches that join (their rows after from_cycle)."""
        out = Ingested()
        rows = run[0] if len(run) == 1 else np.concatenate(run)
        out.events = self._feed(rows, out)
        return out

    @staticmethod
    def merge(out: Ingested, got: Ingested) -> None:
        """Add ``got`` (what a later batch gave) to ``out``, in place."""
        out.events.extend(got.events)
        if got.problem is not None:
            out.problem, out.kind = got.problem, got.kind
        if got.t_last is not None:
            out.t_first = got.t_first if out.t_first is None else out.t_first
            out.t_last = got.t_last

    def _feed(self, rows: np.ndarray, out: Ingested) -> list[WindowEvent]:
        """Give finite ``rows`` to the tracker; a model rejection resets it (said in ``out``)."""
        if not rows.shape[0]:
            return []
        try:
            events = self.tracker.add(rows)
        except (ValueError, ArithmeticError) as exc:
            why = (f'{self.source} batch rejected by the model ({type(exc).__name__}: '
                   f'{exc})')
            self.tracker.reset(why)
            self.counts.rejected_batches += 1
            out.problem, out.kind = f'window reset: {why}', 'model'
            return []
        self.counts.analysed_rows += rows.shape[0]
        t = self.layout['t']
        out.t_first = float(rows[0, t]) if out.t_first is None else out.t_first
        out.t_last = float(rows[-1, t])
        return events
