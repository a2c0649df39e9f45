"""ATI Net F/T over UDP (RDT): codec on bytes, and the driver against a loopback UDP emulator with faults."""

from __future__ import annotations

import struct
import time

import numpy as np
import pytest
from fakes.ft_emulator import AtiEmulator
from hypothesis import given, settings
from hypothesis import strategies as st

from hrc_cli.drivers.ft import ati, open_sensor
from hrc_cli.errors import DeviceError
from hrc_cli.io.profiles import load_profile


def test_request_and_record_layout():
    assert ati.request(ati.CMD_STREAM, 0) == bytes.fromhex("1234 0002 00000000")
    assert ati.request(ati.CMD_BIAS) == bytes.fromhex("1234 0042 00000000")
    assert ati.parse_request(bytes.fromhex("1234 0000 00000000")) == (0, 0)
    assert ati.parse_request(bytes.fromhex("4321 0002 00000000")) is None
    rec = ati.encode_record(70000, 5, 0, np.array([1.5, -2.0, 10.0, 0.1, -0.2, 0.3]), 1e6, 1e6)
    assert len(rec) == 36 and struct.unpack(">III", rec[:12]) == (70000, 5, 0)
    assert struct.unpack(">6i", rec[12:]) == (1500000, -2000000, 10000000, 100000, -200000, 300000)
    f = ati.AtiDecoder(1e6, 1e6).feed(rec)[0]
    np.testing.assert_allclose(f.wrench, [1.5, -2.0, 10.0, 0.1, -0.2, 0.3])
    assert f.seq == 70000 % 65536


def test_wrong_size_and_error_status_are_dropped_and_counted():
    dec = ati.AtiDecoder()
    good = ati.encode_record(1, 1, 0, np.ones(6), 1e6, 1e6)
    assert dec.feed(good[:35]) == [] and dec.stats.malformed == 1
    assert dec.feed(ati.encode_record(2, 2, 0x80000000, np.ones(6), 1e6, 1e6)) == [] and dec.stats.rejected == 1
    assert len(dec.feed(good)) == 1 and dec.stats.frames == 1


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=80))
def test_random_datagrams_never_crash_or_yield_an_error_record(data):
    for f in ati.AtiDecoder().feed(data):
        assert len(f.raw) == 36 and struct.unpack(">I", f.raw[8:12])[0] == 0 and np.all(np.isfinite(f.wrench))


@pytest.mark.timeout(30)
def test_ati_over_udp_with_faults():
    faults = {50: "drop", 51: "drop", 80: "bad_size", 120: "status", 200: "stall"}
    with AtiEmulator(rate_hz=500.0, faults=faults, stall_s=0.2) as emu:
        sensor = open_sensor(f"ati:{emu.port}", load_profile("ur5e"))
        sensor.start()
        try:
            end = time.monotonic() + 1.2
            seen = {}
            while time.monotonic() < end:
                s = sensor.latest()
                if s is not None:
                    seen[s.seq] = s.wrench
                time.sleep(0.001)
            h = sensor.health
        finally:
            sensor.close()
        deadline = time.monotonic() + 2
        while emu.commands[-1:] != [ati.CMD_STOP] and time.monotonic() < deadline:
            time.sleep(0.01)
        assert emu.commands[:2] == [ati.CMD_STOP, ati.CMD_STREAM] and emu.commands[-1] == ati.CMD_STOP
    assert h.extra["malformed"] == 1 and h.rejected == 1
    assert h.gaps == 2 + 1 + 1 + 1  # two dropped, the short one, the error record, the stalled one
    assert h.extra["stalls"] >= 1  # the injected one (a loaded host may add its own)
    good = dict(emu.good_sent())
    for seq, w in seen.items():  # nothing invented
        np.testing.assert_allclose(w, good[seq], atol=1e-6)


def test_ati_no_answer_is_a_clear_error():
    with AtiEmulator(mute=True) as emu, pytest.raises(DeviceError) as err:
        open_sensor(f"ati:{emu.port}", load_profile()).start()
    assert "no valid frame" in str(err.value) and "49152" in str(err.value)
