"""
Recorder throughput: ``McapLogWriter`` writing serialized batches in-process (MB/s, CPU).

The batches are what gear_sim publishes (``/gear/state`` 8 channels, ``/gear/displacement`` and
``/gear/force`` 5 each, ``/gear/poincare`` one row per period) at its default publish_rate
(50 Hz) and samples_per_period (32), for a mesh frequency of 4.9 kHz: at time_scale 0.004 (the
default, ~20 forcing periods per wall s) and 1.0 (physical time). The figure is the payload
(CDR bytes) written per wall second and per CPU second, with zstd chunks and the default 1 s
flush; the ``ratio`` line compares the throughput with what time_scale 1.0 needs. The payload is
random normal numbers, the worst case for zstd (the twin's smooth signals compress better).
Beside it the recorder's continuity check (``io.bag.losses.Continuity``) on the same messages:
CPU per message and per MB.

Usage: ``python bench/bench_recorder.py [--seconds 3] [--out DIR]``.
"""

import argparse
import os
import sys
import tempfile
import time

import numpy as np
from rclpy.serialization import serialize_message

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from gear_twin.io.bag import McapLogWriter, read_log  # noqa: E402
from gear_twin.io.bag.losses import Continuity  # noqa: E402
from gear_twin.nodes import common  # noqa: E402

MESH_HZ = 4900.0
PUBLISH_RATE = 50.0
SPP = 32
CHANNELS = {'/gear/state': 8, '/gear/displacement': 5, '/gear/force': 5}


def batches(time_scale, rng):
    """Return the serialized messages of one publish tick and their payload bytes."""
    periods = MESH_HZ * time_scale / PUBLISH_RATE
    rows = max(1, int(round(periods * SPP)))
    out = []
    for topic, c in CHANNELS.items():
        names = tuple(f'c{i}' for i in range(c - 1)) + ('cycle',)
        out.append((topic, serialize_message(common.batch_message(names,
                                                                  rng.normal(size=(rows, c))))))
    section = max(1, int(round(periods)))
    out.append(('/gear/poincare', serialize_message(common.batch_message(
        tuple(f'c{i}' for i in range(8)), rng.normal(size=(section, 8))))))
    return out, sum(len(d) for _, d in out)


def run(time_scale, seconds, out_dir):
    rng = np.random.default_rng(0)
    recorded_s = seconds * (20 if time_scale < 0.1 else 1)   # the slow stream: longer
    n_ticks = max(1, int(recorded_s * PUBLISH_RATE))
    ticks = [batches(time_scale, rng) for _ in range(n_ticks)]   # fresh data: no dedup
    needed = ticks[0][1] * PUBLISH_RATE
    path = os.path.join(out_dir, f'bench_{time_scale:g}.mcap')
    w = McapLogWriter(path)
    for topic in CHANNELS.keys() | {'/gear/poincare'}:
        w.add_topic(topic, 'std_msgs/msg/Float64MultiArray', [common.BATCH_QOS])
    t0, c0 = time.perf_counter(), time.process_time()
    log = time.time_ns()
    written = 0
    for k, (tick, _) in enumerate(ticks):
        for topic, data in tick:
            w.write(topic, data, log + k * 20_000_000)
            written += len(data)
    w.close()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    size = os.path.getsize(path)
    messages, report = read_log(path)
    assert report.ok and len(messages) == w.message_count, str(report)
    os.remove(path)
    continuity = Continuity()
    c0 = time.process_time()
    for tick, _ in ticks:
        for topic, data in tick:
            continuity.check(topic.lstrip('/'), topic, data)
    check_cpu = time.process_time() - c0
    n_messages = sum(len(tick) for tick, _ in ticks)
    return {'check_us_per_message': 1e6 * check_cpu / n_messages,
            'check_mb_per_cpu_s': written / max(check_cpu, 1e-9) / 1e6,
            'time_scale': time_scale, 'needed_mb_s': needed / 1e6,
            'mb_per_wall_s': written / wall / 1e6, 'mb_per_cpu_s': written / cpu / 1e6,
            'cpu_per_recorded_s': cpu / (n_ticks / PUBLISH_RATE),
            'compression': written / size}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    p.add_argument('--seconds', type=float, default=3.0,
                   help='recorded seconds of the time_scale 1.0 stream')
    p.add_argument('--out', default=None, help='scratch directory (default: a temporary one)')
    args = p.parse_args()
    with tempfile.TemporaryDirectory(dir=args.out) as out_dir:
        results = [run(ts, args.seconds, out_dir) for ts in (0.004, 1.0)]
    for r in results:
        print(f"time_scale {r['time_scale']:g}: stream {r['needed_mb_s']:.3f} MB/s; writer "
              f"{r['mb_per_wall_s']:.1f} MB/s wall, {r['mb_per_cpu_s']:.1f} MB/s CPU; "
              f"{100 * r['cpu_per_recorded_s']:.2f} % of one core per recorded s; "
              f"zstd ratio {r['compression']:.2f}; continuity check "
              f"{r['check_us_per_message']:.1f} us per message "
              f"({r['check_mb_per_cpu_s']:.0f} MB/s CPU)")
    fast = results[-1]
    print(f"ratio: writer throughput / time_scale 1.0 stream = "
          f"{fast['mb_per_wall_s'] / fast['needed_mb_s']:.1f}x")


if __name__ == '__main__':
    main()
