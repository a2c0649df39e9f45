"""Each F/T protocol end to end: driver ↔ pseudo-terminal emulator paced at the real rate, faults injected.

Assertions on counts allow for a loaded 2-core CI host (a late read thread), never for invented data:
every sample the driver returns must equal one the emulator sent as a good frame.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from fakes.ft_emulator import FtEmulator

from hrc_cli.drivers.ft import open_sensor
from hrc_cli.drivers.ft.protocols import RobotiqProtocol, SriProtocol
from hrc_cli.drivers.ft.reader import FtReader, ReaderConfig
from hrc_cli.errors import DeviceError
from hrc_cli.io.profiles import load_profile

CFG = ReaderConfig(stale_after_s=0.15, first_sample_timeout_s=2.0)


def _reader(emu: FtEmulator) -> FtReader:
    proto = RobotiqProtocol(stop_wait_s=0.02) if emu.kind == "robotiq" else SriProtocol(rate_hz=emu.rate_hz)
    return FtReader(emu.port, proto, CFG)


def _wait_for(cond, timeout: float = 2.0) -> bool:
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        time.sleep(0.005)
    return bool(cond())


def _collect(reader: FtReader, seconds: float) -> list:
    out, last = [], None
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        s = reader.latest()
        if s is not None and (last is None or s.t != last.t):
            out.append(s)
            last = s
        time.sleep(0.002)
    return out


def _assert_nothing_invented(samples, emu: FtEmulator, bias=np.zeros(6), by_seq: bool = False) -> None:
    good = emu.good_sent()
    if by_seq:
        table = dict(good)
        for s in samples:
            assert s.seq in table, f"seq {s.seq} was never sent as a good frame"
            np.testing.assert_allclose(s.wrench + bias, table[s.seq], atol=1e-5)
    else:
        sent = np.array([w for _, w in good])
        for s in samples:
            assert np.min(np.max(np.abs(sent - (s.wrench + bias)), axis=1)) < 1e-9


@pytest.mark.timeout(30)
def test_robotiq_stream_at_100hz_with_faults():
    faults = {20: "bad_checksum", 30: "truncate", 40: "drop", 41: "drop", 42: "drop", 43: "drop", 60: "stall"}
    with FtEmulator("robotiq", faults=faults, stall_s=0.3) as emu:
        reader = _reader(emu)
        reader.start()
        try:
            assert emu.commands[-1].startswith(b"\x09\x10\x01\x9a")  # FC16 register 410 start command
            samples = _collect(reader, 1.4)
            n_before = len(emu.good_sent())
            h = reader.health
            n_good = len(emu.good_sent())
        finally:
            reader.close()
        assert _wait_for(lambda: b"STOP" in emu.commands)  # the 0xFF run was sent on close
    assert h.extra["bad_checksum"] == 1
    assert h.extra["truncated"] == 1
    # four dropped frames, plus the bad and the truncated one (lost as well); more only if the host
    # stalled the reader for long
    assert 4 <= h.gaps <= 4 + 2 + 3
    assert h.extra["stalls"] >= 1
    assert n_before - 20 <= h.samples <= n_good  # every good frame, but up to 0.2 s may still be in flight (loaded host)
    assert len(samples) > 30
    _assert_nothing_invented(samples, emu)


@pytest.mark.timeout(30)
def test_sri_stream_with_faults_and_sequence_gaps():
    faults = {15: "bad_checksum", 25: "truncate", 35: "drop", 36: "drop", 50: "stall"}
    with FtEmulator("sri", rate_hz=200.0, faults=faults, stall_s=0.3) as emu:
        reader = _reader(emu)
        reader.start()
        try:
            assert [c.split(b"=")[0] for c in emu.commands[1:4]] == [b"AT+SMPF", b"AT+DCKMD", b"AT+SGDM"]
            assert emu.rate_hz == 200.0 and reader.info["acks"]["AT+SMPF=200"] == "200"
            samples = _collect(reader, 1.0)
            h = reader.health
        finally:
            reader.close()
        assert _wait_for(lambda: emu.commands[-1] == b"AT+GSD=STOP")
    assert h.extra["bad_checksum"] == 1 and h.extra["truncated"] == 1
    # bad + truncated + 2 dropped + the stalled frame are all missing sequence numbers
    assert h.gaps == 5
    assert h.extra["stalls"] >= 1  # the injected one (a loaded host may add its own)
    assert len(samples) > 50
    _assert_nothing_invented(samples, emu, by_seq=True)


@pytest.mark.timeout(30)
def test_stall_is_reported_by_healthy_and_sample_not_refreshed():
    with FtEmulator("sri", rate_hz=100.0, faults={30: "stall"}, stall_s=0.5) as emu:
        reader = _reader(emu)
        reader.start()
        try:
            assert _wait_for(lambda: reader.latest() is not None and reader.latest().seq >= 29, 3.0)
            deadline = time.monotonic() + 3.0
            while reader.healthy() is None and time.monotonic() < deadline:
                time.sleep(0.005)
            reason = reader.healthy()
            stale = reader.latest()
            assert reason is not None and "stalled" in reason
            assert stale is not None and stale.seq == 29  # the last good frame, with its own arrival time
            assert time.monotonic() - stale.t > CFG.stale_after_s
            assert reader.wait_for_samples(reader.health.samples + 5, 2.0)  # survives: data flows again
            assert reader.healthy() is None and reader.latest().seq > 30
        finally:
            reader.close()


@pytest.mark.timeout(30)
def test_zeroing_removes_the_bias():
    const = np.array([1.5, -2.0, 9.81, 0.01, -0.02, 0.03])
    with FtEmulator("robotiq", wrench=lambda i: const) as emu:
        reader = _reader(emu)
        reader.start()
        try:
            bias = reader.zero(0.2)
            np.testing.assert_allclose(bias, const, atol=1e-9)
            np.testing.assert_allclose(reader.latest().wrench, 0.0, atol=1e-9)
        finally:
            reader.close()


@pytest.mark.timeout(20)
def test_start_command_without_reply_fails_with_what_to_check():
    with FtEmulator("sri", mute=True) as emu:
        t0 = time.monotonic()
        with pytest.raises(DeviceError) as err:
            _reader(emu).start()
        assert time.monotonic() - t0 < 2.0
        assert "did not answer AT+SMPF" in str(err.value) and "115200" in str(err.value)
    with FtEmulator("robotiq", mute=True) as emu:
        with pytest.raises(DeviceError) as err:
            FtReader(emu.port, RobotiqProtocol(stop_wait_s=0.0), ReaderConfig(first_sample_timeout_s=0.3)).start()
        assert "no valid frame" in str(err.value) and "19200" in str(err.value)


def test_missing_port_is_one_clear_error():
    with pytest.raises(DeviceError) as err:
        open_sensor("robotiq:/dev/does-not-exist", load_profile()).start()
    assert "/dev/does-not-exist" in str(err.value)


@pytest.mark.timeout(20)
def test_sri_over_socket_url():
    with FtEmulator("sri", transport="tcp") as emu:
        reader = open_sensor(f"sri:{emu.port}", load_profile())
        reader.start()
        try:
            assert reader.wait_for_samples(20, 2.0)
            _assert_nothing_invented([reader.latest()], emu, by_seq=True)
        finally:
            reader.close()


def test_spec_parsing():
    from hrc_cli.drivers.ft import parse_spec
    from hrc_cli.errors import InputError

    assert parse_spec("robotiq:/dev/ttyUSB0") == ("robotiq", "/dev/ttyUSB0")
    assert parse_spec("SRI:socket://10.0.0.2:4008") == ("sri", "socket://10.0.0.2:4008")
    assert parse_spec("/dev/pts/3", "sri") == ("sri", "/dev/pts/3")
    assert parse_spec("socket://127.0.0.1:4008") == ("robotiq", "socket://127.0.0.1:4008")
    assert parse_spec("ati:udp://192.168.1.1:49152") == ("ati", "udp://192.168.1.1:49152")
    for bad in ("bogus:/dev/x", "robotiq:", ""):
        with pytest.raises(InputError):
            parse_spec(bad)


@pytest.mark.timeout(20)
def test_unplugged_sensor_is_reported_not_hidden():
    emu = FtEmulator("sri")
    emu.start()
    reader = _reader(emu)
    reader.start()
    try:
        assert reader.wait_for_samples(5, 2.0)
        last = reader.latest()
        emu.stop()  # the "USB cable" goes: the pty's master side closes
        assert _wait_for(lambda: reader.health.error is not None, 3.0)
        assert "read failed" in reader.healthy() and not reader.health.connected
        assert reader.latest().seq >= last.seq  # still the last good frame, nothing new invented
    finally:
        reader.close()
