"""Counter-device frames: exact round trip, the documented layout, each corruption rejected."""
import struct
import zlib

import numpy as np
import pytest

from gear_io.frame import (
    HEADER_BYTES,
    MAX_COUNTS,
    MAX_FRAME_BYTES,
    Frame,
    FrameError,
    FrameStream,
    pack_frame,
    unpack_frame,
)


def make(count=100, encoder='pinion', seq=7, first=3600, ticks=123_456_789_012, clock=80_000_000):
    counts = np.arange(1000, 1000 + count, dtype=np.uint32)
    return Frame(encoder, seq, clock, first, ticks, counts)


def reseal(raw: bytes) -> bytes:
    """Recompute the CRC after editing a frame, so a later check is the one that fails."""
    body = raw[:-4]
    return body + struct.pack('<I', zlib.crc32(body))


def test_round_trip_and_units():
    f = make()
    raw = pack_frame(f)
    assert len(raw) == 40 + 4 * 100
    g = unpack_frame(raw)
    assert (g.encoder_id, g.sequence, g.clock_hz, g.first_pulse_index, g.first_edge_ticks) == (
        'pinion', 7, 80_000_000, 3600, 123_456_789_012)
    np.testing.assert_array_equal(g.counts, f.counts)
    assert g.intervals_s[0] == 1000 / 80e6 and g.intervals_s.dtype == np.float64
    assert g.stamp_s == 123_456_789_012 / 80e6
    assert g.end_pulse_index == 3700
    assert unpack_frame(pack_frame(make(encoder='gear'))).encoder_id == 'gear'


def test_layout_matches_readme_table():
    raw = pack_frame(make(count=2, encoder='gear', seq=0x01020304, first=0x1112131415161718,
                          ticks=0x2122232425262728, clock=0x31323334))
    assert raw[0:4] == b'GENC' and raw[4] == 1 and raw[5] == 1 and raw[6:8] == b'\0\0'
    assert struct.unpack_from('<I', raw, 8)[0] == 0x01020304
    assert struct.unpack_from('<I', raw, 12)[0] == 0x31323334
    assert struct.unpack_from('<Q', raw, 16)[0] == 0x1112131415161718
    assert struct.unpack_from('<Q', raw, 24)[0] == 0x2122232425262728
    assert struct.unpack_from('<I', raw, 32)[0] == 2
    assert struct.unpack_from('<2I', raw, 36) == (1000, 1001)
    assert struct.unpack_from('<I', raw, 44)[0] == zlib.crc32(raw[:44])
    assert HEADER_BYTES == 36 and MAX_FRAME_BYTES == 40 + 4 * MAX_COUNTS


def corrupt(edit):
    raw = bytearray(pack_frame(make()))
    return bytes(edit(raw))


@pytest.mark.parametrize('reason,data', [
    ('short', b'GENC\x01'),
    ('magic', corrupt(lambda r: b'GEND' + r[4:])),
    ('version', reseal(corrupt(lambda r: r[:4] + b'\x02' + r[5:]))),
    ('crc', corrupt(lambda r: r[:50] + bytes([r[50] ^ 0x40]) + r[51:])),
    ('crc', corrupt(lambda r: r[:-1] + bytes([r[-1] ^ 1]))),
    ('length', corrupt(lambda r: r[:-8])),
    ('length', corrupt(lambda r: r + b'\0\0\0\0')),
    ('length', reseal(corrupt(lambda r: r[:32] + struct.pack('<I', 99) + r[36:]))),
    ('encoder', reseal(corrupt(lambda r: r[:5] + b'\x07' + r[6:]))),
    ('malformed', reseal(corrupt(lambda r: r[:6] + b'\x01\x00' + r[8:]))),
    ('malformed', reseal(corrupt(lambda r: r[:12] + b'\0\0\0\0' + r[16:]))),
    ('malformed', reseal(corrupt(lambda r: r[:36] + b'\0\0\0\0' + r[40:]))),
])
def test_each_corruption_rejected(reason, data):
    with pytest.raises(FrameError) as err:
        unpack_frame(data)
    assert err.value.reason == reason, str(err.value)


def test_oversize_rejected_by_count_before_reading_it():
    header = struct.pack('<4sBBHIIQQI', b'GENC', 1, 0, 0, 0, 1000, 0, 0, MAX_COUNTS + 1)
    with pytest.raises(FrameError) as err:
        unpack_frame(header + bytes(8))
    assert err.value.reason == 'oversize'
    raw = pack_frame(make(count=600))
    with pytest.raises(FrameError) as err:
        unpack_frame(raw, max_counts=500)
    assert err.value.reason == 'oversize'
    with pytest.raises(FrameError):
        pack_frame(make(count=MAX_COUNTS + 1))


def test_pack_is_strict():
    for bad in (make(encoder='shaft'), make(clock=0), make(seq=2**32),
                Frame('pinion', 0, 1000, 0, 0, np.array([5, 0], np.uint32)),
                Frame('pinion', 0, 1000, 0, 0, np.array([1.5]))):
        with pytest.raises(FrameError):
            pack_frame(bad)


def test_stream_resynchronises_after_garbage_and_bad_frames():
    good = [pack_frame(make(seq=i, first=100 * i)) for i in range(4)]
    bad_crc = bytearray(good[1])
    bad_crc[60] ^= 0xFF
    stream = b''.join([b'noise', good[0], b'GENC' + b'\xff' * 40, bytes(bad_crc), good[1],
                       b'\x00GE', good[2], good[3][:10]])
    fs = FrameStream()
    out = []
    for i in range(0, len(stream), 37):      # arbitrary read sizes
        out += fs.feed(stream[i:i + 37])
    frames = [f for f in out if isinstance(f, Frame)]
    errors = [e for e in out if isinstance(e, FrameError)]
    assert [f.sequence for f in frames] == [0, 1, 2]
    assert sorted(e.reason for e in errors) == ['crc', 'oversize']
    assert fs.garbage_bytes > 0
    out = fs.feed(good[3][10:])
    assert [f.sequence for f in out] == [3]
