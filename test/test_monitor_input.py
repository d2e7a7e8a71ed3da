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
