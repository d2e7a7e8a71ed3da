"""
MCAP writer and reader without a ROS graph: round trip, rosbag2 layout, rosbags, damage, .rrd.

Messages are real ones serialized with rclpy.serialization; the independent ``rosbags`` library
must read and decode what the writer produced.
"""

import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip('rclpy')
mcap_reader = pytest.importorskip('mcap.reader')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import String  # noqa: E402
import yaml  # noqa: E402

from gear_twin.io import bag as io_bag  # noqa: E402
from gear_twin.io.bag import LogReader, McapLogWriter, read_log, rostypes  # noqa: E402
from gear_twin.io.bag.reader import SHOWN_REPEATS as SHOWN  # noqa: E402
from gear_twin.nodes import common  # noqa: E402
from gear_twin.testing.rrd import assert_valid_rrd  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
STATE = ('t', 'z1', 'z2', 'z3', 'z4', 'z5', 'z6', 'cycle')
BATCH = 'std_msgs/msg/Float64MultiArray'
T0 = 1_700_000_000 * 10 ** 9
TOPICS = {'/gear/state': BATCH, '/gear/params': 'std_msgs/msg/String',
          '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
          '/gear/regime': 'diagnostic_msgs/msg/DiagnosticStatus'}


def state_rows(i, rows=8):
    t = i * rows + np.arange(rows, dtype=float)
    return np.column_stack([t] + [np.sin(0.1 * t + j) for j in range(6)] + [t / 16])


def state_bytes(i, rows=8):
    return serialize_message(common.batch_message(STATE, state_rows(i, rows)))


def sample_messages(n=300):
    """Return [(topic, log_time_ns, publish_time_ns, cdr)] in log-time order."""
    out = []
    for i in range(n):
        t = T0 + i * 10_000_000
        out.append(('/gear/state', t, t - 1000, state_bytes(i)))
        if i % 25 == 0:
            out.append(('/gear/params', t + 1, t, serialize_message(
                String(data=json.dumps({'epoch': i, 'omega_n_rad_s': 1.0})))))
            status = common.status('gear_monitor: regime', 0, 'periodic', {'lle': -0.01})
            out.append(('/diagnostics', t + 2, t, serialize_message(
                DiagnosticArray(status=[status]))))
            out.append(('/gear/regime', t + 3, t, serialize_message(status)))
    return out


def write(path, messages, **options):
    w = McapLogWriter(path, **options)
    for topic, type_name in TOPICS.items():
        w.add_topic(topic, type_name, [common.LATCHED_QOS if topic in ('/gear/params',
                                                                       '/gear/regime')
                                       else common.BATCH_QOS])
    boundaries = [(w.bytes_written, 0)]
    for k, (topic, t, pt, data) in enumerate(messages, 1):
        w.write(topic, data, t, pt)
        if k % 10 == 0:
            w.flush()
            boundaries.append((w.bytes_written, k))
    w.close()
    return w, boundaries


@pytest.fixture(scope='module')
def messages():
    return sample_messages()


@pytest.fixture(scope='module')
def bare(tmp_path_factory, messages):
    """One bare file flushed every 10 messages: (path, [(bytes, messages flushed)])."""
    path = tmp_path_factory.mktemp('bare') / 'run.mcap'
    _, boundaries = write(path, messages, chunk_size=1 << 30, flush_interval_s=1e9)
    return path, boundaries


def as_tuples(read):
    return [(m.topic, m.log_time_ns, m.data) for m in read]


def expected(messages):
    return [(topic, t, data) for topic, t, _, data in messages]


def test_round_trip_split_rosbag2_directory(tmp_path, messages):
    bag = tmp_path / 'bag'
    w, _ = write(bag, messages, split_size_bytes=20_000)
    assert len(w.files) >= 3 and all(f.parent == bag for f in w.files)
    assert [f.name for f in w.files] == [f'bag_{i}.mcap' for i in range(len(w.files))]
    got, report = read_log(bag)
    assert report.ok, str(report)
    assert as_tuples(got) == expected(messages)
    assert report.messages == len(messages) and report.complete
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] >= 5 and meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == [f.name for f in w.files]
    assert meta['message_count'] == len(messages)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts == {t: sum(1 for m in messages if m[0] == t) for t in TOPICS}
    assert sum(f['message_count'] for f in meta['files']) == len(messages)


def test_bare_file_layout_like_rosbag2(bare, messages):
    path, _ = bare
    with open(path, 'rb') as f:
        reader = mcap_reader.make_reader(f, validate_crcs=True)
        header, summary = reader.get_header(), reader.get_summary()
        assert header.profile == 'ros2' and 'gear_twin' in header.library
        assert summary.statistics.message_count == len(messages)
        assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == set(TOPICS.values())
        assert all(s.encoding == 'ros2msg' for s in schemas.values())
        text = schemas[BATCH].data.decode()
        own = rostypes.share_file('std_msgs', 'msg', 'Float64MultiArray', '.msg')
        assert text.startswith(Path(own).read_text())
        assert '=' * 80 + '\nMSG: std_msgs/MultiArrayLayout\n' in text
        assert '\nMSG: std_msgs/MultiArrayDimension\n' in text
        assert '\nMSG: builtin_interfaces/Time\n' in schemas[TOPICS['/diagnostics']].data.decode()
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert qos[0]['reliability'] == 'reliable'
            latched = channel.topic in ('/gear/params', '/gear/regime')
            assert qos[0]['durability'] == ('transient_local' if latched else 'volatile')
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        assert any(m.name == 'rosbag2' for m in reader.iter_metadata())
        times = [(m.log_time, m.publish_time) for _, _, m in reader.iter_messages(
            log_time_order=True)]
    assert times == [(t, pt) for _, t, pt, _ in messages]


def test_remap_and_topic_filter(bare, messages):
    path, _ = bare
    reader = LogReader(path, remap={'/gear/state': '/other/state'}, topics={'/other/state'})
    got = list(reader)
    assert reader.topics_and_types()['/other/state'] == BATCH
    assert [m.data for m in got] == [d for topic, _, _, d in messages if topic == '/gear/state']
    assert {m.topic for m in got} == {'/other/state'}
    names, rows = io_bag.decode_batch(got[1].data)
    assert names == list(STATE) and rows.shape == (8, 8) and rows[0, 0] == 8.0


def test_rosbags_reads_and_decodes_everything(tmp_path, bare, messages):
    highlevel = pytest.importorskip('rosbags.highlevel')
    bag = tmp_path / 'bag'
    write(bag, messages, split_duration_s=1.0)
    for source in (bag, bare[0]):
        with highlevel.AnyReader([source]) as reader:
            decoded = [(c.topic, t, reader.deserialize(raw, c.msgtype))
                       for c, t, raw in reader.messages()]
        assert [(topic, t) for topic, t, _ in decoded] == [(m[0], m[1]) for m in messages]
        first = next(msg for topic, _, msg in decoded if topic == '/gear/state')
        assert first.layout.dim[1].label == ','.join(STATE)
        np.testing.assert_array_equal(np.asarray(first.data).reshape(8, 8)[:, 0], np.arange(8.0))


KILL_SCRIPT = r'''
import sys, time
from gear_twin.io.bag import McapLogWriter
sys.path.insert(0, sys.argv[2])
from test_mcap_log import state_bytes, T0
w = McapLogWriter(sys.argv[1], chunk_size=1 << 30, flush_interval_s=1e9)
w.add_topic('/gear/state', 'std_msgs/msg/Float64MultiArray')
for i in range(1, 10 ** 9):
    w.write('/gear/state', state_bytes(i), T0 + i)
    if i % 7 == 0:
        w.flush()
        print(i, flush=True)
        if i >= 70:
            break
for j in range(i + 1, i + 5):
    w.write('/gear/state', state_bytes(j), T0 + j)      # written, not flushed: lost
print('done', flush=True)
time.sleep(60)
'''


def test_kill_9_keeps_every_flushed_message(tmp_path):
    bag = tmp_path / 'killed'
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    proc = subprocess.Popen([sys.executable, '-c', KILL_SCRIPT, str(bag), str(ROOT / 'test')],
                            stdout=subprocess.PIPE, text=True, env=env)
    flushed = 0
    try:
        for line in proc.stdout:
            if line.strip() == 'done':
                break
            flushed = int(line)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    assert flushed == 70
    assert not (bag / 'metadata.yaml').exists()
    got, report = read_log(bag)
    # CDR alignment padding is not zeroed by rclpy: compare the decoded batches.
    assert len(got) == flushed
    for i, m in enumerate(got, 1):
        names, rows = io_bag.decode_batch(m.data)
        np.testing.assert_array_equal(rows, state_rows(i))
    assert [m.log_time_ns for m in got] == [T0 + i for i in range(1, flushed + 1)]
    assert report.recovered_by_scan and not report.ok
    assert 'metadata.yaml' in str(report) and 'not closed cleanly' in str(report)
    assert_reindex_makes_it_readable_by_rosbags(bag, [state_rows(i) for i in
                                                      range(1, flushed + 1)])


def gear_twin(*args):
    exe = shutil.which('gear-twin') or str(Path(sys.executable).with_name('gear-twin'))
    return subprocess.run([exe, *map(str, args)], capture_output=True, text=True, timeout=120)


def assert_reindex_makes_it_readable_by_rosbags(log, state_batches):
    """``gear-twin reindex LOG``: then rosbags (which needs the index) reads every message."""
    highlevel = pytest.importorskip('rosbags.highlevel')
    before, _ = read_log(log)
    with pytest.raises(Exception):               # noqa: B017 - rosbags has no common base
        with highlevel.AnyReader([log]) as reader:
            list(reader.messages())
    proc = gear_twin('reindex', log)
    assert proc.returncode == 0 and 'Traceback' not in proc.stderr, proc.stderr
    assert f'{len(before)} messages rewritten' in proc.stdout
    after, report = read_log(log)
    assert report.ok, str(report)
    assert [(m.topic, m.log_time_ns, m.publish_time_ns) for m in after] == \
        [(m.topic, m.log_time_ns, m.publish_time_ns) for m in before]
    if log.is_dir():
        assert (log / 'metadata.yaml').exists()
    with highlevel.AnyReader([log]) as reader:
        decoded = [(c.topic, t, reader.deserialize(raw, c.msgtype))
                   for c, t, raw in reader.messages()]
    assert [(topic, t) for topic, t, _ in decoded] == [(m.topic, m.log_time_ns) for m in before]
    batches = [np.asarray(msg.data).reshape(msg.layout.dim[0].size, msg.layout.dim[1].size)
               for topic, _, msg in decoded if topic == '/gear/state']
    assert len(batches) == len(state_batches)
    for got, want in zip(batches, state_batches):
        np.testing.assert_array_equal(got, want)


def test_reindex_of_a_truncated_split_bag_and_of_a_bare_file(tmp_path, messages, bare):
    bag = tmp_path / 'bag'
    w, _ = write(bag, messages, split_size_bytes=20_000)
    last = w.files[-1]
    last.write_bytes(last.read_bytes()[:last.stat().st_size // 2])
    (bag / 'metadata.yaml').unlink()
    _, report = read_log(bag)
    assert not report.ok
    kept = read_log(bag)[0]
    want = [io_bag.decode_batch(m.data)[1] for m in kept if m.topic == '/gear/state']
    assert_reindex_makes_it_readable_by_rosbags(bag, want)
    assert sorted(p.name for p in bag.iterdir()) == sorted(
        [f.name for f in w.files] + ['metadata.yaml'])
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == len(kept)
    qos = yaml.safe_load(LogReader(bag).channel_metadata()['/gear/params'][
        'offered_qos_profiles'])
    assert qos[0]['durability'] == 'transient_local'          # the recorded QoS is kept
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(bare[0].read_bytes()[:bare[0].stat().st_size * 2 // 3])
    kept = read_log(cut)[0]
    assert_reindex_makes_it_readable_by_rosbags(
        cut, [io_bag.decode_batch(m.data)[1] for m in kept if m.topic == '/gear/state'])
    assert not list(tmp_path.glob('.*reindex*'))               # nothing left beside it


def test_reindex_refuses_what_it_cannot_repair(tmp_path, bare):
    text = tmp_path / 'notes.mcap'
    text.write_text('not a recording\n' * 10)
    proc = gear_twin('reindex', text)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr
    assert str(text) in proc.stderr and 'left as it is' in proc.stderr
    assert text.read_text() == 'not a recording\n' * 10
    proc = gear_twin('reindex', tmp_path / 'missing')
    assert proc.returncode == 2 and 'no such file' in proc.stderr
    proc = gear_twin('reindex', bare[0], '--output', text)
    assert proc.returncode == 2 and 'exists' in proc.stderr and 'Traceback' not in proc.stderr
    out = tmp_path / 'copy.mcap'
    assert gear_twin('reindex', bare[0], '--output', out).returncode == 0
    assert [m.data for m in read_log(out)[0]] == [m.data for m in read_log(bare[0])[0]]


def test_recovery_scan_streams_the_file(tmp_path):
    """A 24 MB file without summary is scanned with a few chunks in memory, not the file."""
    tracemalloc = pytest.importorskip('tracemalloc')
    path = tmp_path / 'big.mcap'
    rng = np.random.default_rng(1)
    w = McapLogWriter(path, chunk_size=256 * 1024, flush_interval_s=1e9)
    w.add_topic('/gear/state', BATCH)
    n = 0
    while w.bytes_written < 24e6:
        rows = rng.normal(size=(64, 8))                        # incompressible
        w.write('/gear/state', serialize_message(common.batch_message(STATE, rows)), T0 + n)
        n += 1
    w.flush()
    size = w.bytes_written
    path.write_bytes(path.read_bytes()[:size])                 # as if killed: no summary
    tracemalloc.start()
    try:
        reader = LogReader(path)
        count = sum(1 for _ in reader)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert reader.report.recovered_by_scan and count == n
    assert peak < size / 4, f'peak {peak / 1e6:.1f} MB for a {size / 1e6:.1f} MB file'


def test_repeated_problems_are_summarised():
    report = io_bag.ReadReport('x.mcap')
    for i in range(1000):
        report.problem(f'x.mcap: message {i} unreadable', kind='unreadable messages')
    report.problem('x.mcap: something else')
    lines = str(report).splitlines()
    assert len(lines) == 1 + SHOWN + 2
    assert lines[-1].endswith(f'and {1000 - SHOWN} more: unreadable messages')


def test_qos_names_are_rclpy_short_keys():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile
    from rclpy.qos import ReliabilityPolicy
    profile = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.
                         BEST_EFFORT, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         liveliness=LivelinessPolicy.MANUAL_BY_TOPIC, depth=3)
    got = rostypes.qos_dict(profile)
    assert (got['history'], got['reliability'], got['durability'], got['liveliness'],
            got['depth']) == ('keep_all', 'best_effort', 'transient_local', 'manual_by_topic', 3)
    assert got['deadline'] == {'sec': 0, 'nsec': 0}              # rmw's 'default'


def damaged(source, dest, cut=None, flips=(), extra=b''):
    data = bytearray(source.read_bytes())
    for at in flips:
        data[at] ^= 0xFF
    if cut is not None:
        data = data[:cut]
    dest.write_bytes(bytes(data) + extra)
    return dest


def test_damaged_inputs_give_a_report_and_every_readable_message(tmp_path, bare, messages):
    path, boundaries = bare
    size = path.stat().st_size
    want = expected(messages)
    chunk3 = boundaries[3][0] + 80          # inside chunk 4's compressed data

    cases = {
        'empty': (dict(cut=0), 0, 'empty file'),
        'inside magic': (dict(cut=5), 0, 'truncated'),
        'inside first chunk': (dict(cut=boundaries[0][0] + 100), 0, 'truncated'),
        'inside a message index': (dict(cut=boundaries[1][0] - 20), 10, 'truncated'),
        'mid file': (dict(cut=boundaries[12][0] + 33), 120, 'truncated'),
        'on a chunk boundary': (dict(cut=boundaries[7][0]), 70, 'without a footer'),
        'summary cut': (dict(cut=size - 40), len(want), 'not closed cleanly'),
        'no footer': (dict(cut=size - 8), len(want), 'not closed cleanly'),
        'bad chunk, summary intact': (dict(flips=(chunk3,)), len(want) - 10, 'skipped'),
        'bad chunk, truncated': (dict(flips=(chunk3,), cut=boundaries[20][0] + 5), 190,
                                 'skipped'),
        'garbage appended': (dict(extra=b'\x00junk' * 50), len(want), 'not closed cleanly'),
    }
    for name, (damage, count, words) in cases.items():
        broken = damaged(path, tmp_path / (name.replace(' ', '_').replace(',', '') + '.mcap'),
                         **damage)
        got, report = read_log(broken)
        tuples = as_tuples(got)
        assert len(tuples) == count, f'{name}: {report}'
        assert set(tuples) <= set(want) and tuples == sorted(tuples, key=want.index), name
        assert not report.ok and words in str(report), f'{name}: {report}'
    # not an MCAP file at all
    text = tmp_path / 'notes.mcap'
    text.write_text('these are not the bytes you are looking for\n' * 20)
    got, report = read_log(text)
    assert got == [] and 'not an MCAP file' in str(report)


def test_damaged_rosbag2_directories(tmp_path, messages):
    bag = tmp_path / 'bag'
    w, _ = write(bag, messages, split_size_bytes=20_000)
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed\n')
    (bag / 'odd.mcap').mkdir()                    # a directory named like a file: ignored
    got, report = read_log(bag)
    assert as_tuples(got) == expected(messages) and 'unreadable metadata' in str(report)
    assert f'{bag / "metadata.yaml"}: unreadable' in str(report)
    shutil.rmtree(bag)
    w, _ = write(bag, messages, split_size_bytes=20_000)
    lost = w.files[1]
    lost.unlink()
    got, report = read_log(bag)
    assert f'{lost.name}: listed in metadata.yaml but missing' in str(report)
    assert 0 < len(got) < len(messages) and set(as_tuples(got)) <= set(expected(messages))
    with pytest.raises(io_bag.LogReadError, match='no such file'):
        LogReader(tmp_path / 'nothing')
    (tmp_path / 'sqlite').mkdir()
    (tmp_path / 'sqlite' / 'x.db3').write_bytes(b'')
    with pytest.raises(io_bag.LogReadError, match='sqlite3'):
        LogReader(tmp_path / 'sqlite')


def test_writer_errors_name_the_argument(tmp_path):
    with pytest.raises(ValueError, match='compression'):
        McapLogWriter(tmp_path / 'a.mcap', compression='bz2')
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'x').write_text('x')
    with pytest.raises(FileExistsError):
        McapLogWriter(tmp_path / 'full')
    w = McapLogWriter(tmp_path / 'b.mcap')
    with pytest.raises(KeyError, match='add_topic'):
        w.write('/nope', b'')
    w.add_topic('/a', BATCH)
    with pytest.raises(ValueError, match='is std_msgs/msg/Float64MultiArray'):
        w.add_topic('/a', 'std_msgs/msg/String')
    w.close()


def test_rrd_exports_pass_rerun_verify(tmp_path, messages):
    rerun_log = pytest.importorskip('gear_twin.io.rerun_log',
                                    reason='rerun-sdk not installed: no .rrd export to check')
    from gear_twin.core.study import PointResult
    rec = tmp_path / 'rec.mcap'
    rng = np.random.default_rng(0)
    spp = 8
    w = McapLogWriter(rec)
    for topic, type_name in TOPICS.items():
        w.add_topic(topic, type_name)
    w.add_topic('/gear/poincare', BATCH)
    w.add_topic('/gear/force', BATCH)
    w.add_topic('/gear/lle', BATCH)
    w.write('/gear/params', serialize_message(String(data=json.dumps(
        {'omega_n_rad_s': 2000.0, 'samples_per_period': spp, 'epoch': 0, 'params': {}}))), T0)
    for i in range(200):
        t = (i * spp + np.arange(spp)) / spp * 2.7
        z = np.column_stack([t] + [np.cos(t + j) for j in range(6)] + [t / 2.7])
        log = T0 + (i + 1) * 10 ** 6
        w.write('/gear/state', serialize_message(common.batch_message(STATE, z)), log)
        w.write('/gear/poincare', serialize_message(common.batch_message(STATE, z[:1])), log)
        force = np.column_stack([t / 2000.0, z[:, 5] * 1e3, z[:, 1], z[:, 2], z[:, 3]])
        w.write('/gear/force', serialize_message(common.batch_message(
            ('time_s', 'mesh_force_n', 'bearing_force_1_n', 'bearing_force_2_n',
             'load_factor'), force)), log)
        if i % 20 == 19:
            w.write('/gear/lle', serialize_message(common.batch_message(
                ('t', 'lle1', 'lle2', 'lle_mesh'), [[t[-1], 0.02, -0.01, 0.01]])), log)
            status = common.status('gear_twin/regime', 2, 'chaotic',
                                   {'regime': 'chaotic', 'period': None, 'lle': 0.02,
                                    't_end': float(t[-1])})
            w.write('/gear/regime', serialize_message(status), log)
            w.write('/diagnostics', serialize_message(DiagnosticArray(status=[status])), log)
    w.close()
    report = rerun_log.log_recording(rec, tmp_path / 'rec.rrd', spectrum_periods=16)
    assert report.ok, str(report)
    values = np.linspace(1.0, 3.0, 6)
    results = [PointResult(omega=v, backlash=1.0, regime='periodic', period=1, lle=-0.01,
                           lle2=-0.02, lle_mesh=-0.01, zero_one=0.0, confidence=0.9, reason='',
                           section=rng.normal(size=(20, 6)), peaks=np.zeros(0),
                           history=np.zeros((0, 6)), final_state=np.zeros(6),
                           local_lle=np.zeros(0)) for v in values]
    rerun_log.log_sweep('omega', values, results, tmp_path / 'sweep.rrd')
    for rrd in ('rec.rrd', 'sweep.rrd'):
        assert (tmp_path / rrd).stat().st_size > 1000
    assert_valid_rrd(tmp_path / 'rec.rrd', tmp_path / 'sweep.rrd')


def test_rerun_text_log_level_of_a_diagnostic_status():
    """A DiagnosticStatus level arrives as bytes from rclpy: a WARN must not become INFO."""
    from gear_twin.io.rerun_log import text_log_level
    status = common.status('gear_monitor: regime', DiagnosticStatus.WARN, 'intermittent', {})
    assert isinstance(status.level, bytes)
    assert text_log_level(status.level) == 'WARN'
    assert [text_log_level(x) for x in (0, 2)] == ['INFO', 'ERROR']


def test_type_lookups_without_an_ament_prefix_path_use_this_python_prefix(monkeypatch, tmp_path):
    """Outside ./run (no AMENT_PREFIX_PATH) the wheels' ``<sys.prefix>/share`` is searched."""
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    path = rostypes.share_file('std_msgs', 'msg', 'String', '.json')
    assert path is not None and Path(path).is_relative_to(sys.prefix), path
    monkeypatch.setattr(rostypes, 'prefixes', lambda: [str(tmp_path)])
    assert rostypes.share_file('std_msgs', 'msg', 'String', '.json') is None
