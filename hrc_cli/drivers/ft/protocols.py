"""Start/stop sequences of each F/T model on an open port (the only I/O besides the reader thread)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from hrc_cli.drivers.ft import ati, robotiq, sri
from hrc_cli.drivers.ft.framing import StreamDecoder
from hrc_cli.drivers.ft.reader import Port
from hrc_cli.errors import DeviceError


@dataclass
class RobotiqProtocol:
    """FT 300 / 300-S: stop any running stream (0xFF run), then FC16 0x0200 → register 410."""

    rate_hz: float = robotiq.RATE_HZ
    stop_wait_s: float = 0.5
    kind: str = "robotiq"
    baud: int = robotiq.BAUD
    has_seq: bool = False

    def decoder(self) -> StreamDecoder:
        return robotiq.RobotiqDecoder()

    def start_stream(self, port: Port, url: str) -> dict[str, Any]:
        port.write(robotiq.STOP_STREAM)
        time.sleep(self.stop_wait_s)
        port.reset_input_buffer()
        port.write(robotiq.START_STREAM)
        return {"model": "Robotiq FT 300", "rate_hz": self.rate_hz}

    def stop_stream(self, port: Port) -> None:
        port.write(robotiq.STOP_STREAM)


@dataclass
class SriProtocol:
    """M8128: ``AT+SMPF``, ``AT+DCKMD=SUM``, ``AT+SGDM`` (E mode), each acknowledged, then ``AT+GSD``."""

    rate_hz: float = sri.RATE_HZ
    ack_timeout_s: float = 0.5
    kind: str = "sri"
    baud: int = sri.BAUD
    has_seq: bool = True

    def decoder(self) -> StreamDecoder:
        return sri.SriDecoder()

    def _ask(self, port: Port, line: bytes, url: str) -> str:
        port.write(line)
        name = line.split(b"=")[0].split(b"+")[-1].strip().decode()
        deadline = time.monotonic() + self.ack_timeout_s
        buf = b""
        while time.monotonic() < deadline:
            buf += port.read(max(1, port.in_waiting))
            for cmd, value, ok in sri.parse_acks(buf):
                if cmd == name:
                    if not ok:
                        raise DeviceError(f"SRI M8128 on {url} refused {line.strip().decode()}: {buf!r}")
                    return value
        raise DeviceError(
            f"SRI M8128 on {url} did not answer {line.strip().decode()} within {self.ack_timeout_s:g} s",
            hint=f"check power, cable, and that the port runs at {self.baud} baud (8N1)",
        )

    def start_stream(self, port: Port, url: str) -> dict[str, Any]:
        port.write(sri.STOP_STREAM)
        time.sleep(0.05)
        port.reset_input_buffer()
        acks = {c.decode().strip(): self._ask(port, c, url) for c in sri.setup_commands(self.rate_hz)}
        port.write(sri.START_STREAM)
        return {"model": "SRI M8128", "rate_hz": self.rate_hz, "acks": acks}

    def stop_stream(self, port: Port) -> None:
        port.write(sri.STOP_STREAM)


@dataclass
class AtiProtocol:
    """ATI Net F/T: RDT request 0x0002 (unlimited samples) over UDP; 0x0000 stops."""

    rate_hz: float = 1000.0
    counts_per_force: float = 1_000_000.0
    counts_per_torque: float = 1_000_000.0
    kind: str = "ati"
    baud: int = 0
    has_seq: bool = True
    hint: str = "check the address (udp://HOST:49152), the network, and that the box is powered"

    def decoder(self) -> ati.AtiDecoder:
        return ati.AtiDecoder(self.counts_per_force, self.counts_per_torque)

    def start_stream(self, port: Port, url: str) -> dict[str, Any]:
        port.write(ati.request(ati.CMD_STOP))
        port.reset_input_buffer()
        port.write(ati.request(ati.CMD_STREAM, 0))
        return {"model": "ATI Net F/T (RDT/UDP)", "rate_hz": self.rate_hz}

    def stop_stream(self, port: Port) -> None:
        port.write(ati.request(ati.CMD_STOP))
