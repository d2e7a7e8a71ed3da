"""
``gear-twin replay`` on bad recordings, as a user runs it: no traceback, what is readable is used.

Each case is built from the committed sample log (decoded, changed, and written again with
mcap_ros2's writer, an independent one, as logs from other systems are) or is the sample with
damaged bytes. Every case runs as ``gear-twin replay LOG`` and ``gear-twin replay LOG --json``.
Exit status: 0 = analysed (problems on stderr as a warning), 2 = nothing to analyse.
"""

import json
import math
import os
from pathlib import Path
import shutil
import struct
import subprocess
import sys

import pytest

from gear_twin.io.bag import decode_message, LogReader, McapLogWriter, read_log
from gear_twin.io.bag.reader import SHOWN_REPEATS

ROOT = Path(__file__).resolve().parent.parent
BAG = ROOT / 'bags' / 'point_omega_3.0'
pytestmark = pytest.mark.skipif(not BAG.is_dir(), reason=f'sample log {BAG} missing')
GEAR_TWIN = shutil.which('gear-twin') or str(Path(sys.executable).with_name('gear-twin'))
ACME_DEFINITION = 'float64[] samples\nstring note\n'
"""A message type of a package that is not installed (acme_msgs/msg/Batch)."""


def gear_twin(*args):
    return subprocess.run([GEAR_TWIN, *map(str, args)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


def sample():
    """Return [(topic, type, definition, log time, decoded message)] of the sample log."""
    return [(m.topic, m.type_name, m.schema.data.decode(), m.log_time_ns, decode_message(m))
            for m in LogReader(BAG)]


def write(path, records):
    """Write records [(topic, type, definition, log time, message)] with mcap_ros2's writer."""
    from mcap_ros2.writer import Writer
    schemas = {}
    with open(path, 'wb') as f:
        writer = Writer(f)
        for topic, type_name, definition, t, msg in records:
            key = (type_name, definition)
            if key not in schemas:
                schemas[key] = writer.register_msgdef(type_name, definition)
            writer.write_message(topic, schemas[key], msg, log_time=t)
        writer.finish()
    return path


def params_text(msg, **changes):
    info = json.loads(msg.data)
    info.update(changes)
    return {'data': json.dumps(info)}


def with_nan_rows(msg, every):
    """Return a copy of a batch whose z1..z6 are NaN in every ``every``-th row."""
    n, c = msg.layout.dim[0].size, msg.layout.dim[1].size
    data = list(msg.data)
    for r in range(0, n, every):
        for j in range(1, 7):
            data[r * c + j] = math.nan
    return {'layout': msg.layout, 'data': data}


def patch_chunk_index(source, dest):
    """Copy an intact MCAP with every summary ChunkIndex pointing 3 bytes past its chunk."""
    data = bytearray(source.read_bytes())
    footer = len(data) - 8 - 29                  # Footer record (29 bytes), then the magic
    at = struct.unpack_from('<Q', data, footer + 9)[0]          # summary_start
    patched = 0
    while at < footer:
        opcode, length = data[at], struct.unpack_from('<Q', data, at + 1)[0]
        if opcode == 0x08:             # ChunkIndex: start time, end time, chunk_start_offset
            offset = struct.unpack_from('<Q', data, at + 9 + 16)[0]
            struct.pack_into('<Q', data, at + 9 + 16, offset + 3)
            patched += 1
        at += 9 + length
    assert patched
    dest.write_bytes(bytes(data))
    return dest


@pytest.fixture(scope='module')
def cases(tmp_path_factory):
    """{name: (log path, exit status, words stderr must hold, check of the timeline)}."""
    tmp = tmp_path_factory.mktemp('bad')
    records = sample()
    state = [r for r in records if r[0] == '/gear/state']
    params = next(r for r in records if r[0] == '/gear/params')
    regime = next(r for r in records if r[0] == '/gear/regime')
    float32 = 'std_msgs/msg/Float32MultiArray'
    out = {}

    def case(name, recs, status, *words, timeline=None):
        out[name] = (write(tmp / f'{name}.mcap', recs), status, words, timeline)

    case('state schema is not Float64MultiArray',
         [(t, float32 if t == '/gear/state' else ty, d, lt, m) for t, ty, d, lt, m in records],
         2, f'{len(state)} /gear/state message(s) recorded as {float32}, not '
         'std_msgs/msg/Float64MultiArray: skipped', 'no /gear/state rows to analyse')
    case('regime schema from a package not installed, state intact',
         [(t, 'acme_msgs/msg/Batch', ACME_DEFINITION, lt, {'samples': [1.0], 'note': 'x'})
          if t == '/gear/regime' else (t, ty, d, lt, m) for t, ty, d, lt, m in records],
         0, 'recorded as acme_msgs/msg/Batch, not diagnostic_msgs/msg/DiagnosticStatus',
         timeline='intact')
    case('state schema from a package not installed',
         [(t, 'acme_msgs/msg/Batch', ACME_DEFINITION, lt, {'samples': [1.0], 'note': 'x'})
          if t == '/gear/state' else (t, ty, d, lt, m) for t, ty, d, lt, m in records],
         2, 'recorded as acme_msgs/msg/Batch, not std_msgs/msg/Float64MultiArray')
    case('foreign topics beside intact ones',
         records + [('/acme/batch', 'acme_msgs/msg/Batch', ACME_DEFINITION, lt,
                     {'samples': [0.5] * 3, 'note': 'other system'}) for _, _, _, lt, _ in state],
         0, timeline='intact')
    bad_params = params[:4] + (params_text(params[4], samples_per_period=0),)
    case('params with samples_per_period 0 only',
         [bad_params if r is params else r for r in records],
         2, '/gear/params at log time',
         'samples_per_period must be an integer in [1, 8192], got 0', 'no valid /gear/params')
    early = (params[0], params[1], params[2], state[0][3] - 1, bad_params[4])
    case('a bad params announcement before the good one', [early] + records,
         0, 'samples_per_period must be an integer in [1, 8192], got 0', timeline='intact')
    deep = (params[0], params[1], params[2], state[0][3] - 1,
            {'data': '{"params": ' + '[' * 20000 + ']' * 20000 + '}'})
    case('a deeply nested params announcement before the good one', [deep] + records,
         0, '/gear/params at log time', 'JSON nested deeper than', timeline='intact')
    incomplete = params[:4] + (params_text(params[4], params={'omega': 3.0}),)
    case('an incomplete params announcement only',
         [incomplete if r is params else r for r in records],
         2, 'missing parameter(s): backlash, clearance_1', 'no valid /gear/params')
    repeated = []
    for k, r in enumerate(records):
        repeated.append(r)
        if r[0] == '/gear/state' and k % 10 == 0:
            repeated.append(r[:3] + (r[3] + 1, r[4]))
    case('every 10th state message recorded twice', repeated,
         0, 'messages repeat an earlier one: left out', timeline='intact')
    twins = list(records)
    for r in state:             # a second twin on the same topic, 1000 periods later
        info = {'layout': r[4].layout, 'data': list(r[4].data)}
        c = r[4].layout.dim[1].size
        for i in range(0, len(info['data']), c):
            info['data'][i] += 1000 * 2 * math.pi / 3.0
            info['data'][i + 7] += 1000
        twins.append(r[:3] + (r[3] + 1, info))
    twins.sort(key=lambda r: r[3])
    case('two twins interleaved on the state topic', twins,
         2, 'stream broke', 'more than one publisher on the topic')
    nan_at = {id(r) for r in state[len(state) // 2:]}
    case('NaN rows in the second half',
         [r[:4] + (with_nan_rows(r[4], 3),) if id(r) in nan_at else r for r in records],
         0, 'hold NaN or inf: left out of the analysis', timeline='finite')
    case('NaN in every state row',
         [r[:4] + (with_nan_rows(r[4], 1),) if r[0] == '/gear/state' else r for r in records],
         2, 'hold NaN or inf', 'no /gear/state rows to analyse')
    unreadable = {'level': 0, 'name': 'gear_twin/regime', 'message': '', 'hardware_id': '',
                  'values': [{'key': 't_end', 'value': 'soon'},
                             {'key': 'window_regime', 'value': 'chaotic'}]}
    garbage = [('/gear/regime', regime[1], regime[2], lt + k, unreadable)
               for _, _, _, lt, _ in state for k in (1, 2, 3)]
    path = write(tmp / 'thousands of bad regime messages.mcap', records + garbage)
    out['thousands of bad regime messages'] = (path, 0, ('more:',), 'intact')
    garbled = tmp / 'garbled_state_bytes.mcap'
    with McapLogWriter(garbled) as w:             # raw bytes: a few state messages cut
        for k, m in enumerate(LogReader(BAG)):
            w.add_topic(m.topic, m.type_name)
            cut = m.topic == '/gear/state' and k % 120 == 0
            w.write(m.topic, m.data[:len(m.data) // 3] if cut else m.data, m.log_time_ns)
    out['garbled state bytes'] = (garbled, 0, ('/gear/state at log time', 'do not decode',
                                               'more: /gear/state messages left out'), None)
    (mcap,) = BAG.glob('*.mcap')
    out['chunk index offsets wrong'] = (
        patch_chunk_index(mcap, tmp / 'chunk_index_wrong.mcap'), 0,
        ('the chunk index is wrong',), 'intact')
    binary = tmp / 'binary_metadata'
    shutil.copytree(BAG, binary)
    (binary / 'metadata.yaml').write_bytes(bytes(range(256)) * 8)
    out['binary metadata.yaml'] = (binary, 0, (f'{binary / "metadata.yaml"}: unreadable',),
                                   'intact')
    return out


@pytest.fixture(scope='module')
def intact():
    proc = gear_twin('replay', BAG, '--json')
    assert proc.returncode == 0, proc.stderr
    timeline = json.loads(proc.stdout)
    assert timeline
    return timeline


CASES = ['state schema is not Float64MultiArray',
         'regime schema from a package not installed, state intact',
         'state schema from a package not installed', 'foreign topics beside intact ones',
         'params with samples_per_period 0 only', 'a bad params announcement before the good one',
         'a deeply nested params announcement before the good one',
         'an incomplete params announcement only',
         'every 10th state message recorded twice', 'two twins interleaved on the state topic',
         'NaN rows in the second half', 'NaN in every state row',
         'thousands of bad regime messages', 'garbled state bytes', 'chunk index offsets wrong',
         'binary metadata.yaml']


@pytest.mark.parametrize('name', CASES)
@pytest.mark.parametrize('as_json', [False, True], ids=['table', 'json'])
def test_replay_of_a_bad_log(cases, intact, name, as_json):
    path, status, words, timeline = cases[name]
    proc = gear_twin('replay', path, *(['--json'] if as_json else []))
    err = proc.stderr
    assert 'Traceback' not in err + proc.stdout, err
    assert proc.returncode == status, f'{name}: exit {proc.returncode}\n{err}'
    if words:
        assert str(path) in err, err                        # the message names the file ...
        for w in words:                                      # ... and the problem
            assert w in err, f'{name}: {w!r} not in\n{err}'
    assert len(err.splitlines()) <= 3 + 2 * SHOWN_REPEATS + 4, err     # summarised
    if as_json:
        got = json.loads(proc.stdout)
        if timeline == 'intact':
            assert got == intact
        elif timeline == 'finite':
            assert got and all(math.isfinite(s['lle']) for s in got)
            assert [got[0][k] for k in ('start', 'regime', 'period')] == \
                [intact[0][k] for k in ('start', 'regime', 'period')]
        elif status == 2:
            assert got == []
    elif status == 0:
        windows = int(proc.stdout.split(' windows,')[0].split()[-1])
        assert windows > 0


def test_thousands_of_bad_messages_give_a_few_lines(cases):
    path, _, _, _ = cases['thousands of bad regime messages']
    (_, report) = read_log(path)
    assert report.ok                     # the file itself is intact: the replay finds the rest
    proc = gear_twin('replay', path)
    lines = proc.stderr.splitlines()
    more = [line for line in lines if 'more:' in line]
    assert proc.returncode == 0 and more, proc.stderr
    assert len(lines) < 15


def test_a_foreign_type_decodes_from_its_recorded_definition(cases):
    """acme_msgs is not installed: the definition in the schema is enough (mcap_ros2)."""
    path = cases['foreign topics beside intact ones'][0]
    msg = next(m for m in LogReader(path, topics={'/acme/batch'}))
    decoded = decode_message(msg)
    assert decoded.samples == [0.5] * 3 and decoded.note == 'other system'
    assert not os.path.isdir(os.path.join(sys.prefix, 'share', 'acme_msgs'))


def test_batches_decode_alike_with_rosbags_and_with_mcap_ros2():
    """Every batch of the sample logs: the rosbags path gives mcap_ros2's channels and rows."""
    import numpy as np
    from gear_twin.core.streams import BATCH_TYPE
    from gear_twin.io.bag import decode_batch
    from gear_twin.io.batch import read_batch
    batches = 0
    for log in sorted((ROOT / 'bags').iterdir()):
        for raw in LogReader(log):
            if raw.type_name == BATCH_TYPE:
                channels, rows = decode_batch(raw)
                reference = read_batch(decode_message(raw))
                assert channels == reference[0] and np.array_equal(rows, reference[1])
                rows[0, 0] = 0.0                        # the rows are the caller's to change
                batches += 1
    assert batches > 1000


def test_only_the_stock_batch_definition_takes_the_rosbags_path():
    import re
    from gear_twin.core.streams import BATCH_TYPE
    from gear_twin.io.bag import decode_batch, DecodeError, decoding, rostypes
    stock = rostypes.message_definition(BATCH_TYPE)
    assert stock and decoding._batch_store(stock.encode()) is not None
    for changed in (re.sub(r'float64\[\]\s+data', 'float32[] data', stock),
                    stock + '\nuint8 extra', 'not a message definition {'):
        assert changed != stock and decoding._batch_store(changed.encode()) is None, changed
    with pytest.raises(DecodeError):
        decode_batch(b'\x00\x01\x00\x00\xff\xff')           # truncated CDR: an error, no crash
