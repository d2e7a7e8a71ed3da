"""
One damaged chunk costs that chunk only: the other chunks of the file are read.

A copy of a bags/ recording gets one chunk's framing (its record length) overwritten. With the
chunk index intact the index still locates every other chunk; without a summary (a truncated
file) the sequential scan finds the next chunk after the damage. The expected messages come from
mcap's own reader, chunk by chunk, on the intact file.
"""

from collections import Counter
import os
import shutil
import struct

from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
import pytest

from gear_twin.io.bag import read_log

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BAG = os.path.join(ROOT, 'bags', 'ramp_omega_3.0_to_2.3')
NAME = 'ramp_omega_3.0_to_2.3_0.mcap'


def chunk_messages(path):
    """Return [(chunk index, [(topic, log time, data) ...]) ...] of an intact file, in order."""
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
        topics = {c.id: c.topic for c in summary.channels.values()}
        out = []
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(ci.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            out.append((ci, [(topics[r.channel_id], r.log_time, bytes(r.data))
                             for r in breakup_chunk(chunk) if isinstance(r, Message)]))
    return out


def damage_length(path, chunk_index):
    """Overwrite the record length of the chunk at ``chunk_index`` with one past the file end."""
    with open(path, 'r+b') as f:
        f.seek(chunk_index.chunk_start_offset + 1)
        f.write(struct.pack('<Q', os.path.getsize(path) * 4))


@pytest.fixture
def copy(tmp_path):
    """Return (path of the copied recording, its .mcap file, chunks with their messages)."""
    bag = tmp_path / 'bag'
    shutil.copytree(BAG, bag)
    chunks = chunk_messages(bag / NAME)
    assert len(chunks) > 20
    return bag, bag / NAME, chunks


def messages_of(chunks, skip):
    return Counter(m for k, (_, ms) in enumerate(chunks) if k not in skip for m in ms)


def test_an_intact_index_reads_every_undamaged_chunk(copy):
    bag, mcap_file, chunks = copy
    bad = len(chunks) // 3
    damage_length(mcap_file, chunks[bad][0])
    messages, report = read_log(bag)
    got = Counter((m.topic, m.log_time_ns, bytes(m.data)) for m in messages)
    assert got == messages_of(chunks, {bad}), report
    assert report.complete and report.bad_chunks == 1 and not report.recovered_by_scan, report
    offset = chunks[bad][0].chunk_start_offset
    assert any(f'byte {offset}' in p for p in report.problems), report
    times = [m.log_time_ns for m in messages]
    assert times == sorted(times)


def test_the_scan_resynchronises_after_a_damaged_chunk(copy):
    bag, mcap_file, chunks = copy
    bad = len(chunks) // 3
    damage_length(mcap_file, chunks[bad][0])
    # Cut the file inside the last chunk: no footer, no summary, so only the scan can read it.
    last = chunks[-1][0]
    with open(mcap_file, 'r+b') as f:
        f.truncate(last.chunk_start_offset + last.chunk_length // 2)
    messages, report = read_log(bag)
    got = Counter((m.topic, m.log_time_ns, bytes(m.data)) for m in messages)
    assert got == messages_of(chunks, {bad, len(chunks) - 1}), report
    assert report.recovered_by_scan and report.complete, report
    offset = chunks[bad][0].chunk_start_offset
    assert any(f'byte {offset}' in p for p in report.problems), report


def test_a_chunk_failing_its_crc_costs_that_chunk_only(copy):
    """Framing intact, content damaged: found while reading through the index, then skipped."""
    bag, mcap_file, chunks = copy
    bad = len(chunks) // 2
    ci = chunks[bad][0]
    with open(mcap_file, 'r+b') as f:             # a byte in the middle of the compressed data
        f.seek(ci.chunk_start_offset + ci.chunk_length - ci.chunk_length // 3)
        byte = f.read(1)
        f.seek(-1, os.SEEK_CUR)
        f.write(bytes((byte[0] ^ 0xff,)))
    messages, report = read_log(bag)
    got = Counter((m.topic, m.log_time_ns, bytes(m.data)) for m in messages)
    assert got == messages_of(chunks, {bad}), report
    assert report.bad_chunks == 1 and not report.recovered_by_scan, report
    assert any(f'byte {ci.chunk_start_offset}' in p for p in report.problems), report
    times = [m.log_time_ns for m in messages]
    assert times == sorted(times)
