"""
What a foreign or broken message costs gear_monitor, and what its status says then.

The monitor runs in-process; its subscription callbacks and status are called directly, so the
tests depend on no discovery and no timing.
"""

import json

import numpy as np

import pytest

from gear_twin.core import streams
from gear_twin.core.presets import preset
from in_process import deliver_params, deliver_state, monitors, params_text, stream_rows

rclpy = pytest.importorskip('rclpy')
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402

DEEP = '{"params": ' + '[' * 20000 + ']' * 20000 + '}'


@pytest.fixture
def monitor():
    with monitors() as make:
        yield make


def status_of(node):
    """Return (level, message, RegimeStatus) of the monitor's regime status now."""
    level, message = node._level()
    return level, message, streams.RegimeStatus.from_values(node._values())


def test_deeply_nested_params_are_rejected_and_the_monitor_goes_on(monitor):
    node = monitor()
    deliver_params(node, DEEP)
    level, message, values = status_of(node)
    assert level == DiagnosticStatus.ERROR and 'nested deeper than' in message
    assert values.params_rejected and node._tracker.params is None
    p = preset().with_changes(omega=3.0)
    deliver_params(node, params_text(p))
    assert node._tracker.params == p
    deliver_params(node, DEEP)                       # a valid model held: it stays
    level, message, values = status_of(node)
    assert node._tracker.params == p and level != DiagnosticStatus.ERROR
    assert 'nested deeper than' in values.params_rejected


@pytest.mark.parametrize('missing', [None, ('omega',), ('omega', 'stiffness_harmonics')])
def test_an_incomplete_params_announcement_is_rejected_naming_the_missing(monitor, missing):
    node = monitor()
    p = preset().with_changes(omega=3.0)
    info = json.loads(params_text(p))
    info['params'] = {} if missing is None else \
        {k: v for k, v in info['params'].items() if k not in missing}
    deliver_params(node, json.dumps(info))
    level, message, values = status_of(node)
    assert node._tracker.params is None
    assert level == DiagnosticStatus.ERROR and 'missing parameter(s): ' in message
    named = message.split('missing parameter(s): ')[1].split(', ')
    assert named == (list(p.as_dict()) if missing is None else list(missing))
    # no batch is analysed against the generic defaults
    deliver_state(node, stream_rows(p, 40))
    assert node._tracker.windows == 0 and not node.published


def test_a_batch_above_max_batch_bytes_is_skipped_before_it_is_decoded(monitor):
    import tracemalloc

    from rclpy.serialization import serialize_message

    from gear_twin.nodes import common
    node = monitor()
    p = preset().with_changes(omega=3.0)
    deliver_params(node, params_text(p))
    rows = np.zeros((500_000, len(streams.STATE)))            # 40 MB of float64
    raw = serialize_message(common.batch_message(streams.STATE, rows))
    assert len(raw) > streams.MAX_BATCH_BYTES
    before = sum(node._reject.counts.values())
    tracemalloc.start()
    try:
        for _ in range(5):
            node._on_state(raw)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2 ** 20, f'{peak} bytes allocated for skipped batches'
    assert sum(node._reject.counts.values()) == before + 5
    assert node._ingest.counts.batches == 0
    # a batch within the bound is analysed as before
    deliver_state(node, stream_rows(p, 40))
    assert node._ingest.counts.analysed_rows > 0


def test_two_publishers_on_the_state_topic_are_said_in_the_status(monitor):
    from std_msgs.msg import Float64MultiArray

    from gear_twin.nodes import common
    from gear_twin.testing.probe import wait_for
    node = monitor(window_periods=30, hop_periods=10)
    p = preset().with_changes(omega=3.0)
    deliver_params(node, params_text(p))
    # two twins on one domain: their batches interleave (the second started 1000 periods later)
    ours, theirs = stream_rows(p, 120), stream_rows(p, 120, transient=1300)
    for a, b in zip(np.array_split(ours, 48), np.array_split(theirs, 48)):
        deliver_state(node, a)
        deliver_state(node, b)
    level, message, values = status_of(node)
    assert node._tracker.windows == 0 and values.stream_breaks >= 90
    other = rclpy.create_node('another_twin')
    try:
        pubs = [other.create_publisher(Float64MultiArray, '/gear/state', common.BATCH_QOS)
                for _ in range(2)]
        wait_for(lambda: node.count_publishers('/gear/state') == len(pubs), 10,
                 'the monitor to see both publishers')
        node._every_second()
        level, message, values = status_of(node)
        assert level == DiagnosticStatus.ERROR and values.publishers == 2
        assert message.startswith('2 publishers on /gear/state') and 'namespace' in message
    finally:
        other.destroy_node()
    wait_for(lambda: node.count_publishers('/gear/state') == 0, 10, 'the publishers gone')
    node._every_second()
    assert status_of(node)[2].publishers == 0 and status_of(node)[0] != DiagnosticStatus.ERROR


def test_start_up_waits_for_the_first_batch_without_going_stale(monitor):
    node = monitor(stale_timeout=0.05)
    node._started -= 10.0                  # as if it had waited 10 s for the first batch
    node._check_stale()
    level, message, _ = status_of(node)
    assert not node._stale
    assert level == DiagnosticStatus.STALE and message == 'waiting for the first /gear/state'


def run_change(node, before, after, periods_before, periods_after):
    """Stream ``before``, then announce and stream ``after``; return the statuses after it."""
    from in_process import changing_rows
    (first, since0), (second, since1) = changing_rows([(before, periods_before),
                                                       (after, periods_after)])
    deliver_params(node, params_text(before, epoch=0, since_cycle=since0))
    for batch in np.array_split(first, periods_before // 2):
        deliver_state(node, batch)
    settled = status_of(node)
    deliver_params(node, params_text(after, epoch=1, since_cycle=since1))
    statuses = [status_of(node)]
    for batch in np.array_split(second, periods_after // 2):
        deliver_state(node, batch)
        statuses.append(status_of(node))
    return settled, statuses


SETTLING = 'settling after parameter change'


def test_a_change_into_chaos_settles_before_it_is_an_error(monitor):
    node = monitor(window_periods=30, hop_periods=10, settling_windows=2,
                   settling_periods=150)
    settled, after = run_change(node, preset().with_changes(omega=3.0),
                                preset().with_changes(omega=2.21), 200, 400)
    assert settled[:2] == (DiagnosticStatus.OK, 'periodic')
    errors = [i for i, (level, _, _) in enumerate(after) if level == DiagnosticStatus.ERROR]
    assert errors, [m for _, m, _ in after]
    # before: 'settling', never the old OK periodic; from the window 150 periods after the
    # change on: chaotic (all the later windows of this stretch read chaotic)
    assert all(level == DiagnosticStatus.WARN and message.startswith(SETTLING)
               and values.regime in ('undecided', 'chaotic', 'intermittent')
               for level, message, values in after[:errors[0]])
    assert after[errors[0]][1] == 'chaotic'
    assert any(message == SETTLING + ': chaotic so far' for _, message, _ in after)
    assert node._change_cycle is None          # settled


def test_the_transient_after_a_change_into_a_periodic_regime_is_not_an_error(monitor):
    node = monitor(window_periods=30, hop_periods=10, settling_windows=2,
                   settling_periods=5000)
    settled, after = run_change(node, preset().with_changes(omega=2.21),
                                preset().with_changes(omega=3.0), 200, 800)
    assert settled[0] in (DiagnosticStatus.ERROR, DiagnosticStatus.WARN)   # chaotic before
    ok = [i for i, (level, _, _) in enumerate(after) if level == DiagnosticStatus.OK]
    assert ok and after[ok[0]][1] == 'periodic'
    assert all(level == DiagnosticStatus.WARN and message.startswith(SETTLING)
               for level, message, _ in after[:ok[0]])
    assert all(values.settling for _, _, values in after[:ok[0]])
    # the transient read chaotic for a while: the old code made it an ERROR after 2 windows
    assert any('chaotic' in message for _, message, _ in after[:ok[0]])


def test_an_alert_from_before_a_window_reset_stands_only_as_unconfirmed(monitor):
    """After a reset with the same parameters the old alert is not the status while unconfirmed."""
    node = monitor(window_periods=30, hop_periods=10, hysteresis_windows=3)
    p = preset().with_changes(omega=3.0)
    settled = stream_rows(p, 100, transient=2000)                # on the period-1 orbit
    deliver_params(node, params_text(p, epoch=0, since_cycle=settled[0, streams.STATE['cycle']]))
    for batch in np.array_split(settled, 50):
        deliver_state(node, batch)
    assert status_of(node)[:2] == (DiagnosticStatus.OK, 'periodic')
    # the state reset (the sim's ~/reset): the same parameters, a new epoch, the plant back at
    # its static equilibrium, whose transient at omega 3.0 reads chaotic for hundreds of periods
    deliver_params(node, params_text(p, epoch=1, since_cycle=0.0))
    statuses = []
    for batch in np.array_split(stream_rows(p, 120, transient=0), 60):
        deliver_state(node, batch)
        statuses.append((status_of(node), node._tracker.alert_current))
    unconfirmed = [(level, message) for (level, message, values), current in statuses
                   if values.windows_since_reset and not current]
    assert unconfirmed, statuses
    # the old OK periodic never stands while the windows since the reset read otherwise
    assert all(level == DiagnosticStatus.WARN and 'unconfirmed since the window reset '
               '(periodic before it)' in message for level, message in unconfirmed), unconfirmed
    assert statuses[-1][0][:2] == (DiagnosticStatus.ERROR, 'chaotic')


def test_the_viewer_node_skips_an_oversized_batch_unread(tmp_path):
    import tracemalloc

    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from gear_twin.nodes import common
    pytest.importorskip('rerun')
    from gear_twin.nodes.viz import GearViz
    with monitors():                        # the rclpy context
        node = GearViz([Parameter('rrd', value=str(tmp_path / 'v.rrd'))])
        try:
            raw = serialize_message(common.batch_message(
                streams.STATE, np.zeros((500_000, len(streams.STATE)))))
            on_state = node._on_batch(streams.STATE_TOPIC)
            tracemalloc.start()
            try:
                on_state(raw)
                _, peak = tracemalloc.get_traced_memory()
            finally:
                tracemalloc.stop()
            assert peak < 2 ** 20 and sum(node._reject.counts.values()) == 1
            on_state(serialize_message(common.batch_message(
                streams.STATE, stream_rows(preset(), 4))))          # a normal one is logged
            assert sum(node._reject.counts.values()) == 1
        finally:
            node.destroy_node()


class _Published:
    """Stands in for a publisher: keeps what is published."""

    def __init__(self):
        self.messages = []

    def publish(self, msg):
        self.messages.append(msg)


@pytest.mark.parametrize('omega, level, message', [
    (2.731, DiagnosticStatus.WARN, 'approaching period doubling (mu = -0.9'),
    (3.0, DiagnosticStatus.OK, 'period-1 orbit stable')])
def test_the_stability_status_warns_before_the_period_doubling(monitor, omega, level, message):
    """At omega 2.731: period-1, 0.0035 above the seed's flip (test_floquet); 3.0: far from it."""
    node = monitor()
    node._diag_pub = _Published()
    p = preset().with_changes(omega=omega)
    deliver_params(node, params_text(p))
    deliver_state(node, stream_rows(p, 200, transient=3000))   # one batch: its last window
    name = 'gear_monitor: stability'
    statuses = [s for arr in node._diag_pub.messages for s in arr.status if s.name == name]
    assert statuses and statuses[-1].level == level, statuses[-1:]
    assert statuses[-1].message.startswith(message)
    values = {kv.key: kv.value for kv in statuses[-1].values}
    assert values['period'] == '1' and float(values['flip_distance']) > 0


def test_the_stability_status_names_the_nearest_band_of_an_envelope(monitor, tmp_path):
    from gear_twin.core.envelope import Band, Envelope, rpm
    from gear_twin.core.geometry import seed_design, seed_scales
    from gear_twin.offline.envelope import write_envelope
    design = seed_design()
    low, high = rpm([2.2, 2.57], design, seed_scales(design))
    band = Band('chaotic', 2.2, 2.57, float(low), float(high), 38, (('chaotic', 1.0),))
    write_envelope(str(tmp_path), Envelope(1.0, 0.01, np.linspace(2.2, 3.1, 91),
                                           ('chaotic',) * 38 + ('safe',) * 53, (band,), 2))
    node = monitor(envelope_file=str(tmp_path / 'envelope.json'))
    node._diag_pub = _Published()
    p = preset().with_changes(omega=3.0)
    deliver_params(node, params_text(p))
    deliver_state(node, stream_rows(p, 200, transient=3000))
    name = 'gear_monitor: stability'
    status = [s for arr in node._diag_pub.messages for s in arr.status if s.name == name][-1]
    values = {kv.key: kv.value for kv in status.values}
    assert values['nearest_band'] == f'chaotic {low:.1f}-{high:.1f} rpm'
    assert np.isclose(float(values['band_distance_omega']), 3.0 - 2.57)
    assert np.isclose(float(values['band_distance_rpm']), (3.0 - 2.57) * low / 2.2, rtol=1e-5)
    (tmp_path / 'broken.json').write_text('{"bands": 3}')
    with pytest.raises(ValueError, match='broken.json: not an envelope.json'):
        monitor(envelope_file=str(tmp_path / 'broken.json'))
