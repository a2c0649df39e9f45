"""Device-driver benchmark: F/T decoding, pty latency and the UR adapter's per-period cost, side by side.

1. F/T decoding (Robotiq FT 300 stream, 20 000 frames, 1 in 50 corrupted, some with header bytes
   ``20 4E`` inside the payload), in this run on the same bytes:
     hrc RobotiqDecoder      resynchronising, CRC16 checked, every fault counted
     read_until split        the usual pattern of small FT 300 readers (split on ``20 4E``, unpack,
                             optional CRC) re-implemented here; it is *not* the ft300python package
   Columns: frames/s decoded, frames returned, frames wrong or lost versus what was sent.
2. pty round trip (SRI M8128 frames at 1 kHz through ``os.openpty()`` + FtReader): write → sample latency.
3. UR: one control period against the fake controller (subprocess, CB3 125 Hz), µs per period of
     hrc UrArm               state() (pose, speed, force, quaternion) + servo_pose() (clamps, rotvec)
     raw ur_rtde             getTimestamp + getActualTCPPose/Speed/Force + servoL, no checks
     floor                   raw + one ArmState of numpy arrays from those values (one np.array, its
                             slices), no rotation, no checks: what any driver returning ArmState pays
     raw + kickWatchdog      raw and one kickWatchdog: what a period would cost if it kicked the script's
                             watchdog (hrc's servo periods do not: each servoL feeds it; wait_period
                             kicks only in a period without a command, e.g. teach mode)
     hrc + healthy()         the hrc row and UrArm.healthy(), which the control loop also calls each
                             period (isConnected, safety mode, runtime state, staleness)
     hrc, turning            the hrc row with an orientation that turns every period (0.15 rad/s about z,
                             the curtain-wall demonstration's yaw is 9° in 4 s; its own last command kept
                             apart from the other rows'): servo_pose's rotation vector is computed anew
                             each period, where the hrc row holds the orientation (last period's is reused)
   i.e. what the adapter adds on top of the library; the ratios are to raw. Numbers, never assertions.
4. UR fault matrix (``--faults``): `hrc replay --driver ur` against the fake (e-Series, 500 Hz), ended by
   SIGINT / SIGTERM / SIGHUP / two Ctrl+C's / Ctrl+C at start-up / SIGKILL / a frozen controller / a
   full disk: what the controller received and how soon (host CLOCK_MONOTONIC, shared with the fake).

Usage: python bench/bench_devices.py [--frames 20000] [--faults] [--only ur]
"""

from __future__ import annotations

import argparse
import struct
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from hrc_cli.drivers.ft import robotiq  # noqa: E402
from hrc_cli.drivers.ft.framing import crc16_modbus  # noqa: E402


def make_stream(n: int, seed: int = 0) -> tuple[bytes, np.ndarray, set[int]]:
    rng = np.random.default_rng(seed)
    w = np.round(rng.uniform(-100, 100, (n, 6)), 2)
    w[:, 3:] = np.round(w[:, 3:] / 50, 3)
    w[::37, 0] = 200.0  # Fx = 0x4E20: the header pattern inside the payload
    frames = [bytearray(robotiq.encode_frame(x)) for x in w]
    bad = set(range(25, n, 50))
    for i in bad:
        frames[i][7] ^= 0x10
    return b"".join(bytes(f) for f in frames), w, bad


def split_decoder(data: bytes, check_crc: bool) -> list[np.ndarray]:
    """The usual small-reader pattern: split on the header, take 14 bytes after it, unpack."""
    out = []
    for part in data.split(b"\x20\x4e")[1:]:
        if len(part) < 14:
            continue
        body = part[:14]
        if check_crc and struct.unpack("<H", body[12:14])[0] != crc16_modbus(b"\x20\x4e" + body[:12]):
            continue
        c = struct.unpack("<6h", body[:12])
        out.append(np.array([c[0] / 100, c[1] / 100, c[2] / 100, c[3] / 1000, c[4] / 1000, c[5] / 1000]))
    return out


def score(got: list[np.ndarray], sent: np.ndarray, bad: set[int]) -> tuple[int, int]:
    """(wrong: returned values never sent as a good frame, lost: good frames not returned)."""
    good = {tuple(np.round(sent[i], 3)) for i in range(len(sent)) if i not in bad}
    keys = [tuple(np.round(g, 3)) for g in got]
    wrong = sum(k not in good for k in keys)
    lost = len(good - set(keys))
    return wrong, lost


def bench_decoding(n: int) -> None:
    data, sent, bad = make_stream(n)
    rows = []
    t0 = time.perf_counter()
    dec = robotiq.RobotiqDecoder()
    got = []
    for i in range(0, len(data), 64):  # chunks as a serial read would return them
        got += [f.wrench for f in dec.feed(data[i : i + 64])]
    dt = time.perf_counter() - t0
    rows.append(("hrc RobotiqDecoder", n / dt, len(got), *score(got, sent, bad),
                 f"bad={dec.stats.bad_checksum} trunc={dec.stats.truncated}"))
    for crc in (False, True):
        t0 = time.perf_counter()
        g = split_decoder(data, crc)
        dt = time.perf_counter() - t0
        rows.append((f"read_until split{' + CRC' if crc else ''}", n / dt, len(g), *score(g, sent, bad), "no counters"))
    print(f"F/T decoding: {n} Robotiq frames, {len(bad)} corrupted, {len(range(0, n, 37))} with 20 4E in the payload")
    print(f"{'decoder':28s} {'frames/s':>12s} {'returned':>9s} {'wrong':>6s} {'lost':>6s}  notes")
    for name, rate, ret, wrong, lost, note in rows:
        print(f"{name:28s} {rate:12.0f} {ret:9d} {wrong:6d} {lost:6d}  {note}")


def bench_pty(seconds: float = 2.0) -> None:
    from fakes.ft_emulator import FtEmulator

    from hrc_cli.drivers.ft.protocols import SriProtocol
    from hrc_cli.drivers.ft.reader import FtReader, ReaderConfig

    sent_t: dict[int, float] = {}

    with FtEmulator("sri", rate_hz=1000.0) as emu:
        orig = emu._write

        def stamped(data: bytes) -> None:
            if data[:2] == b"\xaa\x55" and len(data) in (31, 34):  # SUM8 or CRC32 frame
                sent_t[struct.unpack(">H", data[4:6])[0]] = time.perf_counter()
            orig(data)

        emu._write = stamped  # type: ignore[method-assign]
        reader = FtReader(emu.port, SriProtocol(rate_hz=1000.0), ReaderConfig(stale_after_s=0.5))
        lat = []
        reader.start()
        try:
            last = None
            end = time.perf_counter() + seconds
            while time.perf_counter() < end:
                s = reader.latest()
                if s is not None and s.seq != last:
                    last = s.seq
                    now = time.perf_counter()
                    if s.seq in sent_t:
                        lat.append(now - sent_t[s.seq])
                time.sleep(0.0002)
            h = reader.health
        finally:
            reader.close()
    a = np.array(lat) * 1e6
    print(f"\npty round trip, SRI M8128 at 1 kHz for {seconds:g} s: {h.samples} frames, {h.gaps} gaps, {h.bad_frames} bad")
    if a.size:
        print(f"write -> latest() latency (µs, includes the 0.2 ms polling): p50 {np.percentile(a, 50):.0f}  "
              f"p99 {np.percentile(a, 99):.0f}  max {a.max():.0f}   (earlier measurement: pyserial on a pty, median 51 µs)")


def bench_ur(periods: int = 400, version: str = "3.15.7.106331", rt_priority: int = 80) -> None:
    """UrArm state()+servo_pose() against the raw ur_rtde calls and the floor, in turn period by period
    (the same load for all), against the fake controller; watchdog at 2 Hz (the fake is Python on a shared host)."""
    try:
        import rtde_control  # noqa: F401
    except ImportError:
        print("\nUR: ur_rtde not installed, skipped")
        return
    from fakes.ur_fixture import start_fake

    from hrc_cli.drivers.base import ArmState
    from hrc_cli.drivers.ur import UrArm, UrConfig
    from hrc_cli.motion import quaternion as qt

    with tempfile.TemporaryDirectory() as tmp:
        fake = start_fake(Path(tmp), version=version)
        try:
            arm = UrArm(UrConfig(host=fake.host, stale_after_s=1.0, watchdog_hz=2.0, realtime_priority=rt_priority))
            arm.start()
            try:
                st = arm.state()
                r, c, cfg = arm._rtde_r, arm._rtde_c, arm.config

                rows = 6
                times: list[list[int]] = [[] for _ in range(rows)]  # hrc, raw, floor, raw + kick, hrc + healthy, turning
                turning = [qt.mul(qt.exp(np.array([0.0, 0.0, 0.075 * arm.period * i])), st.quat) for i in range(periods)]
                turn_cmd = None  # the turning row's own last command (servo_pose's clamps start from it)
                for k in range(rows * periods):
                    target = st.pos + np.array([1e-5 * (k // rows), 0, 0])
                    if k % rows == rows - 1:
                        held_cmd, arm._cmd = arm._cmd, turn_cmd or arm._cmd
                    t0 = time.perf_counter_ns()
                    if k % rows == 0:
                        arm.state()
                        arm.servo_pose(target, st.quat)
                    elif k % rows == 1:
                        r.getTimestamp()
                        p = r.getActualTCPPose()
                        r.getActualTCPSpeed()
                        r.getActualTCPForce()
                        c.servoL([*target.tolist(), *p[3:]], 0.0, 0.0, arm.period, cfg.lookahead_time, cfg.gain)
                    elif k % rows == 2:
                        ts = r.getTimestamp()
                        p = r.getActualTCPPose()
                        a = np.array([p[0], p[1], p[2], 0.0, 0.0, 0.0, 1.0, *r.getActualTCPSpeed(), *r.getActualTCPForce()])
                        tuple.__new__(ArmState, (ts, a[0:3], a[3:7], a[7:10], a[10:13], a[13:19]))
                        c.servoL([*target.tolist(), *p[3:]], 0.0, 0.0, arm.period, cfg.lookahead_time, cfg.gain)
                    elif k % rows == 3:
                        r.getTimestamp()
                        p = r.getActualTCPPose()
                        r.getActualTCPSpeed()
                        r.getActualTCPForce()
                        c.servoL([*target.tolist(), *p[3:]], 0.0, 0.0, arm.period, cfg.lookahead_time, cfg.gain)
                        c.kickWatchdog()
                    elif k % rows == 4:
                        arm.state()
                        arm.healthy(None)
                        arm.servo_pose(target, st.quat)
                    else:
                        arm.state()
                        arm.servo_pose(target, turning[k // rows])
                    dt = time.perf_counter_ns() - t0
                    times[k % rows].append(dt)
                    if k % rows == rows - 1:
                        turn_cmd, arm._cmd = arm._cmd, held_cmd
                    arm.wait_period()
                rt = arm._sched is not None
            finally:
                arm.close()
        finally:
            fake.stop()
    print(f"\nUR control period against the fake controller ({periods} periods each, in turn, "
          f"{1 / arm.period:.0f} Hz, SCHED_FIFO {'on' if rt else 'off'}), µs:")
    a_ours, a_raw, a_floor, a_kick, a_healthy, a_turn = (np.array(t) / 1e3 for t in times)
    for name, a in (("hrc UrArm state+servo_pose", a_ours), ("raw ur_rtde getters+servoL", a_raw),
                    ("floor raw + ArmState arrays", a_floor), ("raw + kickWatchdog", a_kick),
                    ("hrc + healthy()", a_healthy), ("hrc, turning", a_turn)):
        print(f"{name:30s} p50 {np.percentile(a, 50):8.1f}  p99 {np.percentile(a, 99):8.1f}  max {a.max():8.1f}")
    for name, a in (("ratio hrc / raw", a_ours), ("ratio floor / raw", a_floor), ("ratio raw+kick / raw", a_kick),
                    ("ratio hrc+healthy / raw", a_healthy), ("ratio hrc turning / raw", a_turn)):
        print(f"{name:30s} p50 {np.percentile(a, 50) / np.percentile(a_raw, 50):8.2f}  "
              f"p99 {np.percentile(a, 99) / np.percentile(a_raw, 99):8.2f}")


FAULT_PROFILE = """extends = "ur5e"
[safety]
max_tcp_accel = 20.0
watchdog_s = 1.0
stale_periods = 60
[ur]
stale_after_s = 0.5
call_timeout_s = 0.5
realtime_priority = 0
"""


def bench_faults() -> None:
    """Signal (or fault) to the first stop command the fake received, per row of docs/safety.md."""
    import os
    import signal
    import subprocess

    from fakes.ur_fixture import ESERIES, start_fake
    from test_ur_cli import _line_skill

    def cmd_host_t(fake, name):
        fake.names_once_logged("STOP_SCRIPT")  # the fake logs on its own process: let it catch up
        found = [r for r in fake.records() if r.get("name") == name]
        return found[0]["host_t"] if found else float("nan")

    def run(tmp, fake, skill, prof, out, extra=()):
        return subprocess.Popen([sys.executable, "-m", "hrc_cli", "replay", str(skill), "--driver", "ur", "--host", fake.host,
                                 "--profile", str(prof), "-o", str(out), *extra], cwd=REPO, env=dict(os.environ, HRC_DEBUG=""),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def until(cond, proc, timeout=60.0):
        end = time.monotonic() + timeout
        while not cond() and time.monotonic() < end and proc.poll() is None:
            time.sleep(0.001)

    rows = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        prof = tmp / "faults.toml"
        prof.write_text(FAULT_PROFILE + "watchdog_hz = 2.0\n")
        skill = _line_skill(tmp, duration=6.0)
        for name, sigs in (("SIGINT", [signal.SIGINT]), ("SIGTERM", [signal.SIGTERM]), ("SIGHUP", [signal.SIGHUP]),
                           ("double SIGINT", [signal.SIGINT, signal.SIGINT])):
            fake = start_fake(tmp, version=ESERIES)
            proc = run(tmp, fake, skill, prof, tmp / "f.mcap")
            until(lambda fake=fake: len(fake.commands("SERVOL")) >= 200, proc)
            t_sig = time.monotonic()
            for sg in sigs:
                proc.send_signal(sg)
            if "SERVO_STOP" in fake.names():
                name += " (ended before the signal)"
            _, err = proc.communicate(timeout=30)
            time.sleep(0.2)
            rows.append((name, "servoStop", cmd_host_t(fake, "SERVO_STOP") - t_sig, cmd_host_t(fake, "STOP_SCRIPT") - t_sig,
                         proc.returncode, "terminate called" in err))
            fake.stop()
        for name, sig in (("SIGINT at start-up", signal.SIGINT), ("SIGKILL at start-up", signal.SIGKILL)):
            fake = start_fake(tmp, "--script-start-delay", "0.5", version=ESERIES)
            proc = run(tmp, fake, skill, prof, tmp / "f.mcap")
            until(lambda fake=fake: fake.event("script") is not None, proc)
            time.sleep(0.05)
            t_sig = time.monotonic()
            proc.send_signal(sig)
            proc.communicate(timeout=30)
            time.sleep(0.7)  # past the script's start: the watcher stops it again
            stops = [r["host_t"] for r in fake.records() if r.get("event") == "dashboard" and r.get("line") == "stop"]
            rows.append((name, "dash. stop", (stops[0] - t_sig) if stops else float("nan"),
                         cmd_host_t(fake, "STOP_SCRIPT") - t_sig, proc.returncode, False))
            fake.stop()
        for hz in (10.0, 20.0):
            p2 = tmp / f"wd{hz:g}.toml"
            p2.write_text(FAULT_PROFILE + f"watchdog_hz = {hz}\n")
            fake = start_fake(tmp, version=ESERIES)
            proc = run(tmp, fake, skill, p2, tmp / "f.mcap")
            until(lambda fake=fake: len(fake.commands("SERVOL")) >= 200, proc)
            t_sig = time.monotonic()
            proc.kill()
            proc.communicate(timeout=30)
            end = time.monotonic() + 5
            while fake.event("watchdog") is None and time.monotonic() < end:
                time.sleep(0.005)
            ev = fake.event("watchdog")
            rows.append((f"SIGKILL, watchdog {hz:g} Hz", "script stops", (ev["host_t"] - t_sig) if ev else float("nan"),
                         float("nan"), proc.returncode, False))
            fake.stop()
        for stale in (0.05, 0.01):  # the tests' value, and the shipped ur5e profile's
            fake = start_fake(tmp, "--freeze-after-servo", "200", version=ESERIES)
            p3 = tmp / "stale.toml"
            p3.write_text(FAULT_PROFILE.replace("stale_after_s = 0.5", f"stale_after_s = {stale}") + "watchdog_hz = 2.0\n")
            proc = run(tmp, fake, skill, p3, tmp / "f.mcap")
            _, err = proc.communicate(timeout=60)
            time.sleep(0.2)
            recs = fake.records()
            off = next(r["host_t"] - r["t"] for r in recs if "host_t" in r and "id" in r)
            last = fake.event("last_packet")
            rows.append((f"frozen controller, stale_after_s {stale:g}", "servoStop",
                         cmd_host_t(fake, "SERVO_STOP") - (last["t"] + off), float("nan"), proc.returncode, False))
            fake.stop()
        full = tmp / "full.mcap"
        os.symlink("/dev/full", full)
        fake = start_fake(tmp, version=ESERIES)
        proc = run(tmp, fake, skill, prof, full)
        _, err = proc.communicate(timeout=60)
        time.sleep(0.2)
        n = len(fake.commands("SERVOL"))
        rows.append((f"disk full ({n} servoL sent)", "servoStop", float("nan"), float("nan"), proc.returncode, False))
        fake.stop()
    print("\nUR fault matrix against the fake (e-Series 500 Hz), host clock, ms from the signal/fault:")
    print(f"{'fault':28s} {'first stop':>12s} {'stop ms':>8s} {'stopScript ms':>14s} {'exit':>5s}  abort")
    for name, what, t_stop, t_script, rc, abort in rows:
        print(f"{name:28s} {what:>12s} {t_stop * 1e3:8.1f} {t_script * 1e3:14.1f} {rc:5d}  {abort}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--faults", action="store_true", help="also run the UR fault matrix (about a minute)")
    ap.add_argument("--only", choices=["ur"], help="only the UR parts")
    args = ap.parse_args()
    if args.only != "ur":
        bench_decoding(args.frames)
        bench_pty()
    bench_ur()
    if args.faults:
        bench_faults()


if __name__ == "__main__":
    main()
