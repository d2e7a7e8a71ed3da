"""At a stop the recorder writes what its subscriptions hold but its executor had not taken."""

import contextlib
import os

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.parameter import Parameter  # noqa: E402
from diagnostic_msgs.msg import KeyValue  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from gear_twin.core import streams  # noqa: E402
from gear_twin.io.bag import decode_batch, read_log  # noqa: E402
from gear_twin.nodes import common  # noqa: E402
from gear_twin.nodes.record import GearRecorder  # noqa: E402
from gear_twin.testing.probe import isolated_node, wait_for  # noqa: E402

pytestmark = pytest.mark.ros
DOMAIN_ID = 61 + os.getpid() % 40


@contextlib.contextmanager
def recorder_and_publishers(bag, topics):
    """
    Yield (an in-process GearRecorder writing ``bag``, {topic: publisher}) once it subscribed.

    ``topics``: {topic: (message type, QoS)}. The recorder is destroyed (its file closed) when
    the block ends; it never spins unless the block spins it.
    """
    rclpy.init(domain_id=DOMAIN_ID)
    try:
        recorder = GearRecorder([Parameter('output', value=str(bag))])
        with isolated_node(DOMAIN_ID, 'gear_twin_record_test') as node:
            pubs = {t: node.create_publisher(cls, t, qos) for t, (cls, qos) in topics.items()}

            def subscribed():
                recorder._discover()
                return all(p.get_subscription_count() for p in pubs.values())
            wait_for(subscribed, 30, f'the recorder subscribing {", ".join(topics)}')
            yield recorder, pubs
            for pub in pubs.values():
                assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
            recorder.destroy_node()
    finally:
        rclpy.shutdown()


def test_batches_received_but_not_yet_taken_are_written_at_the_stop(tmp_path):
    """The recorder never spins here: every acknowledged batch waits in its queue."""
    bag = tmp_path / 'bag'
    with recorder_and_publishers(bag, {'/gear/state': (Float64MultiArray, common.BATCH_QOS)}) \
            as (_, pubs):
        sent = []
        for k in range(5):
            rows = np.full((4, len(streams.STATE)), float(k))
            rows[:, streams.STATE['cycle']] = (4 * k + np.arange(4)) / 4
            pubs['/gear/state'].publish(common.batch_message(streams.STATE.channels, rows))
            sent.append(rows)
    got, _ = read_log(bag)
    states = [decode_batch(m.data)[1] for m in got if m.topic == '/gear/state']
    assert len(states) == len(sent)
    for rows, expected in zip(states, sent):
        np.testing.assert_array_equal(rows, expected)


class _LostEvent:
    """What rclpy passes a message-lost callback (the fields the recorder reads)."""

    total_count, total_count_change = 1, 1


def test_dds_losses_count_where_no_continuity_is_followed(tmp_path):
    """
    Count a DDS message-lost event only where the recorder follows no continuity.

    It counts on /gear/lle (not checkable), not on /gear/regime, whose statuses arrived
    without a gap in their sequence: DDS also reports latched history replaced while a late
    subscriber joined.
    """
    from diagnostic_msgs.msg import DiagnosticStatus
    with recorder_and_publishers(tmp_path / 'bag', {
            '/gear/regime': (DiagnosticStatus, common.REGIME_QOS),
            '/gear/lle': (Float64MultiArray, common.BATCH_QOS)}) as (recorder, pubs):
        for k in (1, 2, 3):
            pubs['/gear/regime'].publish(DiagnosticStatus(values=[
                KeyValue(key='sequence', value=str(k))]))
        pubs['/gear/lle'].publish(common.batch_message(streams.LLE.channels, np.zeros((1, 4))))
        executor = rclpy.executors.SingleThreadedExecutor(context=recorder.context)
        executor.add_node(recorder)
        wait_for(lambda: executor.spin_once(timeout_sec=0.1) or sum(
            c.received for c in recorder.counts().values()) >= 4, 30, 'four messages')
        for topic in ('/gear/regime', '/gear/lle'):
            recorder._event_callbacks(topic).message_lost(_LostEvent())
        counts = recorder.counts()
        assert (counts['/gear/regime'].received, counts['/gear/regime'].lost) == (3, 0)
        assert (counts['/gear/lle'].received, counts['/gear/lle'].lost) == (1, 1)
        executor.remove_node(recorder)


def test_the_asset_interface_is_recorded_by_default(tmp_path):
    """A twinned machine's measurements go into the recording beside the twin's streams."""
    from sensor_msgs.msg import TimeReference
    bag = tmp_path / 'bag'
    with recorder_and_publishers(bag, {
            '/left/asset/vibration': (Float64MultiArray, common.BATCH_QOS),
            '/left/asset/tach': (TimeReference, 10)}) as (_, pubs):
        pubs['/left/asset/vibration'].publish(common.batch_message(
            streams.ASSET_VIBRATION.channels, np.zeros((3, len(streams.ASSET_VIBRATION)))))
        pubs['/left/asset/tach'].publish(TimeReference(source=streams.ASSET_JOINT))
    got, _ = read_log(bag)
    assert {(m.topic, m.type_name) for m in got} >= {
        ('/left/asset/vibration', 'std_msgs/msg/Float64MultiArray'),
        ('/left/asset/tach', 'sensor_msgs/msg/TimeReference')}
