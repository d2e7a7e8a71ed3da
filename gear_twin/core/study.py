"""
The source's study as functions: analyse points (many lanes at once) and sweep a parameter.

Each point: ``transient_periods`` forcing periods discarded, then ``record_periods`` periods with
the tangent system on (lambda_1, lambda_2 of the full 6-D system and lambda_mesh of the (z5, z6)
block), the Poincare section at phase 0, the local maxima of z5 and its range, then the
classifier. Exponents are per unit of nondimensional time t = omega_n tau.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Callable, Iterable, Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .analysis import (DEFAULT_PERIOD_RTOL, MAX_PERIOD, detect_period, detect_periods,
                       settle_test)
from .lyapunov import windowed_exponents
from .params import FIELD_INFO, STUDY_PARAMETERS, Z5, Z6
from .regime import ZERO_SIGMAS, classify, decided, indicators_from_section, zero_floor
from .stepper import DEFAULT_STEPS_PER_PERIOD, GearStepper, static_equilibrium

if TYPE_CHECKING:
    from .params import GearParams

SWEEP_MODES = ('fresh', 'up', 'down')

SECTION_Z5Z6 = slice(Z5, Z6 + 1)
"""The (z5, z6) columns of a Poincare section (n, 6) or (n, 6, lanes): its phase plane."""


SETTLE_CHUNK = 100
"""Periods between settle tests (``analysis.settle_test``); its period test reads the last one."""
MIN_SETTLE_SAMPLES = 20
"""Fewest section samples for a settle test (shorter runs stay unsettled)."""
TANGENT_SEED = 12345
SETTLE, TANGENT, RECORD, EXTEND, DONE = range(5)


@dataclass(frozen=True)
class StudySettings:
    """
    Run lengths and resolution of ``analyse_points``.

    Settling: from ``min_transient_periods`` on, every SETTLE_CHUNK periods, the settle test
    (``analysis.settle_test``) reads the Poincare section: settled as soon as the last chunk
    is periodic, or, for a non-periodic section, once it has been watched for
    ``stationary_periods`` and its two halves agree; else reported unsettled after
    ``transient_periods`` (the most periods settling may take; 0: no settling, record from the
    initial state). Then
    ``tangent_transient_periods`` with the tangent vectors renormalised every period but not
    counted (they align with the leading directions first), then ``record_periods`` recorded
    (section, history, z5 maxima, exponents). The span measured (exponents, Poincare section,
    0-1 test: one span for all three) goes on while the standard error of lambda_1 exceeds
    ``lle_rel_stderr`` |lambda_1| (and a third of the zero band's floor), up to
    ``max_record_periods`` in all (None: exactly ``record_periods``). A settled lane whose span
    is not periodic is followed on until ``continuation_periods`` periods were measured
    (0: off): a chaotic transient that ends meanwhile is found and dropped, and the record
    starts again on the orbit it ended on (``_measure_events``). Standard errors from the
    growths' own correlation (``lyapunov.windowed_exponents``).
    """

    transient_periods: int = 3000
    record_periods: int = 200
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD
    samples_per_period: int = 1     # time-history samples kept per period (1 = section only)
    period_rtol: float = DEFAULT_PERIOD_RTOL
    max_period: int = MAX_PERIOD
    max_peaks_per_period: int = 8
    min_transient_periods: int = 200
    stationary_periods: int = 1000
    tangent_transient_periods: int = 100
    max_record_periods: Optional[int] = None
    lle_rel_stderr: float = 0.01
    continuation_periods: int = 5000

    def __post_init__(self):
        for name in ('transient_periods', 'record_periods', 'steps_per_period',
                     'samples_per_period', 'max_period', 'max_peaks_per_period',
                     'min_transient_periods', 'tangent_transient_periods',
                     'stationary_periods', 'continuation_periods'):
            value = getattr(self, name)
            zero_ok = name in ('transient_periods', 'min_transient_periods',
                               'tangent_transient_periods', 'continuation_periods')
            if int(value) != value or value < (0 if zero_ok else 1):
                raise ValueError(f'{name} must be a positive integer, got {value!r}')
        if self.steps_per_period % self.samples_per_period:
            raise ValueError('samples_per_period must divide steps_per_period')
        if self.record_periods < 20:
            raise ValueError('record_periods must be >= 20 for the period and 0-1 tests')
        if self.max_record_periods is not None and (
                int(self.max_record_periods) != self.max_record_periods
                or self.max_record_periods < self.record_periods):
            raise ValueError('max_record_periods must be None or an integer >= record_periods, '
                             f'got {self.max_record_periods!r}')
        if not self.lle_rel_stderr > 0:
            raise ValueError(f'lle_rel_stderr must be > 0, got {self.lle_rel_stderr!r}')


CONVERGED = StudySettings(max_record_periods=50_000)
"""Settings for converged exponents at single points: lambda_1 recorded until its standard error
is 1 % of it, at most 50 000 periods. The seed's chaotic points need 6 000 - 30 000: at omega 2.52
a 20 000-period cap stopped at a 1.2 % error, and one realisation read 3.0 % (2.3 sigma) off a
100 000-period run."""


@dataclass
class PointResult:
    """Everything known about one point (nondimensional)."""

    omega: float
    backlash: float
    regime: str
    period: Optional[int]
    lle: float
    lle2: float
    lle_mesh: float
    zero_one: float
    confidence: float
    reason: str
    section: NDArray[np.float64] = field(repr=False)    # (record_periods, 6) last Poincare
    #                                                     samples of the span measured
    peaks: NDArray[np.float64] = field(repr=False)      # local maxima of z5 (record)
    history: NDArray[np.float64] = field(repr=False)    # (record_periods * spp, 6)
    final_state: NDArray[np.float64] = field(repr=False)    # (6,)
    local_lle: NDArray[np.float64] = field(repr=False)  # per-period lambda_1 (whole span)
    lle_stderr: float = float('nan')             # block-statistics standard errors
    lle2_stderr: float = float('nan')
    settled: Optional[bool] = None               # True / False; None: no settling asked for
    settle_periods: int = 0                      # periods to settle (or the maximum)
    exponent_periods: int = 0                    # periods the exponents average over
    z5_range: float = float('nan')               # z5 extent over the span measured
    transient_ended: Optional[int] = None        # periods from the start to the end of a
    #                                              transient seen while measuring (else None)

    def summary(self) -> dict[str, Any]:
        """Return the point in the project's JSON vocabulary."""
        return {'omega': self.omega, 'backlash': self.backlash, 'regime': self.regime,
                'period': self.period, 'lle': self.lle, 'lle_stderr': self.lle_stderr,
                'lle2': self.lle2, 'lle2_stderr': self.lle2_stderr,
                'lle_mesh': self.lle_mesh, 'confidence': self.confidence,
                'settled': self.settled}


class _Lane:
    """One lane's progress through settling, tangent transient, record and extension."""

    def __init__(self, settings, settle_max, index):
        s = settings
        self.index = index
        self.settle_max = settle_max
        if settle_max:
            self.phase, self.next_event = SETTLE, min(SETTLE_CHUNK, settle_max)
        elif s.tangent_transient_periods:
            self.phase, self.next_event = TANGENT, s.tangent_transient_periods
        else:
            self.phase, self.next_event = RECORD, s.record_periods
        self.buffer = []                  # settling: recent (z5, z6) section chunks
        self.settled, self.settle_periods = (None, 0)
        self.settle_reason = ''
        self.history, self.growth, self.section = [], [], []
        self.total_n, self.growth_sum = 0, np.zeros(3)
        self.span_periodic = True         # False once the span is known not to repeat
        self.discarded = []               # (periods, lambda_1) of spans that ended periodic
        self.result = None

    def restart(self):
        """Drop the span measured so far (it ended on a periodic orbit): record afresh."""
        self.history, self.growth, self.section = [], [], []
        self.total_n, self.growth_sum = 0, np.zeros(3)
        self.span_periodic = True

    def tail(self, n):
        """Return the last (up to) n section samples of the span, (n, 6)."""
        parts, have = [], 0
        for chunk in reversed(self.section):
            parts.append(chunk)
            have += chunk.shape[0]
            if have >= n:
                break
        return np.concatenate(parts[::-1])[-n:] if parts else np.empty((0, 6))


def _estimate(lane, interval):
    """
    Return (exponents (3,), stderr (3,)) of a lane's span (``windowed_exponents``).

    The standard error of lambda_1 and lambda_2 only (lambda_mesh's is not reported: NaN).
    """
    if not lane.growth:
        return np.full(3, np.nan), np.full(3, np.nan)
    g = np.concatenate(lane.growth)
    est = windowed_exponents(g[:, :2], interval)
    exps = g.sum(axis=0) / (g.shape[0] * interval)
    return exps, np.append(est.stderr, np.nan)


def analyse_points(params_list: Iterable[GearParams], settings: StudySettings = StudySettings(),
                   state: Optional[ArrayLike] = None,
                   progress: Optional[Callable[[int], object]] = None) -> list[PointResult]:
    """
    Analyse every parameter set of ``params_list`` as one batch (lanes run in parallel).

    Each lane settles, then goes through the tangent transient, record and extension on its own
    schedule (``StudySettings``); its trajectory, exponents and label are bit-identical
    whatever the other lanes of the batch (the kernel is deterministic per lane, a lane's
    tangent vectors restart from the same vectors when its tangent transient begins, and its
    decisions read its own data only).

    Parameters
    ----------
    params_list : iterable of GearParams
        One lane per parameter set (L lanes).
    settings : StudySettings, optional
        Run lengths (in forcing periods) and resolution.
    state : array_like, shape (6,) or (6, L), optional
        Initial state (z1..z6 in b_c, velocities per unit of nondimensional time); default the
        static equilibrium of each lane.
    progress : callable, optional
        Called with the number of forcing periods advanced after each chunk of the batch.

    Returns
    -------
    list of PointResult
        In the order of ``params_list``.

    """
    s = settings
    stepper = GearStepper(list(params_list), s.steps_per_period, state)
    L = stepper.n_lanes
    periods_t = 2.0 * np.pi / np.array([p.omega for p in stepper.lane_params])
    floors = [zero_floor(p) for p in stepper.lane_params]
    lanes = [_Lane(s, s.transient_periods, i) for i in range(L)]
    capacity = s.record_periods * s.max_peaks_per_period
    whole = _Group(stepper, lanes, capacity)
    # Settling lanes run without tangent vectors, the others with them: lanes move from the
    # plain group to the tangent group when they settle (their results do not depend on it).
    plain = whole.take([c for c, lane in enumerate(lanes) if lane.phase == SETTLE], capacity=1)
    tangent = whole.take([c for c, lane in enumerate(lanes) if lane.phase != SETTLE])
    if tangent.live:
        tangent.stepper.reset_tangent(range(len(tangent.live)), TANGENT_SEED)
    now = 0
    while True:
        for g in (plain, tangent):
            g.compact()
        active = [lane for g in (plain, tangent) for lane in g.live if lane.phase != DONE]
        if not active:
            break
        n = min(lane.next_event for lane in active) - now
        n = max(1, min(n, SETTLE_CHUNK))
        for g in (plain, tangent):
            if g.live:
                g.advance(n, s.steps_per_period // s.samples_per_period)
        now += n
        if progress:
            progress(n)
        _collect(plain, s, periods_t, floors)
        _collect(tangent, s, periods_t, floors)
        moving = _settle_events(plain, s, now)
        _measure_events(tangent, s, now, periods_t, floors)
        if moving:
            arriving = plain.take(moving)
            plain = plain.take([c for c in range(len(plain.live)) if c not in set(moving)])
            first = len(tangent.live)
            tangent = tangent.join(arriving)
            tangent.stepper.reset_tangent(range(first, len(tangent.live)), TANGENT_SEED)
            _measure_events(tangent, s, now, periods_t, floors)   # zero tangent transient
    return [lane.result for lane in lanes]


class _Group:
    """Lanes sharing one stepper (all with tangent vectors, or none), with their outputs."""

    def __init__(self, stepper, live, capacity, peaks=None, z5_range=None):
        n = len(live)
        self.stepper, self.live, self.capacity = stepper, list(live), capacity
        self.peaks = peaks if peaks is not None else (np.full((capacity, n), np.nan),
                                                      np.zeros(n, np.int64))
        self.z5_range = z5_range if z5_range is not None else \
            np.stack([np.full(n, np.inf), np.full(n, -np.inf)])
        self.res = None

    def take(self, cols, capacity=None):
        """
        Return a group of the columns ``cols`` (order kept).

        ``capacity``: the new group's peak rows (default this group's; at most as many). The
        settling group keeps one: its peaks are discarded when a lane starts recording, and one
        row keeps the kernel's peak memory going at a fraction of the copying.
        """
        cols = list(cols)
        capacity = self.capacity if capacity is None else min(capacity, self.capacity)
        if not cols:
            return _Group(None, [], capacity)
        return _Group(self.stepper.subset(cols), [self.live[c] for c in cols], capacity,
                      (np.ascontiguousarray(self.peaks[0][:capacity, cols]),
                       self.peaks[1][cols].copy()),
                      np.ascontiguousarray(self.z5_range[:, cols]))

    def _peak_rows(self, capacity):
        """Return the peak values with ``capacity`` rows (NaN rows added or rows dropped)."""
        extra = capacity - self.peaks[0].shape[0]
        if extra <= 0:
            return self.peaks[0][:capacity]
        return np.concatenate([self.peaks[0], np.full((extra, len(self.live)), np.nan)])

    def join(self, other):
        """Return a group of this group's lanes followed by ``other``'s, at this capacity."""
        if not other.live:
            return self
        if not self.live:
            return _Group(other.stepper, other.live, self.capacity,
                          (np.ascontiguousarray(other._peak_rows(self.capacity)),
                           other.peaks[1]), other.z5_range)
        return _Group(self.stepper.join(other.stepper), self.live + other.live, self.capacity,
                      (np.ascontiguousarray(np.concatenate(
                          [self.peaks[0], other._peak_rows(self.capacity)], axis=1)),
                       np.concatenate([self.peaks[1], other.peaks[1]])),
                      np.ascontiguousarray(np.concatenate([self.z5_range, other.z5_range],
                                                          axis=1)))

    def compact(self):
        """
        Drop the finished lanes before the next chunk.

        Copying the group's arrays costs less than stepping the finished lanes with the others:
        on the default sweep, waiting until they were a quarter of the group stepped 7 % more
        lane-periods and took 0.2 s (5 %) longer.
        """
        if any(lane.phase == DONE for lane in self.live):
            new = self.take([c for c, lane in enumerate(self.live) if lane.phase != DONE])
            self.__dict__.update(new.__dict__)

    def advance(self, n, record_every):
        """Advance every lane by n periods, keeping the records, growths and z5 extrema."""
        self.res = self.stepper.advance_periods(n, record_every=record_every, peaks=self.peaks,
                                                z5_range=self.z5_range)
        self.diverged = self.stepper.diverged()


def _collect(g, s, periods_t, floors):
    """File a group's last chunk into each lane's buffers; finish diverged lanes."""
    if not g.live or g.res is None:
        return
    spp = s.samples_per_period
    section = g.res.records[spp - 1::spp]
    for c, lane in enumerate(g.live):
        if lane.phase == DONE:
            continue
        if lane.phase == SETTLE:
            lane.buffer.append(section[:, SECTION_Z5Z6, c].copy())
        elif lane.phase in (RECORD, EXTEND):
            if lane.phase == RECORD:
                lane.history.append(g.res.records[:, :, c].copy())
            lane.section.append(section[:, :, c].copy())
            lane.growth.append(g.res.log_growth[:, :, c].copy())
            lane.total_n += g.res.log_growth.shape[0]
            lane.growth_sum += g.res.log_growth[:, :, c].sum(axis=0)
        if g.diverged[c]:
            lane.phase = DONE
            lane.result = _result(g.stepper, s, lane, c, g.peaks, g.z5_range,
                                  periods_t[lane.index], floors[lane.index], diverged=True)
    g.res = None


def _settle_events(g, s, now):
    """Run the due settle tests of a group; return the columns that settled (or gave up)."""
    checks = [c for c, lane in enumerate(g.live) if lane.phase == SETTLE
              and now >= lane.next_event
              and now >= min(s.min_transient_periods, lane.settle_max)]
    periods = _section_periods([g.live[c] for c in checks], g.z5_range[:, checks], s)
    moving = []
    for c, lane in enumerate(g.live):
        if lane.phase != SETTLE or now < lane.next_event:
            continue
        ok, why = False, ''
        if lane.index in periods:
            ok, why = _settle_check(lane, g.z5_range[:, c], s, now >= lane.settle_max,
                                    periods[lane.index])
        g.z5_range[:, c] = (np.inf, -np.inf)      # each chunk's own z5 extent
        if ok or now >= lane.settle_max:
            lane.settled, lane.settle_periods, lane.settle_reason = ok, now, why
            lane.buffer = []
            lane.phase = TANGENT
            lane.next_event = now + s.tangent_transient_periods
            moving.append(c)
        else:
            lane.next_event = min(now + SETTLE_CHUNK, lane.settle_max)
    return moving


def _start_record(g, c, lane, s, now):
    """Begin (or begin again) a lane's record: fresh peaks and z5 extent."""
    lane.phase = RECORD
    lane.next_event = now + s.record_periods
    g.peaks[1][c] = 0
    g.peaks[0][:, c] = np.nan
    g.z5_range[:, c] = (np.inf, -np.inf)


def _measure_events(g, s, now, periods_t, floors):
    """
    Advance the tangent-transient, record and extension phases of a group's lanes.

    At the end of the record and every SETTLE_CHUNK periods of the extension the whole span
    is read: exponents and their standard errors (``_estimate``), the span's Poincare period,
    and for a settled lane with a non-periodic span the period of its last SETTLE_CHUNK
    periods. A span whose end repeats while the span does not is a transient that ended: it
    is dropped (kept in ``discarded``) and the record starts again, so the exponents, period
    and 0-1 test read one span. A non-periodic span of a settled lane is followed until
    ``continuation_periods`` periods were measured (transients included); every lane until
    its lambda_1 standard error is small enough or ``max_record_periods``.
    """
    max_rec = s.max_record_periods or s.record_periods
    for c, lane in enumerate(g.live):
        i = lane.index
        if lane.phase in (SETTLE, DONE) or now < lane.next_event:
            continue
        if lane.phase == TANGENT:
            _start_record(g, c, lane, s, now)
            continue
        if lane.phase == RECORD:
            lane.record_range = g.z5_range[:, c].copy()
            lane.n_peaks = min(int(g.peaks[1][c]), g.capacity)
            lane.peaks = g.peaks[0][:lane.n_peaks, c].copy()
        follow = s.continuation_periods if lane.settle_max else 0
        limit = max_rec
        if follow:
            scale = float(g.z5_range[1, c] - g.z5_range[0, c])
            span_period = None
            if lane.span_periodic:
                span = np.concatenate(lane.section)[:, SECTION_Z5Z6]
                span_period = detect_period(span, scale, s.period_rtol, s.max_period)
                lane.span_periodic = span_period is not None
            ended = detect_period(lane.tail(SETTLE_CHUNK)[:, SECTION_Z5Z6], scale,
                                  s.period_rtol, s.max_period)
            measured = sum(n for n, _ in lane.discarded) + lane.total_n
            if (ended and lane.total_n > SETTLE_CHUNK and measured < follow
                    and (span_period is None or ended < span_period)):
                # The span ends on an orbit it did not start on: a transient ended inside
                # it (or a spiral onto a lower period looked like a higher one).
                lane.discarded.append((lane.total_n, float(lane.growth_sum[0] / (
                    lane.total_n * periods_t[i]))))
                lane.restart()
                _start_record(g, c, lane, s, now)
                continue
            if span_period is None:
                limit = max(max_rec, follow - measured + lane.total_n)
                if lane.total_n < limit:
                    lane.phase = EXTEND
                    lane.next_event = now + min(SETTLE_CHUNK, limit - lane.total_n)
                    continue
        exps, err = _estimate(lane, periods_t[i])
        target = max(s.lle_rel_stderr * abs(exps[0]), floors[i] / ZERO_SIGMAS)
        if lane.total_n < limit and not err[0] <= target:
            lane.phase = EXTEND
            lane.next_event = now + min(SETTLE_CHUNK, limit - lane.total_n)
        else:
            lane.phase = DONE
            lane.result = _result(g.stepper, s, lane, c, g.peaks, g.z5_range, periods_t[i],
                                  floors[i], estimate=(exps, err))


def _scale(z5_range, samples):
    """Return the z5 extent of the last chunk (from the kernel's running min / max)."""
    if np.all(np.isfinite(z5_range)):
        return float(z5_range[1] - z5_range[0])
    return float(np.ptp(samples[-SETTLE_CHUNK:, 0])) if samples.size else float('nan')


def _section_periods(lanes, z5_ranges, s):
    """
    Return {lane index: period or None} of the last chunk of settling lanes, all at once.

    The settle test's first (and most often deciding) step, ``analysis.detect_periods`` over
    the batch; ``settle_test`` then runs for the lanes without a period only.
    """
    out = {}
    if not lanes:
        return out
    for lane in lanes:
        samples = np.concatenate(lane.buffer) if lane.buffer else np.empty((0, 2))
        lane.buffer = [samples[-s.stationary_periods:]]
    scales = np.array([_scale(z5_ranges[:, j], lane.buffer[0]) for j, lane in enumerate(lanes)])
    # One call per chunk length: a lane's test reads its own samples only, whatever its batch.
    by_chunk = {}
    for j, lane in enumerate(lanes):
        by_chunk.setdefault(min(lane.buffer[0].shape[0], SETTLE_CHUNK), []).append(j)
    for chunk, members in by_chunk.items():
        found = detect_periods(np.stack([lanes[j].buffer[0][-chunk:] for j in members]),
                               scales[members], s.period_rtol, s.max_period) if chunk else \
            np.zeros(len(members), int)
        for j, p in zip(members, found):
            out[lanes[j].index] = int(p) if p else None
    return out


def _settle_check(lane, z5_range, s, final, period):
    """Run ``analysis.settle_test`` on a settling lane's recent section (period: pre-tested)."""
    samples = lane.buffer[0]
    if samples.shape[0] < MIN_SETTLE_SAMPLES:
        return False, f'too short to test ({samples.shape[0]} section samples)'
    if period:
        return True, f'period {period}'
    if samples.shape[0] < s.stationary_periods and not final:
        return False, f'non-periodic for {samples.shape[0]} periods (< {s.stationary_periods})'
    scale = _scale(z5_range, samples)
    span = min(s.stationary_periods, samples.shape[0]) if final else s.stationary_periods
    return settle_test(samples, scale, SETTLE_CHUNK, span, s.period_rtol, s.max_period)


def _result(stepper, s, lane, i, peaks, z5_range, interval, floor, diverged=False,
            estimate=None):
    """Classify a finished lane (column ``i`` of the stepper) and return its PointResult."""
    p = stepper.lane_params[i]
    spp = s.samples_per_period
    history = np.concatenate(lane.history) if lane.history else np.full((0, 6), np.nan)
    growth = np.concatenate(lane.growth) if lane.growth else np.full((0, 3), np.nan)
    span = np.concatenate(lane.section) if lane.section else np.full((0, 6), np.nan)
    exps, err = estimate if estimate is not None else _estimate(lane, interval)
    scale = float(z5_range[1, i] - z5_range[0, i])
    if diverged or not np.all(np.isfinite(exps)):
        exps, err = np.full(3, np.nan), np.full(3, np.nan)
    ind = indicators_from_section(span[:, SECTION_Z5Z6], scale, exps[0], exps[1], s.period_rtol,
                                  s.max_period, err[0], err[1], floor)
    reg = classify(ind)
    regime, confidence, reason = decided(reg.regime, reg.period), reg.confidence, reg.reason
    ended = None
    if lane.discarded:
        ended = lane.settle_periods + s.tangent_transient_periods + sum(
            n for n, _ in lane.discarded)
        kind = 'chaotic transient' if max(x for _, x in lane.discarded) > floor else \
            'transient'
        reason = f'{kind} (ended after {ended} periods); ' + reason
    if (regime in ('chaotic', 'intermittent') and lane.settle_max and s.continuation_periods
            and not diverged):
        watched = lane.settle_periods + s.tangent_transient_periods + sum(
            n for n, _ in lane.discarded) + lane.total_n
        reason += f'; chaotic over {watched} periods, transient not excluded'
    if diverged:
        reason = 'diverged: ' + reason
    elif lane.settled is False:
        confidence = min(confidence, 0.3)
        reason = f'unsettled after {lane.settle_periods} periods ({lane.settle_reason}); ' + reason
    return PointResult(
        omega=p.omega, backlash=p.backlash, regime=regime, period=reg.period,
        lle=float(exps[0]), lle2=float(exps[1]), lle_mesh=float(exps[2]),
        zero_one=float(ind.zero_one), confidence=confidence, reason=reason,
        section=span[-s.record_periods:], peaks=getattr(lane, 'peaks', np.empty(0)),
        history=history[:s.record_periods * spp], final_state=stepper.Z[:, i].copy(),
        local_lle=growth[:, 0] / interval,
        lle_stderr=float(err[0]), lle2_stderr=float(err[1]), settled=lane.settled,
        settle_periods=int(lane.settle_periods), exponent_periods=int(lane.total_n),
        z5_range=scale, transient_ended=ended)


ATTRACTOR_RTOL = 1e-2
"""Two periodic starts share an attractor when their cycles' section points coincide within
this fraction of the larger z5 extent (10x the period test's tolerance)."""


@dataclass
class Attractor:
    """One attractor found from several initial conditions at a point."""

    basin_fraction: float          # fraction of the starts that landed here
    regime: str
    period: Optional[int]
    lle: float
    lle_stderr: float
    settled: Optional[bool]
    starts: list[int] = field(repr=False)          # indices of the starts that landed here
    example: PointResult = field(repr=False)       # the first of them

    def summary(self) -> dict[str, Any]:
        """Return the attractor in the project's JSON vocabulary."""
        return {'basin_fraction': self.basin_fraction, 'regime': self.regime,
                'period': self.period, 'lle': self.lle, 'lle_stderr': self.lle_stderr,
                'settled': self.settled}


def initial_conditions(params: GearParams, n: int, seed: int = 0) -> NDArray[np.float64]:
    """
    Return n initial states for attractor search: the equilibrium, then random draws.

    Start 0 is the static equilibrium (the default start), then n - 1 seeded uniform draws
    around it. The box (the project's choice; the source gives no initial conditions): z5
    within 2 b of the equilibrium (both flanks of the backlash), z6 within +-1 (beyond the
    seed's attractors' velocities), the bearings z1, z3 within +-0.05 of theirs, z2, z4 within
    +-0.05.

    Parameters
    ----------
    params : GearParams
        The point (its equilibrium and backlash b set the box).
    n : int
        How many starts.
    seed : int, optional
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    ndarray, shape (6, n)
        States z1..z6 in b_c (velocities per unit of nondimensional time), one per column.

    """
    eq = static_equilibrium(params)
    half = np.array([0.05, 0.05, 0.05, 0.05, 2.0 * max(params.backlash, 0.05), 1.0])
    rng = np.random.default_rng(seed)
    draws = eq[:, None] + half[:, None] * rng.uniform(-1.0, 1.0, (6, max(n - 1, 0)))
    return np.concatenate([eq[:, None], draws], axis=1)[:, :n]


def _cycle(result):
    """Return a periodic result's cycle on the section: its last ``period`` (z5, z6) samples."""
    return result.section[-result.period:, SECTION_Z5Z6]


def same_attractor(a: PointResult, b: PointResult) -> bool:
    """
    Return whether two PointResults of one point (different starts) landed on one attractor.

    Periodic with the same period: every section point of one cycle lies within ATTRACTOR_RTOL
    of the larger z5 extent of a point of the other. Non-periodic, the same regime family
    (chaotic / intermittent, or quasi-periodic): section means and spreads of (z5, z6) agree
    within 20 % of the larger extents (a 200-sample chaotic section's mean scatters by a few
    per cent). Anything else: different attractors.
    """
    scale = max(a.z5_range, b.z5_range, 1e-12)
    if a.period is not None or b.period is not None:
        if a.period != b.period:
            return False
        ca, cb = _cycle(a), _cycle(b)
        gaps = np.max(np.abs(ca[:, None, :] - cb[None, :, :]), axis=2)
        return bool(np.max(np.min(gaps, axis=1)) <= ATTRACTOR_RTOL * scale)
    family = {'chaotic': 0, 'intermittent': 0, 'quasi-periodic': 1, 'periodic': 2}
    if family[a.regime] != family[b.regime]:
        return False
    sa, sb = a.section[:, SECTION_Z5Z6], b.section[:, SECTION_Z5Z6]
    span = np.maximum(np.maximum(np.ptp(sa, axis=0), np.ptp(sb, axis=0)), 1e-12)
    drift = np.maximum(np.abs(sa.mean(axis=0) - sb.mean(axis=0)),
                       np.abs(sa.std(axis=0) - sb.std(axis=0))) / span
    return bool(np.all(drift <= 0.2))


class AttractorList(list):
    """
    The Attractors of one point, largest basin first, and the starts that did not settle.

    A list of Attractor (as before); ``unsettled``: (start index, why) of each start that
    reached no attractor within its budget (unsettled by the settle test, or no label: an
    'undecided' result); they are counted in no basin. ``starts``: how many starts in all.
    """

    def __init__(self, attractors=(), unsettled=(), starts=0):
        super().__init__(attractors)
        self.unsettled = list(unsettled)
        self.starts = int(starts)

    def summary(self) -> dict[str, Any]:
        """Return the unsettled starts in the project's JSON vocabulary."""
        return {'starts': self.starts, 'unsettled': len(self.unsettled),
                'unsettled_starts': [{'start': i, 'why': why} for i, why in self.unsettled]}


def settled_attractor(result: PointResult) -> bool:
    """Return whether a start's result is an attractor to group (settled and labelled)."""
    return result.settled is not False and result.regime != 'undecided' and \
        np.isfinite(result.lle)


def group_attractors(results: Sequence[PointResult]) -> AttractorList:
    """
    Group the PointResults of one point's starts into Attractors, largest basin first.

    Only settled, labelled starts (``settled_attractor``) are grouped; the others are listed in
    ``AttractorList.unsettled`` with their reason. Basin fractions are of all starts.
    """
    groups, unsettled = [], []
    for i, r in enumerate(results):
        if not settled_attractor(r):
            unsettled.append((i, r.reason))
            continue
        for g in groups:
            if same_attractor(results[g[0]], r):
                g.append(i)
                break
        else:
            groups.append([i])
    out = []
    for g in sorted(groups, key=len, reverse=True):
        ex = results[g[0]]
        out.append(Attractor(len(g) / len(results), ex.regime, ex.period, ex.lle,
                             ex.lle_stderr, ex.settled, g, ex))
    return AttractorList(out, unsettled, len(results))


def analyse_attractors(params_list: Iterable[GearParams], n_ics: int,
                       settings: StudySettings = StudySettings(), seed: int = 0,
                       progress: Optional[Callable[[int], object]] = None
                       ) -> list[AttractorList]:
    """
    Find the attractors of each point from ``n_ics`` initial conditions (``initial_conditions``).

    All points x starts run as one batch (``analyse_points``; each start settles on its own).

    Parameters
    ----------
    params_list : iterable of GearParams
        The points.
    n_ics : int
        Starts per point (>= 1; ValueError otherwise).
    settings : StudySettings, optional
        As in ``analyse_points``.
    seed : int, optional
        Seed of ``initial_conditions``.
    progress : callable, optional
        As in ``analyse_points``.

    Returns
    -------
    list of AttractorList
        Per point, its Attractors with their basin fractions (of all starts), largest first,
        and its unsettled starts (``AttractorList.unsettled``).

    """
    params_list = list(params_list)
    if int(n_ics) != n_ics or n_ics < 1:
        raise ValueError(f'--ics must be an integer >= 1, got {n_ics!r}')
    n_ics = int(n_ics)
    lanes = [p for p in params_list for _ in range(n_ics)]
    states = np.concatenate([initial_conditions(p, n_ics, seed) for p in params_list], axis=1)
    results = analyse_points(lanes, settings, state=states, progress=progress)
    return [group_attractors(results[j * n_ics:(j + 1) * n_ics])
            for j in range(len(params_list))]


def sweep_values(name: str, start: float, stop: float, points: int) -> NDArray[np.float64]:
    """
    Return validated, evenly spaced values of a sweepable parameter.

    Parameters
    ----------
    name : str
        One of ``params.STUDY_PARAMETERS`` ('omega', 'backlash', ...; nondimensional).
    start, stop : float
        The inclusive range, within the parameter's bounds (``params.FIELD_INFO``).
    points : int
        How many values (>= 2).

    Returns
    -------
    ndarray, shape (points,)
        ``numpy.linspace(start, stop, points)``.

    Raises
    ------
    ValueError
        For an unknown parameter, a non-finite, empty or out-of-bounds range, or too few points.

    """
    if name not in STUDY_PARAMETERS:
        raise ValueError(f'cannot sweep {name!r} (sweepable: {", ".join(STUDY_PARAMETERS)})')
    if not (np.isfinite(start) and np.isfinite(stop)):
        raise ValueError('sweep bounds must be finite')
    if stop <= start:
        raise ValueError(f'sweep range is empty or inverted: {start} .. {stop}')
    if int(points) != points or points < 2:
        raise ValueError(f'--points must be an integer >= 2, got {points!r}')
    low, high = FIELD_INFO[name][1]
    if start < low or stop > high:
        raise ValueError(f'{name} must be in [{low:g}, {high:g}], got {start:g} .. {stop:g}')
    return np.linspace(start, stop, int(points))


SUSPECT_NEIGHBOURS = 3
"""A non-periodic label with a periodic label this many sweep points away is suspect."""
SUSPECT_CONTINUATION = 20_000
"""Suspect points are followed this many periods in all (``continue_suspects``)."""
NON_PERIODIC = ('chaotic', 'intermittent', 'quasi-periodic', 'undecided')


def suspects(results: Sequence[PointResult]) -> list[int]:
    """
    Return the indices of a sweep's suspect points: non-periodic next to periodic.

    A chaotic (intermittent, quasi-periodic, undecided) point with a periodic point within
    SUSPECT_NEIGHBOURS places of the sweep (in its order): where the sweep's chaotic labels
    lie among periodic ones, most of them are chaotic transients of a few thousand periods
    (measured against 20 000-period continuations, docs/numerics.md).
    """
    periodic = np.array([r.regime == 'periodic' for r in results])
    out = []
    for i, r in enumerate(results):
        lo, hi = max(i - SUSPECT_NEIGHBOURS, 0), i + SUSPECT_NEIGHBOURS + 1
        if r.regime in NON_PERIODIC and periodic[lo:hi].any():
            out.append(i)
    return out


def transient_confidence(watched: int, neighbour_transients: Sequence[int]) -> float:
    """
    Return the confidence of a chaotic label watched ``watched`` periods without ending.

    Chaotic transients end at a constant rate (their lifetimes are exponential: C. Grebogi,
    E. Ott, J. A. Yorke, Physica D 7 (1983) 181); the mean lifetime tau near the point is read
    from its periodic neighbours' transients (periods until they settled, at least
    SETTLE_CHUNK). With even odds before watching, a transient would still be running after
    ``watched`` periods with probability exp(-watched / tau), so the label is an attractor
    with probability 1 / (1 + exp(-watched / tau)). No neighbour transients: 1 (no cap).
    """
    if not len(neighbour_transients):
        return 1.0
    tau = max(float(np.mean(neighbour_transients)), SETTLE_CHUNK)
    return 1.0 / (1.0 + float(np.exp(-watched / tau)))


def continue_suspects(params: Sequence[GearParams], results: list[PointResult],
                      settings: StudySettings,
                      progress: Optional[Callable[[int], object]] = None) -> list[PointResult]:
    """
    Follow a fresh sweep's suspect points (``suspects``) to SUSPECT_CONTINUATION periods.

    Each suspect is analysed again from its start with ``continuation_periods`` =
    SUSPECT_CONTINUATION (its trajectory is the same, bit for bit, only followed longer): a
    transient that ends meanwhile gives the orbit it ends on ("chaotic transient (ended after
    N periods)"); one that does not keeps its label, "chaotic over N periods, transient not
    excluded", with ``transient_confidence`` from its neighbours' transients. Nothing is done
    when ``continuation_periods`` is 0 or already that long.
    """
    if not settings.continuation_periods or settings.transient_periods == 0 or \
            settings.continuation_periods >= SUSPECT_CONTINUATION:
        return results
    picks = suspects(results)
    if not picks:
        return results
    longer = replace(settings, continuation_periods=SUSPECT_CONTINUATION)
    again = analyse_points([params[i] for i in picks], longer, progress=progress)
    results = list(results)
    for i, r in zip(picks, again):
        results[i] = r
    for i in picks:
        r = results[i]
        if r.regime not in ('chaotic', 'intermittent'):
            continue
        lo, hi = max(i - SUSPECT_NEIGHBOURS, 0), i + SUSPECT_NEIGHBOURS + 1
        ends = [q.transient_ended or q.settle_periods for q in results[lo:hi]
                if q.regime == 'periodic' and q.period]
        watched = (r.transient_ended or r.settle_periods + settings.tangent_transient_periods) \
            + r.exponent_periods
        r.confidence = round(min(r.confidence, transient_confidence(watched, ends)), 3)
    return results


def sweep(base: GearParams, name: str, values: ArrayLike,
          settings: StudySettings = StudySettings(), mode: str = 'fresh',
          progress: Optional[Callable[[int], object]] = None) -> list[PointResult]:
    """
    Sweep parameter ``name`` of ``base`` over ``values``.

    Parameters
    ----------
    base : GearParams
        The other parameters.
    name : str
        The swept parameter (a GearParams field, nondimensional).
    values : array_like, shape (n,)
        Its values.
    settings : StudySettings, optional
        As in ``analyse_points``.
    mode : {'fresh', 'up', 'down'}, optional
        'fresh': every point from the static equilibrium, all points as one parallel batch,
        then the suspect points followed longer (``continue_suspects``).
        'up' / 'down': continuation, each point starts from the previous point's final state
        (the equilibrium again after a non-finite one), in increasing / decreasing order.
    progress : callable, optional
        As in ``analyse_points``.

    Returns
    -------
    list of PointResult
        In the order of ``values``.

    """
    if mode not in SWEEP_MODES:
        raise ValueError(f'unknown sweep mode {mode!r} (known: {", ".join(SWEEP_MODES)})')
    params = [base.with_changes(**{name: float(v)}) for v in values]
    if mode == 'fresh':
        return continue_suspects(params, analyse_points(params, settings, progress=progress),
                                 settings, progress)
    order = np.argsort(values)
    if mode == 'down':
        order = order[::-1]
    results = [None] * len(params)
    state = None
    for i in order:
        (res,) = analyse_points([params[i]], settings, state=state, progress=progress)
        results[i] = res
        state = res.final_state if np.all(np.isfinite(res.final_state)) else None
    return results
