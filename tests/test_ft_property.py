"""Property tests: random byte streams never crash the F/T decoders nor yield a frame with a bad checksum."""

from __future__ import annotations

import struct

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hrc_cli.drivers.ft import robotiq, sri
from hrc_cli.drivers.ft.framing import crc16_modbus, sum8

SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _robotiq_ok(raw: bytes) -> bool:
    return len(raw) == 16 and raw[:2] == b"\x20\x4e" and struct.unpack("<H", raw[14:])[0] == crc16_modbus(raw[:14])


def _sri_ok(raw: bytes) -> bool:
    return len(raw) == 31 and raw[:4] == b"\xaa\x55\x00\x1b" and raw[30] == sum8(raw[6:30])


# byte soup biased towards the header bytes, so candidate frames are common
_soup = st.lists(
    st.one_of(st.binary(max_size=40), st.sampled_from([b"\x20\x4e", b"\xaa\x55", b"\xaa\x55\x00\x1b", b"\xff"])),
    max_size=30,
).map(b"".join)


def _frames_robotiq(values: list[list[int]]) -> list[bytes]:
    return [robotiq.with_crc(b"\x20\x4e" + struct.pack("<6h", *v)) for v in values]


_i16 = st.lists(st.integers(-32768, 32767), min_size=6, max_size=6)
_f32 = st.lists(st.floats(-1e4, 1e4, width=32), min_size=6, max_size=6)


@SETTINGS
@given(data=_soup, chunks=st.lists(st.integers(1, 64), min_size=1, max_size=8))
def test_random_bytes_robotiq(data: bytes, chunks: list[int]):
    dec = robotiq.RobotiqDecoder()
    i = k = 0
    while i < len(data):
        n = chunks[k % len(chunks)]
        for f in dec.feed(data[i : i + n]):
            assert _robotiq_ok(f.raw) and np.all(np.isfinite(f.wrench))
        i += n
        k += 1


@SETTINGS
@given(data=_soup, chunks=st.lists(st.integers(1, 64), min_size=1, max_size=8))
def test_random_bytes_sri(data: bytes, chunks: list[int]):
    dec = sri.SriDecoder()
    i = k = 0
    while i < len(data):
        n = chunks[k % len(chunks)]
        for f in dec.feed(data[i : i + n]):
            assert _sri_ok(f.raw) and np.all(np.isfinite(f.wrench))
            assert 0 <= f.seq < 65536
        i += n
        k += 1


@SETTINGS
@given(values=st.lists(_i16, min_size=1, max_size=12), noise=st.lists(_soup, min_size=1, max_size=12))
def test_robotiq_good_frames_between_garbage_are_never_corrupted(values, noise):
    frames = _frames_robotiq(values)
    stream = b"".join(n + f for n, f in zip(noise * len(frames), frames, strict=False))
    out = robotiq.RobotiqDecoder().feed(stream)
    for f in out:
        assert _robotiq_ok(f.raw)
    if b"\x20" not in b"".join(noise):  # garbage that cannot start a header: exactly the frames sent
        assert [f.raw for f in out] == frames


@SETTINGS
@given(values=st.lists(_f32, min_size=1, max_size=10), garbage=_soup)
def test_sri_clean_stream_after_garbage_decodes_exactly(values, garbage):
    frames = [sri.encode_frame(i, v) for i, v in enumerate(values)]
    dec = sri.SriDecoder()
    out = dec.feed(garbage + b"".join(frames))
    for f in out:
        assert _sri_ok(f.raw)
    if b"\xaa" not in garbage:  # garbage that cannot start a header: exactly the frames sent
        assert [f.raw for f in out] == frames
    assert dec.stats.frames == len(out)
