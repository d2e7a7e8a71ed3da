"""
The live model-free regime: windows of a measured channel as they arrive, and the comparison.

``MeasuredWindows`` takes the asset interface (``streams``: vibration batches, tachometer
pulses, joint states, all in the asset's time in s) and cuts one channel into windows of
``window_cycles`` whole mesh cycles, each read by ``measured_regime.classify_window``. ROS-free,
so the node (``nodes.monitor``), a replay and the tests use the same code.

Cost. The analysis of a non-periodic window costs about 2.0 ms of CPU per mesh cycle (199 IAAFT
surrogates; a periodic one ~0.1 ms; bench_measured.py's medians), the seed's mesh frequency is
~5.7 kHz at time_scale 1: every window would take 12 cores. So the reader cannot analyse every
window live; it analyses one, then skips ahead: after a window whose analysis took c CPU s, and
whose reader has spent i CPU s on the batches since that window was cut (``add_batch``'s own
time on its thread's clock and the decoding of the batch's message that the caller reports,
``intake_cpu_s``: about 0.2 ms a batch of 1400 samples of 4 channels), the next window starts
no earlier than ``(c + i) x time_scale / cpu_share`` s of asset time after the analysed
window's start (i grows as the batches come, so the start moves with it), so the reader's mean
CPU share, its intake included, stays at or below ``cpu_share`` of a core whatever the speed
(``coverage``: the fraction of received samples analysed). With
``cpu_share`` 0 every window is analysed (a replay that must read all of them; it may fall
behind live). With ``background`` the analysis runs in one worker thread and a window that
completes while it is busy waits in the buffer (at most ``MAX_BUFFER_WINDOWS`` windows of
samples are kept: older ones are dropped and counted as not covered); ``poll`` returns the
finished windows.

The mesh phase of a window (``phase_source``): 'tach', the cubic spline through the pulses
(``order_tracking.mesh_phase_from_tach``, pulses older than the window included, a missing
pulse counted in ``tach_missing``), refused with the reason when the pulses jitter
(``order_tracking.tach_jitter``), stop (no pulse for ``TACH_TIMEOUT_REVS`` revolutions of
samples), reverse or arrive out of order; or 'joint', the cubic Hermite interpolant of the
joint states' angle and speed (good only as far as the joint-state rate resolves the speed's
changes). A window that cannot be read (no phase, NaN, a constant channel, a phase that stops
or reverses) is ``undecided`` with the reason (``bad_input``), never chaotic.

``RegimeComparison``: the data's window regimes against the twin's (module docstring of the
class: pairing, hysteresis, levels).
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
import math
import statistics
import time
from typing import Callable, Optional, Sequence

import numpy as np

from . import measured_regime as mr
from .order_tracking import mesh_phase_from_tach, tach_jitter, TWO_PI

PREFERRED_CHANNEL = 'transmission_error_m'
"""The channel read when none is named and the asset has it (the best-read one,
docs/measured_regime.md)."""
DEFAULT_WINDOW_CYCLES = 400
"""Mesh cycles per window (the benchmark's windows)."""
DEFAULT_CPU_SHARE = 0.04
"""Mean share of a core the reader of one channel may take, its analyses and intake (two
channels: 8 %)."""
TACH_TIMEOUT_REVS = 3.0
"""Samples this many revolutions (at the last pulse interval) beyond the last pulse: the shaft
stopped or the tachometer is lost."""
TACH_KEEP = 64
"""Pulses kept beyond those of a window's span."""
PULSE_MARGIN_REVS = 8
"""Revolutions of pulses before the buffered samples that the spline takes (the dropout
count compares each interval with 5 neighbours each side)."""
MAX_BUFFER_WINDOWS = 4
"""Windows of samples kept while the analysis is busy (the rest is dropped, not covered)."""
GAP_SAMPLES = 8
"""A silence longer than this many sample intervals between two samples is a gap in the
stream: the window in progress is dropped (a window never spans a gap)."""
DT_INTERVALS = 16
"""The sample interval is the median of a batch's first this many intervals (the median of a
few values in Python: numpy's costs ~30 us, a third of a batch's intake)."""
PHASE_SOURCES = ('tach', 'joint')
LEVELS = {'periodic': 'ok', 'quasi-periodic': 'warn', 'chaotic': 'error', 'noise': 'warn',
          'undecided': 'ok'}
"""Level of a measured regime (the class ``label``): noise warns (no waveform locked to the
mesh: a sensor off or lost), undecided is no alarm."""


def is_bad_input(r: mr.MeasuredRegime) -> bool:
    """Return whether ``r`` is an unread window (bad input: its tests never ran)."""
    return r.label == 'undecided' and not math.isfinite(r.p_signal)


@dataclass
class MeasuredWindow:
    """
    One analysed window and its span.

    ``regime``; ``t_start_s``, ``t_end_s`` (asset time, s); ``cpu_s`` (CPU s of the
    analysis); ``samples``; ``tach_missing`` (pulses counted missing in its span);
    ``phase_source``.
    """

    regime: mr.MeasuredRegime
    t_start_s: float
    t_end_s: float
    cpu_s: float
    samples: int
    tach_missing: int = 0
    phase_source: str = 'tach'


@dataclass
class _Job:
    time_s: np.ndarray
    x: np.ndarray
    phase: np.ndarray
    seed: int
    tach_missing: int
    phase_source: str


class MeasuredWindows:
    """
    Cut one measured channel into windows as its batches arrive, and read each (module doc).

    ``channel``: the vibration channel's name; ``teeth_1``: mesh cycles per revolution of the
    driving shaft; ``window_cycles``; ``cpu_share`` (0: every window); ``time_scale``: asset s
    per wall s (the asset's data sheet); ``phase_source`` of ``PHASE_SOURCES``; ``background``:
    analyse in a worker thread (``executor``: one shared with other readers, so that their
    analyses take turns); ``classify`` keywords go to ``classify_window``;
    ``cpu_time``: the clock of the analysis' cost (default the process's CPU time, all threads:
    a thread's own clock misses the BLAS threads, and the process's counts what else ran
    meanwhile, so the rule errs on the cautious side); ``intake_time``: the clock of the
    batches' own cost (default the calling thread's CPU time: the process's would count the
    worker's analysis twice).
    """

    def __init__(self, channel: str, teeth_1: int, window_cycles: int = DEFAULT_WINDOW_CYCLES,
                 cpu_share: float = DEFAULT_CPU_SHARE, time_scale: float = 1.0,
                 phase_source: str = 'tach', background: bool = False,
                 cpu_time: Callable[[], float] = time.process_time,
                 intake_time: Callable[[], float] = time.thread_time,
                 executor: Optional[ThreadPoolExecutor] = None, **classify) -> None:
        if phase_source not in PHASE_SOURCES:
            raise ValueError(f'phase_source must be one of {", ".join(PHASE_SOURCES)}, got '
                             f'{phase_source!r}')
        if not (isinstance(teeth_1, int) and teeth_1 >= 1):
            raise ValueError(f'teeth_1 must be a positive integer, got {teeth_1!r}')
        if not window_cycles >= mr.MIN_CYCLES + 4:
            raise ValueError(f'window_cycles must be at least {mr.MIN_CYCLES + 4}, got '
                             f'{window_cycles!r}')
        if not (0.0 <= cpu_share <= 1.0 and math.isfinite(time_scale) and time_scale > 0):
            raise ValueError(f'cpu_share must lie in [0, 1] and time_scale be positive, got '
                             f'{cpu_share!r}, {time_scale!r}')
        self.channel, self.teeth_1, self.window_cycles = channel, teeth_1, int(window_cycles)
        self.cpu_share, self.time_scale, self.phase_source = cpu_share, time_scale, phase_source
        self._classify, self._cpu_time, self._intake_time = classify, cpu_time, intake_time
        self._own_pool = background and executor is None
        self._pool = executor if executor is not None else \
            ThreadPoolExecutor(1, 'measured_regime') if background else None
        self._future: Optional[Future] = None
        self._t = np.empty(0)
        self._x = np.empty(0)
        self._pulses: deque = deque(maxlen=TACH_KEEP + 16 * self.window_cycles // teeth_1)
        self._joints: deque = deque(maxlen=4096)
        self._not_before = -math.inf          # asset s before which samples are skipped
        self._rule: Optional[tuple[float, float]] = None  # the last analysed (start s, cpu s)
        self._rule_intake = 0.0               # intake CPU s since the last window was cut
        self._sync_analysis = 0.0             # analysis CPU s on the intake clock (no worker)
        self._done: list = []
        self._failing = ''                    # the reason of the last unread window
        self._last_time = -math.inf           # the last sample's time (s)
        self._dt = math.inf                   # the sample interval (s), from the last batch
        self._missing = (np.empty(0), np.empty(0))   # pulse times, revolutions missing before
        self.problem = ''
        """Why the latest samples could not be windowed ('' when they could)."""
        self.received = self.analysed = self.skipped = self.dropped = 0
        """Samples received, analysed (taken by a window), skipped by the cost rule, dropped
        (buffer or input); each counted at most once (the part of a cycle before a window's
        first whole cycle in none)."""
        self.windows = 0
        self.cpu_s = 0.0
        self.intake_cpu_s = 0.0
        """CPU s of the batches' intake (``add_batch``'s own, with the decoding its callers
        report; analyses excluded: those are ``cpu_s``)."""

    # -- input ---------------------------------------------------------------------------
    def add_tach(self, time_s: float) -> str:
        """Take a pulse (the shaft passed 2 pi k at ``time_s``, asset s); '' or why not."""
        if not (isinstance(time_s, (int, float)) and math.isfinite(time_s)):
            return f'tachometer pulse time {time_s!r} is not a finite number'
        self._pulses.append(float(time_s))
        return ''

    def add_joint_state(self, time_s: float, angle_rad: Optional[float],
                        speed_rad_s: Optional[float]) -> str:
        """Take the driving shaft's angle (rad) and speed (rad/s) at ``time_s``; '' or why not."""
        values = (time_s, angle_rad, speed_rad_s)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            return f'joint state (time, angle, speed) = {values!r}: not all finite numbers'
        if self._joints and time_s <= self._joints[-1][0]:
            return f'joint state at {time_s:.9g} s not after {self._joints[-1][0]:.9g} s'
        self._joints.append((float(time_s), float(angle_rad), float(speed_rad_s)))
        return ''

    def add_batch(self, names: Sequence[str], rows: np.ndarray, decode_s: float = 0.0) -> str:
        """
        Take one vibration batch ``rows`` (n, c) laid out as ``names``; '' or why not used.

        Rows with a non-finite time or value, or a time not after the previous sample's, are
        dropped (the reason returned); a batch without ``time_s`` or the channel is refused.
        The call's own CPU time, and ``decode_s`` (CPU s the caller spent decoding the batch's
        message), count in the cost rule (module doc).
        """
        c0, analysis0 = self._intake_time(), self._sync_analysis
        try:
            return self._take_batch(names, rows)
        finally:
            spent = self._intake_time() - c0 - (self._sync_analysis - analysis0) + decode_s
            self.intake_cpu_s += spent
            self._rule_intake += spent
            self._set_not_before()

    def _take_batch(self, names: Sequence[str], rows: np.ndarray) -> str:
        names = list(names)
        missing = [c for c in ('time_s', self.channel) if c not in names]
        if missing:
            return f'vibration batch lacks {", ".join(missing)} (has {", ".join(names)})'
        rows = np.asarray(rows, dtype=float)
        t = rows[:, names.index('time_s')]
        x = rows[:, names.index(self.channel)]
        self.received += t.size
        why = ''
        ok = np.isfinite(t) & np.isfinite(x)
        if not ok.all():
            why = f'{int((~ok).sum())} sample(s) of {self.channel} or time not finite: dropped'
        last = self._last_time
        t_ok, x_ok = t[ok], x[ok]
        keep = t_ok > np.maximum.accumulate(np.concatenate([[last], t_ok]))[:-1]
        if not keep.all():
            why = why or f'{int((~keep).sum())} sample time(s) not increasing: dropped'
            t_ok, x_ok = t_ok[keep], x_ok[keep]
        self.dropped += t.size - t_ok.size
        if t_ok.size >= 2:
            self._dt = statistics.median(np.diff(t_ok[:DT_INTERVALS + 1]).tolist())
        if t_ok.size and math.isfinite(last) and t_ok[0] - last > GAP_SAMPLES * self._dt:
            # a gap in the stream: no window spans it (samples and pulses before it go)
            why = why or (f'gap of {t_ok[0] - last:.3g} s in the samples: the window '
                          'starts again after it')
            self.dropped += self._t.size
            self._t, self._x = self._t[:0], self._x[:0]
            kept = [p for p in self._pulses if p > last]
            self._pulses.clear()
            self._pulses.extend(kept)
            self._failing = ''
        if t_ok.size:
            self._last_time = float(t_ok[-1])
        self._t = np.concatenate([self._t, t_ok])
        self._x = np.concatenate([self._x, x_ok])
        self._skip_ahead()
        self._cut()
        return why

    def _set_not_before(self) -> None:
        """Place the cost rule's next window start (module doc) from the last analysed window."""
        if self.cpu_share > 0 and self._rule is not None:
            start, cost = self._rule
            self._not_before = start + (cost + self._rule_intake) * self.time_scale \
                / self.cpu_share

    def _skip_ahead(self) -> None:
        """Drop the buffered samples before the cost rule's next start (counted skipped)."""
        n = int(np.searchsorted(self._t, self._not_before))
        if n:
            self.skipped += n
            self._t, self._x = self._t[n:], self._x[n:]

    # -- windows -------------------------------------------------------------------------
    def _samples_per_cycle(self) -> float:
        if len(self._pulses) >= 2 and self._t.size >= 2:
            rev = (self._pulses[-1] - self._pulses[0]) / (len(self._pulses) - 1)
            dt = (self._t[-1] - self._t[0]) / (self._t.size - 1)
            return max(rev / self.teeth_1 / dt, 1.0) if dt > 0 else 64.0
        return 64.0

    def _trim(self) -> None:
        """Drop the oldest samples beyond MAX_BUFFER_WINDOWS windows (not covered)."""
        cap = int(MAX_BUFFER_WINDOWS * self.window_cycles * self._samples_per_cycle()) + 64
        if self._t.size > cap:
            self.dropped += self._t.size - cap
            self._t, self._x = self._t[-cap:], self._x[-cap:]

    def _phase(self) -> tuple[Optional[np.ndarray], str]:
        """
        Return (mesh phase of the buffered samples (NaN outside) or None, why not).

        With the pulses, ``_missing`` holds each interval's end and the pulses missing in it.
        """
        t = self._t
        if self.phase_source == 'joint':
            return self._joint_phase(t)
        pulses = np.array(self._pulses)
        if pulses.size >= 2:
            interval = statistics.median(np.diff(pulses[-8:]).tolist())
            if interval > 0 and t[-1] - pulses[-1] > TACH_TIMEOUT_REVS * interval:
                self._pulses.clear()                    # the next pulses start again
                return None, (f'no tachometer pulse for {t[-1] - pulses[-1]:.3g} s of '
                              'samples (the shaft stopped, or the tachometer is lost)')
        elif t[-1] - t[0] > 1.0:
            return None, f'{pulses.size} tachometer pulse(s) over {t[-1] - t[0]:.3g} s'
        if pulses.size < 4:
            return None, ''
        if interval > 0:
            # the pulses that matter (neighbours each side for the dropout count), and a
            # window due only when the pulses span it: the spline is not built on every batch
            pulses = pulses[pulses >= t[0] - PULSE_MARGIN_REVS * interval]
            start = max(t[0], pulses[0]) if pulses.size else t[-1]
            if pulses.size < 4 or \
                    pulses[-1] - start < (self.window_cycles + 1) * interval / self.teeth_1:
                return None, ''
        try:
            phase = mesh_phase_from_tach(t, pulses, self.teeth_1)
            jitter = tach_jitter(pulses)
        except ValueError as exc:
            self._pulses.clear()
            self._pulses.append(float(pulses[-1]))      # start again from the latest pulse
            return None, str(exc)
        if jitter:
            self._pulses.clear()
            self._pulses.append(float(pulses[-1]))
            return None, jitter
        self._missing = (pulses[1:], np.maximum(
            np.rint(np.diff(pulses) / np.median(np.diff(pulses))) - 1, 0))
        return phase, ''

    def _joint_phase(self, t):
        from scipy.interpolate import CubicHermiteSpline
        if len(self._joints) < 2:
            return None, ''
        j = np.array(self._joints)
        if np.any(j[:, 2] <= 0) or np.any(np.diff(j[:, 1]) <= 0):
            bad = j[-1]
            self._joints.clear()
            self._joints.append(tuple(bad))
            return None, ('shaft speed not positive or angle not increasing (the shaft '
                          'stopped or reversed)')
        phase = self.teeth_1 * CubicHermiteSpline(j[:, 0], j[:, 1], j[:, 2])(t)
        phase[(t < j[0, 0]) | (t > j[-1, 0])] = np.nan
        return phase, ''

    def _cut(self) -> None:
        """Start the analysis of the first whole window in the buffer, if one is there."""
        self._trim()
        if self._busy() or self._t.size < 16:
            return
        phase, why = self._phase()
        missing = 0
        self.problem = why
        if phase is None:
            if why:
                self._fail(why)
            return
        ok = np.isfinite(phase)
        if not ok.any():
            return
        first = int(np.argmax(ok))
        c0 = math.ceil(phase[first] / TWO_PI)
        end = (c0 + self.window_cycles) * TWO_PI
        last = np.flatnonzero(ok)[-1]
        if phase[last] < end:
            return
        lo = int(np.searchsorted(np.where(ok, phase, -np.inf), c0 * TWO_PI))
        hi = int(np.searchsorted(np.where(ok, phase, np.inf), end))
        if hi + 3 > self._t.size or not ok[lo:hi].all():
            return
        sl = slice(max(lo - 2, first), hi + 3)
        if self.phase_source == 'tach':            # pulses missing before ends in the window
            ends, missing_revs = self._missing
            inside = (ends > self._t[sl.start]) & (ends <= self._t[hi - 1])
            missing = int(missing_revs[inside].sum())
        job = _Job(self._t[sl], self._x[sl], phase[sl], self.windows, missing,
                   self.phase_source)
        self._failing = ''
        # the samples the window takes from the buffer are analysed (the last few stay as the
        # next window's margin, counted with it)
        self.analysed += hi - 2 - sl.start
        self._t, self._x = self._t[hi - 2:], self._x[hi - 2:]
        self._start(job)

    def _fail(self, why: str) -> None:
        """
        Record an unread window (bad input) over the buffered samples and drop them.

        A reason repeated without a read window in between is not recorded again.
        """
        if why != self._failing:
            r = mr.MeasuredRegime('undecided', reason=why)
            self._done.append(MeasuredWindow(r, float(self._t[0]), float(self._t[-1]), 0.0,
                                             int(self._t.size), 0, self.phase_source))
        self._failing = why
        self.dropped += self._t.size
        self._t, self._x = self._t[:0], self._x[:0]

    def _busy(self) -> bool:
        if self._future is None:
            return False
        if not self._future.done():
            return True
        self._finish(self._future.result())
        self._future = None
        return False

    def _run(self, job: _Job) -> MeasuredWindow:
        c0 = self._cpu_time()
        r = mr.classify_window(job.time_s, job.x, job.phase, seed=job.seed, **self._classify)
        return MeasuredWindow(r, float(job.time_s[0]), float(job.time_s[-1]),
                              self._cpu_time() - c0, int(job.time_s.size), job.tach_missing,
                              job.phase_source)

    def _start(self, job: _Job) -> None:
        self.windows += 1
        self._rule_intake = 0.0
        if self._pool is None:
            c0 = self._intake_time()
            w = self._run(job)
            self._sync_analysis += self._intake_time() - c0
            self._finish(w)
            self._cut()
        else:
            self._future = self._pool.submit(self._run, job)

    def _finish(self, w: MeasuredWindow) -> None:
        """Account for an analysed window; set where the next may start (the cost rule)."""
        self.cpu_s += w.cpu_s
        self._rule = (w.t_start_s, w.cpu_s)
        self._set_not_before()
        self._skip_ahead()
        self._done.append(w)

    def poll(self) -> list[MeasuredWindow]:
        """Return the windows finished since the last call (and start the next, if due)."""
        if self._future is not None and self._future.done():
            self._busy()
            self._cut()
        out, self._done = self._done, []
        return out

    def wait(self) -> None:
        """Block until the window in analysis (if any) is finished (tests, replay)."""
        if self._future is not None:
            self._future.result()

    def reset(self, why: str = '') -> None:
        """Forget the buffered samples, pulses and joint states (a stale stream)."""
        self._t, self._x = self._t[:0], self._x[:0]
        self._last_time = -math.inf
        self._pulses.clear()
        self._joints.clear()
        self.problem = why

    def close(self) -> None:
        """Stop the worker thread (the running analysis finishes first)."""
        if self._own_pool:
            self._pool.shutdown(wait=True)
        elif self._future is not None:
            self._future.result()

    @property
    def coverage(self) -> float:
        """Return the fraction of received samples analysed (NaN before any)."""
        return self.analysed / self.received if self.received else math.nan


def window_values(w: MeasuredWindow) -> dict[str, str]:
    """Return the status key-value pairs of one analysed window (text)."""
    r = w.regime

    def num(v):
        return f'{v:.6g}' if isinstance(v, float) and math.isfinite(v) else \
            (str(v) if not isinstance(v, float) else 'nan')
    return {'window_regime': r.name, 'label': r.label, 'period': str(r.period),
            'confidence': num(r.confidence), 'reason': r.reason or 'none',
            'bad_input': str(is_bad_input(r)), 'p_signal': num(r.p_signal),
            'p_det': num(r.p_det), 'p_div': num(r.p_div), 'p_regular': num(r.p_regular),
            'lle_per_cycle': num(r.lle_per_cycle), 'k01': num(r.k01),
            'cycles': str(r.cycles), 't_start_s': repr(w.t_start_s), 't_end_s': repr(w.t_end_s),
            'cpu_s': num(w.cpu_s), 'tach_missing': str(w.tach_missing),
            'phase_source': w.phase_source}


class MeasuredAlert:
    """
    The data side's alert: a window regime name that held ``hysteresis`` consecutive windows.

    Unread windows (bad input) neither count nor break the run; ``latest`` is the last window.
    """

    def __init__(self, hysteresis: int) -> None:
        self.hysteresis = int(hysteresis)
        self.alert: Optional[str] = None
        self.latest: Optional[MeasuredWindow] = None
        self._run_name, self._run = None, 0

    def add(self, w: MeasuredWindow) -> bool:
        """Take a window; return whether the alert changed."""
        self.latest = w
        if is_bad_input(w.regime):
            return False
        name = w.regime.name
        self._run = self._run + 1 if name == self._run_name else 1
        self._run_name = name
        if self._run >= self.hysteresis and name != self.alert:
            self.alert = name
            return True
        return False

    def level(self) -> tuple[str, str]:
        """Return (level 'ok'/'warn'/'error'/'stale', message)."""
        w = self.latest
        if w is None:
            return 'stale', 'no measured window yet'
        if is_bad_input(w.regime):
            return 'warn', f'measured window not read: {w.regime.reason}'
        if self.alert is None:
            return 'stale', f'collecting windows (last: {w.regime.name})'
        label = 'periodic' if self.alert.startswith('period-') else self.alert
        message = self.alert
        if label == 'noise':
            message = 'noise: no waveform locked to the mesh (sensor off or lost?)'
        elif label == 'undecided' and w.regime.reason:
            message = f'undecided: {w.regime.reason}'
        return LEVELS[label], message


def regime_name(regime: str, period: int) -> str:
    """Return the name of a twin window's regime: 'period-n' for periodic n, else the regime."""
    return f'period-{period}' if regime == 'periodic' and period else regime


COMPARED = ('periodic', 'quasi-periodic', 'chaotic', 'intermittent')
"""Twin regimes compared with the data (a twin window of another regime is undecided)."""


class RegimeComparison:
    """
    The data's window regimes against the twin's: the ``regime mismatch`` status.

    Pairing: the windows differ in length (the data's ``window_cycles`` mesh cycles, the
    twin's ``window_periods`` forcing periods every ``hop_periods``), so each data window
    [a, b] (asset s) is compared with the twin's regime over it: the regime name
    (``regime_name``) whose twin windows overlap [a, b] for the longest total time. It is
    compared once a twin window ends at or after b (the twin has read all of it); with no
    twin window overlapping it, it is not compared. Twin windows are placed on the asset's
    time by t / omega_n (the observer's twin timeline is the asset's).

    Verdicts: 'agree' (same name, e.g. period-2 and period-2, or a periodic data window under
    a twin window read periodic without a period: lambda_1 < 0 but no repeat within its
    tolerance), 'disagree', or 'not compared'
    (data undecided, noise or unread; twin of no ``COMPARED`` regime; no twin window over it).
    WARN when ``hysteresis`` consecutive compared windows disagree (a 'not compared' neither
    counts nor breaks the run); OK when the last compared window agrees or the run is
    shorter; STALE while either side is missing (no data window, no twin window, or the
    latest data window not compared).
    """

    def __init__(self, hysteresis: int, keep: int = 256) -> None:
        self.hysteresis = int(hysteresis)
        self._twin: deque = deque(maxlen=keep)          # (a_s, b_s, name)
        self._pending: deque = deque(maxlen=16)         # data windows waiting for the twin
        self.last: Optional[tuple] = None               # (verdict, data name, twin name, why)
        self.disagreeing = 0
        self.counts = {'agree': 0, 'disagree': 0, 'not compared': 0}

    def add_twin(self, a_s: float, b_s: float, name: str) -> list:
        """Take a twin window [a_s, b_s] (asset s) of regime ``name``; return new verdicts."""
        if math.isfinite(a_s) and math.isfinite(b_s) and b_s > a_s:
            self._twin.append((float(a_s), float(b_s), name))
        return self._settle()

    def add_data(self, w: MeasuredWindow) -> list:
        """Take a data window; return the verdicts now due."""
        self._pending.append(w)
        return self._settle()

    def twin_over(self, a_s: float, b_s: float) -> Optional[str]:
        """Return the twin regime name overlapping [a_s, b_s] longest (None: no overlap)."""
        cover: dict = {}
        for ta, tb, name in self._twin:
            overlap = min(tb, b_s) - max(ta, a_s)
            if overlap > 0:
                cover[name] = cover.get(name, 0.0) + overlap
        return max(cover, key=cover.get) if cover else None

    def _settle(self) -> list:
        out = []
        twin_end = max((tb for _, tb, _ in self._twin), default=-math.inf)
        while self._pending and self._pending[0].t_end_s <= twin_end:
            w = self._pending.popleft()
            out.append(self._verdict(w))
        return out

    def _verdict(self, w: MeasuredWindow) -> tuple:
        r = w.regime
        twin = self.twin_over(w.t_start_s, w.t_end_s)
        if is_bad_input(r) or r.label in ('noise', 'undecided'):
            v = ('not compared', r.name, twin or 'none',
                 f'data {r.name}' + (f': {r.reason}' if r.reason else ''))
        elif twin is None:
            v = ('not compared', r.name, 'none', 'no twin window over the data window')
        elif not (twin.startswith('period-') or twin in COMPARED):
            v = ('not compared', r.name, twin, f'twin {twin}')
        elif twin == r.name or (twin == 'periodic' and r.label == 'periodic'):
            v = ('agree', r.name, twin, '')
        else:
            v = ('disagree', r.name, twin, '')
        if v[0] == 'agree':
            self.disagreeing = 0
        elif v[0] == 'disagree':
            self.disagreeing += 1
        self.counts[v[0]] += 1
        self.last = v
        return v

    def level(self, data_missing: str = '', twin_missing: str = '') -> tuple[str, str]:
        """Return (level, message); ``*_missing``: why a side has no input now ('' if it has)."""
        if self.disagreeing >= self.hysteresis and self.last is not None:
            verdict, data, twin, why = self.last
            return 'warn', (f'data {data}, twin {twin}: {self.disagreeing} windows disagree'
                            if verdict == 'disagree' else
                            f'{self.disagreeing} windows disagree (last not compared: {why})')
        if data_missing or twin_missing:
            return 'stale', data_missing or twin_missing
        if self.last is None:
            return 'stale', ('waiting for the twin to cover the data window' if self._pending
                             else 'no measured window yet')
        verdict, data, twin, why = self.last
        if verdict == 'agree':
            return 'ok', f'data and twin agree: {data}'
        if verdict == 'disagree':
            return 'ok', (f'data {data}, twin {twin}: {self.disagreeing} of '
                          f'{self.hysteresis} windows before WARN')
        return 'stale', f'not compared: {why}'

    def values(self) -> dict[str, str]:
        """Return the status key-value pairs (text)."""
        v = self.last or ('none', 'none', 'none', '')
        return {'verdict': v[0], 'data_regime': v[1], 'twin_regime': v[2],
                'consecutive_disagreements': str(self.disagreeing),
                'hysteresis_windows': str(self.hysteresis),
                'agree': str(self.counts['agree']), 'disagree': str(self.counts['disagree']),
                'not_compared': str(self.counts['not compared']),
                'pending': str(len(self._pending))}
