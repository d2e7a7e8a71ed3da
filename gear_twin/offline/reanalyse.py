"""
Offline re-analysis of a recording with the live monitor's code (``core.window.WindowTracker``).

The recording's ``/gear/params`` and ``/gear/state`` messages are fed to a tracker in log-time
order, exactly as the monitor receives them, so the windows, exponents and alerts are the ones
the monitor computes on the same stream. The result is a regime timeline: one segment per alert,
from the end of the window that raised it to the next alert (or the end of the data). Times are
simulated physical seconds (nondimensional t / omega_n, omega_n from ``/gear/params``).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
import json
import math
import time
from typing import TYPE_CHECKING, Any, Mapping, NamedTuple, Optional


from ..core import streams
from ..core.ingest import BLOCK_ROWS, Ingested, StreamIngest
from ..core.window import WindowTracker
from ..io.bag import decode_batch, decode_message, LogReader

if TYPE_CHECKING:
    from ..io.bag import ReadReport


@dataclass
class Segment:
    """
    One stretch of the timeline (the project's vocabulary: regime, period, lle).

    ``period``: the most frequent period among the segment's windows of its regime (None if they
    found none); ``lle``: the mean lambda_1 of the segment's windows (per unit of nondimensional
    time).
    """

    start: float
    end: float
    regime: str
    period: Optional[int]
    lle: float
    windows: int
    periods: dict[Optional[int], int] = field(default_factory=dict, repr=False)  # -> windows


@dataclass
class ReplayResult:
    """The re-analysis of one recording: its regime timeline and how it compares (module doc)."""

    timeline: list[Segment]
    windows: int
    resets: list[str]
    report: ReadReport        # what was read and left out
    sim_seconds: float        # simulated physical time covered by /gear/state
    log_seconds: float        # recorded wall-clock span
    wall_seconds: float       # time this analysis took
    live_windows: dict[float, str]      # window end t -> regime, recorded /gear/regime
    offline_windows: dict[float, str]   # window end t -> regime, from this analysis
    state_rows: int = 0       # /gear/state rows analysed
    periods: float = 0.0      # forcing periods analysed: rows / samples_per_period
    window_summaries: list[dict[str, Any]] = field(default_factory=list, repr=False)
    """Every window in order: its end t (nondimensional) and ``WindowResult.summary``."""

    def window_agreement(self) -> tuple[int, int]:
        """Return (windows found both live and offline, of which with the same regime)."""
        both = [t for t in self.offline_windows if t in self.live_windows]
        return len(both), sum(self.live_windows[t] == self.offline_windows[t] for t in both)

    def timeline_json(self) -> list[dict[str, Any]]:
        """Return the timeline as JSON-ready dicts: start, end (s), regime, period, lle."""
        return [{k: v for k, v in asdict(s).items() if k not in ('windows', 'periods')}
                for s in self.timeline]


class _Window(NamedTuple):
    """What the replay keeps of a ``WindowEvent``: not its rows, nor its residuals."""

    t_end: float
    alert: Optional[str]
    alert_changed: bool
    summary: dict[str, Any]             # ``WindowResult.summary``


def _kept(event):
    return _Window(event.t_end, event.alert, event.alert_changed, event.result.summary())


def _params_announcement(text):
    """Return the tracker's arguments and omega_n from a /gear/params JSON text; ValueError."""
    info = streams.parse_params(text)
    omega_n = info.get('omega_n_rad_s')
    if omega_n is not None:
        omega_n = streams.finite_field(info, 'omega_n_rad_s', positive=True)
    return (info['model'], info['steps_per_period'], info['samples_per_period'],
            info.get('epoch'), info['since_cycle']), omega_n


def _live_stream_starts(path, regime_topic, params_topic, remap):
    """
    Return {epoch: section cycle} where the live monitor's tangent vectors started, per epoch.

    Read from the recorded regime statuses (``stream_start``; none in logs of other systems).
    A window's exponent depends on the stream before it (the vectors are carried along), so the
    replay starts its stream where the monitor started to repeat the monitor's windows exactly.
    Only the first status of an epoch counts: once every parameter announcement of the log
    (as many as its summary counts) has been read and each announced epoch has its start, the
    rest of the log is not read.
    """
    starts = {}
    reader = LogReader(path, topics={regime_topic, params_topic}, remap=remap)
    announcements = (reader.message_counts() or {}).get(params_topic)
    epochs, seen = set(), 0
    for msg in reader:
        if msg.topic == params_topic:
            seen += 1
            try:
                epoch = _params_announcement(decode_message(msg).data)[0][3]
            except (ValueError, KeyError, TypeError, AttributeError, ArithmeticError):
                epoch = None
            if epoch is not None:
                epochs.add(epoch)
            continue
        try:
            status = streams.RegimeStatus.from_message(decode_message(msg))
        except (ValueError, KeyError, TypeError, AttributeError):
            continue
        if status.epoch is not None and status.stream_start is not None \
                and math.isfinite(status.stream_start):
            starts.setdefault(status.epoch, float(status.stream_start))
        if announcements is not None and seen >= announcements and epochs <= starts.keys():
            break
    return starts


def replay(path: str, window_periods: int = 64, hop_periods: int = 16,
           hysteresis_windows: int = 2, remap: Optional[Mapping[str, str]] = None,
           namespace: str = '/', batchwise: bool = False) -> ReplayResult:
    """
    Re-analyse the log at ``path`` (bare .mcap or rosbag2 directory); see the module doc.

    What does not fit is left out and said in ``report`` (each line names the file): a topic
    recorded with another type than ``streams.TOPIC_TYPES`` gives it, messages that do not
    decode, /gear/params announcements that do not validate, /gear/state rows holding NaN or inf,
    rows before the first parameters. ``ReplayResult.state_rows`` counts the rows analysed.

    Parameters
    ----------
    path : str
        The recording.
    window_periods, hop_periods, hysteresis_windows : int, optional
        The monitor's window settings, in forcing periods and windows (``WindowTracker``).
    remap : mapping of str to str, optional
        Recorded topic name -> the name it is read as.
    namespace : str, optional
        The twin's namespace: its topics are resolved in it.
    batchwise : bool, optional
        Ingest the batches one by one as the monitor receives them (``StreamIngest.add``), not
        together (``StreamIngest.add_batches``, the default): the same windows, slower.

    Returns
    -------
    ReplayResult
        Times in simulated physical seconds, exponents per unit of nondimensional time.

    """
    t0 = time.perf_counter()
    topics = {streams.resolve(name, namespace): name
              for name in (streams.STATE_TOPIC, streams.PARAMS_TOPIC, streams.REGIME_TOPIC)}
    state_topic, params_topic, regime_topic = topics
    reader = LogReader(path, topics=set(topics), remap=remap)
    report = reader.report
    tracker = WindowTracker(window_periods, hop_periods, hysteresis_windows)
    ingest = StreamIngest(tracker, state_topic)
    counts = ingest.counts
    live_starts = _live_stream_starts(path, regime_topic, params_topic, remap)
    omega_n = None
    events, live = [], {}
    first_log = last_log = None
    t_first = t_last = None
    wrong_type = Counter()                  # (topic, recorded type) -> messages skipped
    pending = []                # decoded state batches not yet ingested (since the last params)
    pending_rows = periods = 0

    def ingest_pending():
        nonlocal t_first, t_last, pending_rows, periods
        if not pending:
            return
        analysed = counts.analysed_rows
        # from where the live monitor's stream started (None: wherever it starts)
        start = live_starts.get(tracker.epoch)
        try:
            if batchwise:
                got = Ingested()
                for rows in pending:
                    StreamIngest.merge(got, ingest.add(rows, from_cycle=start))
            else:
                got = ingest.add_batches(pending, from_cycle=start)
        except (ValueError, KeyError, TypeError, AttributeError, ArithmeticError) as exc:
            report.problem(f'{path}: {len(pending)} {state_topic} message(s) left out: {exc}',
                           kind=f'{state_topic} messages left out')
            got = Ingested()
        pending.clear()
        pending_rows = 0
        if counts.analysed_rows > analysed:
            periods += (counts.analysed_rows - analysed) / tracker.samples_per_period
        if got.t_last is not None:
            t_first = got.t_first if t_first is None else t_first
            t_last = got.t_last
        events.extend(_kept(e) for e in got.events)

    for msg in reader:
        first_log = msg.log_time_ns if first_log is None else first_log
        last_log = msg.log_time_ns
        want = streams.TOPIC_TYPES[topics[msg.topic]]
        if msg.type_name != want:
            wrong_type[msg.topic, msg.type_name] += 1
            continue
        try:
            if msg.topic == params_topic:
                args, omega = _params_announcement(decode_message(msg).data)
                ingest_pending()                # the batches before it, with the old ones
                tracker.set_params(*args)
                omega_n = omega if omega is not None else omega_n
            elif msg.topic == state_topic:
                channels, rows = decode_batch(msg)
                pending.append(streams.STATE.take(channels, rows))
                pending_rows += rows.shape[0]
                if pending_rows >= BLOCK_ROWS:  # bounded memory: a whole number of batches
                    ingest_pending()
            else:
                status = streams.RegimeStatus.from_message(decode_message(msg))
                if status.t_end is not None and status.window_regime is not None:
                    live[status.t_end] = status.window_regime
        except (ValueError, KeyError, TypeError, AttributeError, ArithmeticError) as exc:
            report.problem(f'{path}: {msg.topic} at log time {msg.log_time_ns} ns left out: '
                           f'{exc}', kind=f'{msg.topic} messages left out')
    ingest_pending()
    for (topic, type_name), n in wrong_type.items():
        report.problem(f'{path}: {n} {topic} message(s) recorded as {type_name or "untyped"}, '
                       f'not {streams.TOPIC_TYPES[topics[topic]]}: skipped')
    if counts.non_finite_rows:
        report.problem(f'{path}: {counts.non_finite_rows} of {counts.rows} {state_topic} rows '
                       f'(in {counts.non_finite_batches} message(s)) hold NaN or inf: left out '
                       'of the analysis')
    if counts.repeated_batches:
        report.problem(f'{path}: {counts.repeated_batches} of {counts.batches} {state_topic} '
                       'messages repeat an earlier one: left out of the analysis')
    if counts.rejected_batches:
        report.problem(f'{path}: {counts.rejected_batches} {state_topic} message(s) rejected '
                       'by the model (the window reset at each)')
    if tracker.discontinuities:
        report.problem(f'{path}: the {state_topic} stream broke {tracker.discontinuities} '
                       f'time(s) in {counts.batches} messages ({len(events)} windows found; the '
                       'window restarts at every break): more than one publisher on the topic '
                       '(two twins without namespaces?) or lost messages')
    if not counts.analysed_rows:            # rows before the first params: as the monitor
        report.problem(f'{path}: no {state_topic} rows to analyse' + (
            f' ({counts.early_rows} rows, but no valid {params_topic} before them)'
            if counts.early_rows else ''))
    scale = 1.0 / omega_n if omega_n else 1.0
    timeline = []
    for e in events:
        if e.alert_changed:
            if timeline:
                timeline[-1].end = e.t_end * scale
            timeline.append(Segment(e.t_end * scale, e.t_end * scale, e.alert, e.summary['period'],
                                    e.summary['lle'], 0))
        if timeline:                      # lle: the mean over the segment's windows
            seg = timeline[-1]
            seg.windows += 1
            seg.lle += (e.summary['lle'] - seg.lle) / seg.windows
            if e.summary['regime'] == seg.regime:
                period = e.summary['period']
                seg.periods[period] = seg.periods.get(period, 0) + 1
    for seg in timeline:
        found = Counter({p: n for p, n in seg.periods.items() if p is not None})
        seg.period = found.most_common(1)[0][0] if found else None
    if timeline and t_last is not None:
        timeline[-1].end = t_last * scale
    return ReplayResult(
        timeline=timeline, windows=len(events), resets=tracker.resets, report=reader.report,
        sim_seconds=float((t_last - t_first) * scale) if t_first is not None else 0.0,
        log_seconds=(last_log - first_log) * 1e-9 if first_log is not None else 0.0,
        wall_seconds=time.perf_counter() - t0, live_windows=live,
        offline_windows={e.t_end: e.summary['regime'] for e in events},
        state_rows=counts.analysed_rows, periods=periods,
        window_summaries=[{'t_end': e.t_end, **e.summary} for e in events])


def format_table(result: ReplayResult) -> str:
    """Return the timeline as a fixed-width text table."""
    lines = [f'{"start (s)":>12} {"end (s)":>12}  {"regime":<15} {"period":>6} {"lle":>10}']
    for s in result.timeline:
        lines.append(f'{s.start:12.5f} {s.end:12.5f}  {s.regime:<15} '
                     f'{s.period if s.period else "-":>6} {s.lle:10.5f}')
    return '\n'.join(lines)


def write_outputs(result: ReplayResult, csv_path: Optional[str] = None,
                  json_path: Optional[str] = None) -> None:
    """Write the timeline as CSV and/or JSON (``ReplayResult.timeline_json``'s fields)."""
    rows = result.timeline_json()
    if csv_path:
        import csv
        with open(csv_path, 'w', newline='') as f:
            w = csv.DictWriter(f, fieldnames=['start', 'end', 'regime', 'period', 'lle'])
            w.writeheader()
            w.writerows(rows)
    if json_path:
        with open(json_path, 'w') as f:
            json.dump(rows, f, indent=1)
