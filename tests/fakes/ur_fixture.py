"""Start the fake UR controller (tests/fakes/fake_ur.py) in a subprocess on its own 127.x.y.z address."""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

FAKE = Path(__file__).with_name("fake_ur.py")
CB3 = "3.15.7.106331"
ESERIES = "5.11.1.108318"


@dataclass
class FakeUr:
    host: str
    log: Path
    proc: subprocess.Popen

    def records(self) -> list[dict]:
        """The fake's log, one record a line. The last piece may be a line still being written, and a read
        that races the fake's append can come back torn (seen once in CI): such a read is taken again,
        up to 50 times 10 ms apart, then the error is the test's."""
        for _ in range(49):
            try:
                return self._read_records()
            except json.JSONDecodeError:
                time.sleep(0.01)
        return self._read_records()

    def _read_records(self) -> list[dict]:
        if not self.log.exists():
            return []
        lines = self.log.read_text().split("\n")[:-1]
        return [json.loads(line) for line in lines if line.strip()]

    def commands(self, name: str | None = None) -> list[dict]:
        return [r for r in self.records() if "id" in r and (name is None or r["name"] == name)]

    def names(self) -> list[str]:
        return [r["name"] for r in self.commands()]

    def names_once_logged(self, last: str, timeout: float = 3.0) -> list[str]:
        """The command names once ``last`` is the newest one logged (the fake logs on its own process,
        so a command the driver has already sent may still be on its way), or as they are after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        names = self.names()
        while (not names or names[-1] != last) and time.monotonic() < deadline:
            time.sleep(0.02)
            names = self.names()
        return names

    def event(self, kind: str) -> dict | None:
        found = [r for r in self.records() if r.get("event") == kind]
        return found[-1] if found else None

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=5)


def free_loopback() -> str:
    """A random 127.x.y.z address (Linux routes all of 127/8 to lo); the fake retries on a clash."""
    rnd = random.Random(os.getpid() ^ int.from_bytes(os.urandom(4), "little"))
    return f"127.{rnd.randint(20, 250)}.{rnd.randint(1, 250)}.{rnd.randint(2, 250)}"


def start_fake(tmp: Path, *args: str, version: str = CB3, tries: int = 5) -> FakeUr:
    for _ in range(tries):
        host = free_loopback()
        log = tmp / f"fake-ur-{host}.jsonl"
        proc = subprocess.Popen(
            [sys.executable, str(FAKE), "--host", host, "--log", str(log), "--version", version, "--lifetime", "90", *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        line = proc.stdout.readline() if proc.stdout else ""
        if line.strip() == "READY":
            return FakeUr(host, log, proc)
        proc.kill()
        proc.wait(timeout=5)
    raise RuntimeError("could not start the fake UR controller")


def unused_loopback() -> str:
    """An address where nothing listens."""
    return free_loopback()
