"""An in-process gear_monitor for tests: its callbacks are called directly (no discovery)."""

import contextlib
import os

import numpy as np

from gear_twin.core import streams
from gear_twin.core.stepper import GearStepper


@contextlib.contextmanager
def monitors(domain_id=None):
    """Yield a factory of in-process GearMonitors (parameter overrides as keywords)."""
    import rclpy
    from rclpy.parameter import Parameter

    from gear_twin.nodes.monitor import GearMonitor
    rclpy.init(domain_id=150 + os.getpid() % 80 if domain_id is None else domain_id)
    nodes = []

    def make(**overrides):
        node = GearMonitor([Parameter(k, value=v) for k, v in overrides.items()])
        node.published = []                      # the WindowEvents it would publish
        node._publish_windows = node.published.extend
        nodes.append(node)
        return node
    try:
        yield make
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown()


def stream_rows(p, periods, samples_per_period=8, steps=256, transient=300):
    """Return the rows (n, len(STATE)) the sim would publish after ``transient`` periods."""
    s = GearStepper(p, steps)
    s.advance_periods(transient)
    start = s.state
    res = s.advance_periods(periods, record_every=steps // samples_per_period)
    cycles = np.concatenate([[transient], res.record_steps / steps])
    z = np.concatenate([start[None], res.records[:, :, 0]])
    rows = np.empty((cycles.size, len(streams.STATE)))
    rows[:, streams.STATE['t']] = cycles * 2 * np.pi / p.omega
    rows[:, streams.STATE['z1']:streams.STATE['z6'] + 1] = z
    rows[:, streams.STATE['cycle']] = cycles
    rows[:, streams.STATE['omega']] = p.omega
    rows[:, streams.STATE['backlash']] = p.backlash
    return rows


def params_text(p, epoch=0, since_cycle=0.0, samples_per_period=8, steps=256):
    """Return a complete /gear/params JSON text of GearParams ``p``."""
    import json
    return json.dumps({'params': p.as_dict(), 'steps_per_period': steps,
                       'samples_per_period': samples_per_period, 'epoch': epoch,
                       'since_cycle': since_cycle, 'omega_n_rad_s': 1.0})


def deliver_state(node, rows):
    """Hand one /gear/state batch to the monitor as its subscription would (serialized)."""
    from rclpy.serialization import serialize_message

    from gear_twin.nodes import common
    node._on_state(serialize_message(common.batch_message(streams.STATE, rows)))


def deliver_params(node, text):
    """Hand one /gear/params text to the monitor as its subscription would."""
    from std_msgs.msg import String
    node._on_params(String(data=text))


def state_log(path, text, batches, t0_ns=1, step_ns=1):
    """
    Write an MCAP log of /gear/params ``text`` at t0_ns, then /gear/state ``batches`` (rows).

    Batch k is logged at t0_ns + (k + 1) step_ns; returns ``path``.
    """
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from gear_twin.io.bag import McapLogWriter
    from gear_twin.io.batch import batch_message
    with McapLogWriter(path) as writer:
        writer.add_topic('/gear/params', 'std_msgs/msg/String')
        writer.add_topic('/gear/state', streams.BATCH_TYPE)
        writer.write('/gear/params', serialize_message(String(data=text)), t0_ns)
        for k, batch in enumerate(batches):
            writer.write('/gear/state', serialize_message(batch_message(streams.STATE, batch)),
                         t0_ns + (k + 1) * step_ns)
    return path


def changing_rows(segments, samples_per_period=8, steps=256, transient=300):
    """
    Return [(rows, since_cycle)], one per segment of a stream whose parameters change.

    ``segments``: [(GearParams, periods)]: the plant runs each for its periods, one trajectory
    (the state carries over, the time t accumulates each segment's 2 pi / omega per period);
    ``since_cycle``: the forcing cycle at which the segment's parameters hold. The first
    segment's rows start with the sample at its since_cycle, the others after it (the sim's
    stream).
    """
    s = GearStepper(segments[0][0], steps)
    s.advance_periods(transient)
    out, t0 = [], 0.0
    for k, (p, periods) in enumerate(segments):
        if k:
            s.set_params(p)
        since = s.step_index / steps
        start = s.state
        res = s.advance_periods(periods, record_every=steps // samples_per_period)
        cycles = res.record_steps / steps
        z = res.records[:, :, 0]
        if k == 0:
            cycles, z = np.concatenate([[since], cycles]), np.concatenate([start[None], z])
        rows = np.empty((cycles.size, len(streams.STATE)))
        rows[:, streams.STATE['t']] = t0 + (cycles - since) * 2 * np.pi / p.omega
        rows[:, streams.STATE['z1']:streams.STATE['z6'] + 1] = z
        rows[:, streams.STATE['cycle']] = cycles
        rows[:, streams.STATE['omega']] = p.omega
        rows[:, streams.STATE['backlash']] = p.backlash
        t0 = float(rows[-1, streams.STATE['t']])
        out.append((rows, since))
    return out
