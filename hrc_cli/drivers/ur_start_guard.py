"""Stop the control script at once when a run is ended while ur_rtde's control constructor runs.

``RTDEControlInterface(...)`` uploads the control script and waits until the controller plays it
(hundreds of ms, up to seconds), holding the GIL the whole time: no Python code runs, so a Ctrl+C,
SIGTERM or SIGHUP is acted on only when the constructor returns, and a SIGKILL leaves the uploaded
script running with no watchdog set yet. Two things still work without the GIL: CPython's C-level
signal handler writes the signal's number to the file given to :func:`signal.set_wakeup_fd`, and
other processes run. So, for the constructor's duration, :func:`dashboard_stop_on_signal` starts
a small stdlib-only watcher process (this file, run as a script) reading the other end of that
pipe. On SIGINT/SIGTERM/SIGHUP, or when the pipe closes without the "done" byte (hrc was killed),
the watcher sends the dashboard server's ``stop`` (Universal Robots, "Dashboard Server, port
29999", article 15690: "Stops running program"), and sends it again while ``running`` answers
"Program running: true" (the script may start after the first ``stop``), for at most
``STOP_WINDOW_S``. When the constructor returns, hrc writes "done" and the watcher exits; hrc itself
then closes what started (``stopScript``). docs/safety.md has the fault matrix.
"""

from __future__ import annotations

import contextlib
import io
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

DONE = b"D"  # not a signal number on Linux (1-64)
TRIGGERS = frozenset({signal.SIGINT, signal.SIGTERM, signal.SIGHUP})
STOP_WINDOW_S = 5.0     # how long the watcher keeps a program from running once triggered
POLL_S = 0.02           # how often it asks ``running`` meanwhile


@contextlib.contextmanager
def dashboard_stop_on_signal(host: str, port: int, timeout_s: float = 1.0) -> Iterator[None]:
    """Within the block, an ending signal (or hrc's death) makes a watcher process send the
    dashboard's ``stop`` to ``host:port`` within milliseconds, GIL or not. Only in the main thread
    of a POSIX process (where ``set_wakeup_fd`` is allowed); elsewhere, and if the watcher cannot
    start, the block runs unguarded (the signal is then acted on when the block ends, as before)."""
    if os.name != "posix" or threading.current_thread() is not threading.main_thread():
        yield
        return
    r, w = os.pipe()
    try:
        child: subprocess.Popen | None = subprocess.Popen(
            [sys.executable, "-I", "-S", __file__, host, str(port), str(timeout_s)],
            stdin=r, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        child = None
    os.close(r)
    if child is None:
        os.close(w)
        yield
        return
    os.set_blocking(w, False)
    old = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    try:
        yield
    finally:
        signal.set_wakeup_fd(old)
        with contextlib.suppress(OSError):
            os.write(w, DONE)
        os.close(w)
        try:
            child.wait(timeout=timeout_s + 1.0)  # at once, unless it was triggered and is mid-request
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


# -- the watcher process (stdlib only: it runs with -I -S) ---------------------------------------------
def _ask(f: io.RawIOBase, line: str) -> str:
    f.write(line.encode() + b"\n")
    return f.readline().decode(errors="replace").strip()


def _keep_stopped(host: str, port: int, timeout_s: float, fd: int, window_s: float = STOP_WINDOW_S) -> None:
    """Send ``stop``; then, until "done" arrives on ``fd`` (-1: none will) or ``window_s`` ends,
    ``stop`` again whenever ``running`` says a program runs."""
    end = time.monotonic() + window_s
    f: io.RawIOBase | None = None
    while True:
        try:
            if f is None:
                f = socket.create_connection((host, port), timeout=timeout_s).makefile("rwb", buffering=0)
                f.readline()  # the greeting
                _ask(f, "stop")
            elif _ask(f, "running").endswith("true"):
                _ask(f, "stop")
        except OSError:
            f = None
        if time.monotonic() >= end:
            return
        if fd < 0:
            time.sleep(POLL_S)
        elif select.select([fd], [], [], POLL_S)[0]:
            data = os.read(fd, 64)
            if DONE in data:
                return
            if not data:  # hrc died meanwhile: keep stopping until the window ends
                fd = -1


def _watch(argv: list[str]) -> None:
    host, port, timeout_s = argv[1], int(argv[2]), float(argv[3])
    while True:
        data = os.read(0, 64)
        if not data:  # hrc is gone without saying "done": a SIGKILL during the constructor
            _keep_stopped(host, port, timeout_s, -1)
            return
        for i, b in enumerate(data):
            if b == DONE[0]:
                return
            if b in TRIGGERS:  # "done" in the same read: one stop, hrc's own close does the rest
                _keep_stopped(host, port, timeout_s, 0, 0.0 if DONE in data[i:] else STOP_WINDOW_S)
                return


if __name__ == "__main__":
    _watch(sys.argv)
