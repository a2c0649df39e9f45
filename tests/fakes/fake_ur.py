"""A fake UR controller for wire-level tests: RTDE (30004), dashboard (29999) and script port (30003).

Run it in a **subprocess** (ur_rtde's constructors hold the GIL: ``rtde_python_bindings.cpp`` releases it in methods only)::

    python tests/fakes/fake_ur.py --host 127.0.0.5 --log cmds.jsonl [--version 3.15.7] [fault options]

It prints ``READY`` on stdout once all three ports listen. Every command the control script would
execute (decoded from ``input_int_register_0`` and the double registers) is appended to the JSONL log
as ``{"t": controller_time, "host_t": time.monotonic(), "id": N, "name": ..., "doubles": [...], "ints": [...]}``
(``host_t`` is the host's CLOCK_MONOTONIC, shared with the process under test, for latencies); the last state
packet sent before a fault is logged as ``{"event": "last_packet", "t": ...}``.

Model (not physics): ``servoL`` moves the TCP to the target at once; ``speedL`` integrates the twist;
in teach mode (freedrive) a scripted "hand" guides the TCP along a minimum-jerk straight line of
``--teach-move`` metres over ``--teach-duration`` seconds, with 8 N pushing along the motion.

Watchdog, as ur_rtde 1.6.5's control script does it: ``setWatchdog(f)`` is command 35 with ``f`` in
the first double register, and the script calls ``rtde_set_watchdog("input_int_register_0", f, "stop")``:
every RTDE input package that carries ``input_int_register_0`` (every ur_rtde command, and
``kickWatchdog``, which sends command 0) is an update; when none arrives for ``1/f`` s while the program
runs, the program stops: the motion ends (servo, speed, freedrive), ``runtime_state`` leaves PLAYING,
and ``{"event": "watchdog", "t": ..., "last_input": ..., "mode": ...}`` is logged. ``stopScript`` ends the
program and with it the watchdog.

Faults: ``--silent`` (RTDE accepts TCP, never answers), ``--script-start-delay S`` (the uploaded script
starts only after S s, as a slow controller: a window to interrupt ur_rtde's control constructor), ``--die-after-servo N`` (process exits after
the N-th servoL), ``--freeze-after-servo N`` (stops sending state, sockets stay open),
``--protective-stop-after-servo N`` (safety mode PROTECTIVE_STOP), ``--stop-on-reach-check N`` (a protective
stop ends the program at the N-th ``isPoseWithinSafetyLimits``, which is never answered), ``--robot-mode``, ``--safety-mode``,
``--no-dashboard``.

This mirrors ur_rtde 1.6.5 internals (command ids, register hand-shake): a contract test pinned to it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import socket
import struct
import sys
import threading
import time

CMD_NAMES = {
    0: "NO_CMD", 1: "MOVEJ", 2: "MOVEJ_IK", 3: "MOVEL", 4: "MOVEL_FK", 6: "FORCE_MODE", 7: "FORCE_MODE_STOP",
    8: "ZERO_FT_SENSOR", 9: "SPEEDJ", 10: "SPEEDL", 11: "SERVOJ", 12: "SERVOC", 13: "SET_STD_DIGITAL_OUT",
    15: "SPEED_STOP", 16: "SERVO_STOP", 17: "SET_PAYLOAD", 18: "TEACH_MODE", 19: "END_TEACH_MODE",
    24: "SERVOL", 35: "SET_WATCHDOG", 36: "IS_POSE_WITHIN_SAFETY_LIMITS", 255: "STOP_SCRIPT",
}
STREAMING = {6, 9, 10, 11, 12, 24}

OUT_TYPES = {
    "timestamp": "DOUBLE", "robot_mode": "INT32", "safety_mode": "INT32", "runtime_state": "UINT32",
    "robot_status_bits": "UINT32", "safety_status_bits": "UINT32", "joint_mode": "VECTOR6INT32",
    "actual_digital_input_bits": "UINT64", "actual_digital_output_bits": "UINT64", "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE", "actual_tool_accelerometer": "VECTOR3D", "payload": "DOUBLE",
    "payload_cog": "VECTOR3D", "output_bit_registers0_to_31": "UINT32", "output_bit_registers32_to_63": "UINT32",
}
for _name in ("actual_TCP_pose", "actual_TCP_speed", "actual_TCP_force", "actual_q", "actual_qd", "target_q",
              "target_qd", "target_TCP_pose", "target_TCP_speed", "ft_raw_wrench", "actual_current"):
    OUT_TYPES[_name] = "VECTOR6D"
IN_FIXED = {"external_force_torque": "VECTOR6D", "speed_slider_mask": "UINT32", "speed_slider_fraction": "DOUBLE",
            "standard_digital_output_mask": "UINT8", "standard_digital_output": "UINT8",
            "configurable_digital_output_mask": "UINT8", "configurable_digital_output": "UINT8",
            "tool_digital_output_mask": "UINT8", "tool_digital_output": "UINT8",
            "input_bit_registers0_to_31": "UINT32", "input_bit_registers32_to_63": "UINT32"}
FMT = {"BOOL": "?", "UINT8": "B", "INT32": "i", "UINT32": "I", "UINT64": "Q", "DOUBLE": "d",
       "VECTOR3D": "3d", "VECTOR6D": "6d", "VECTOR6INT32": "6i", "VECTOR6UINT32": "6I"}


def out_type(name: str) -> str:
    if name.startswith("output_int_register_"):
        return "INT32"
    if name.startswith("output_double_register_"):
        return "DOUBLE"
    if name.startswith("output_bit_register_"):
        return "BOOL"
    return OUT_TYPES.get(name, "NOT_FOUND")


def in_type(name: str) -> str:
    if name.startswith("input_int_register_"):
        return "INT32"
    if name.startswith("input_double_register_"):
        return "DOUBLE"
    if name.startswith("input_bit_register_"):
        return "BOOL"
    return IN_FIXED.get(name, "NOT_FOUND")


class Controller:
    """The shared state of the fake robot (one lock for everything)."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.lock = threading.Lock()
        self.t0 = time.monotonic()
        self.pose = [0.4, -0.1, 0.3, 0.0, math.pi, 0.0]
        self.speed = [0.0] * 6
        self.force = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self.q = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
        self.robot_mode = args.robot_mode
        self.safety_mode = args.safety_mode
        self.runtime_state = 1
        self.out_int = [0] * 48
        self.out_double = [0.0] * 48
        self.mode = "idle"  # idle | servo | speed | teach
        self.teach_start: tuple[float, list[float]] | None = None
        self.servo_count = 0
        self.frozen = False
        self.watchdog_hz = 0.0  # 0: off (no program, or setWatchdog never called)
        self.reach_checks = 0
        self.log_lock = threading.Lock()
        self.last_input = 0.0
        self.rng = random.Random(7)
        self.noise = args.force_noise
        self.log_file = open(args.log, "a", buffering=1) if args.log else None  # noqa: SIM115

    def now(self) -> float:
        return time.monotonic() - self.t0

    def log(self, record: dict) -> None:
        if self.log_file is not None:
            with self.log_lock:  # the RTDE, dashboard and watchdog threads all log: one whole line each
                self.log_file.write(json.dumps(record) + "\n")
                self.log_file.flush()

    def tick(self, dt: float) -> None:
        """Advance the model one output period (called by the streaming threads, at most every dt)."""
        if self.mode == "speed":
            self.pose = [p + v * dt for p, v in zip(self.pose, self.speed, strict=True)]
        elif self.mode == "teach" and self.teach_start is not None:
            t_start, p0 = self.teach_start
            T = self.args.teach_duration
            s = min(max((self.now() - t_start) / T, 0.0), 1.0)
            shape = 10 * s**3 - 15 * s**4 + 6 * s**5
            dshape = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
            move = self.args.teach_move
            new = [p0[i] + move[i] * shape for i in range(3)] + [p0[3], p0[4], p0[5] + 0.3 * shape]
            self.speed = [move[i] * dshape for i in range(3)] + [0.0, 0.0, 0.3 * dshape]
            self.pose = new
            norm = math.sqrt(sum(v * v for v in self.speed[:3])) or 1.0
            push = 8.0 if dshape > 1e-6 else 0.0
            self.force = [push * v / norm for v in self.speed[:3]] + [0.0, 0.0, 0.0]

    def field(self, name: str):
        if name == "timestamp":
            return self.now()
        if name in ("actual_TCP_pose", "target_TCP_pose"):
            return self.pose
        if name in ("actual_TCP_speed", "target_TCP_speed"):
            return self.speed
        if name in ("actual_TCP_force", "ft_raw_wrench"):  # a real sensor's noise changes every sample
            g = self.rng.gauss
            return [f + g(0.0, self.noise * (1.0 if i < 3 else 0.02)) for i, f in enumerate(self.force)]
        if name in ("actual_q", "target_q"):
            return self.q
        if name == "robot_mode":
            return self.robot_mode
        if name == "safety_mode":
            return self.safety_mode
        if name == "runtime_state":
            return self.runtime_state
        if name == "safety_status_bits":
            return 1 if self.safety_mode == 1 else (1 << 2)  # bit 0 normal, bit 2 protective stop
        if name == "robot_status_bits":
            return 0b11 if self.runtime_state == 2 else 0b01
        if name.startswith("output_int_register_"):
            return self.out_int[int(name.rsplit("_", 1)[1])]
        if name.startswith("output_double_register_"):
            return self.out_double[int(name.rsplit("_", 1)[1])]
        kind = out_type(name)
        if kind.startswith("VECTOR"):
            return [0.0] * (3 if "3" in kind else 6)
        return 0

    def check_watchdog(self) -> None:
        """The script's RTDE watchdog (action "stop"); called about every millisecond."""
        if self.watchdog_hz <= 0.0 or self.runtime_state != 2:
            return
        now = self.now()
        if now - self.last_input > 1.0 / self.watchdog_hz:
            self.log({"event": "watchdog", "t": round(now, 6), "host_t": time.monotonic(),
                      "last_input": round(self.last_input, 6), "mode": self.mode})
            self.stop_program()

    def start_program(self) -> None:
        with self.lock:
            self.runtime_state = 2
            self.out_int[0] = 1

    def stop_program(self) -> None:
        self.runtime_state = 1
        self.out_int[0] = 0
        self.mode = "idle"
        self.speed = [0.0] * 6
        self.watchdog_hz = 0.0

    def command(self, ints: dict[str, int], doubles: list[float]) -> None:
        if "input_int_register_0" in ints:
            self.last_input = self.now()
        cmd = ints.get("input_int_register_0", 0)
        if cmd == 0:
            if self.runtime_state == 2:
                self.out_int[0] = 1
            return
        rec = {"t": round(self.now(), 6), "host_t": time.monotonic(), "id": cmd, "name": CMD_NAMES.get(cmd, str(cmd)), "doubles": doubles,
               "ints": [v for k, v in sorted(ints.items()) if k != "input_int_register_0"]}
        self.log(rec)
        if cmd == 24:  # SERVOL: pose, then velocity, acceleration, time, lookahead, gain
            self.mode = "servo"
            old = self.pose
            self.pose = list(doubles[:6])
            dt = doubles[8] if len(doubles) > 8 and doubles[8] > 0 else 0.002
            self.speed = [(n - o) / dt for n, o in zip(self.pose, old, strict=True)]
            self.servo_count += 1
            a = self.args
            if a.die_after_servo and self.servo_count >= a.die_after_servo:
                self.log({"event": "last_packet", "t": self.last_sent})
                os._exit(3)
            if a.protective_stop_after_servo and self.servo_count >= a.protective_stop_after_servo:
                self.safety_mode = 3
                self.mode = "idle"
            if a.freeze_after_servo and self.servo_count >= a.freeze_after_servo and not self.frozen:
                self.frozen = True
                self.log({"event": "last_packet", "t": self.last_sent})
        elif cmd == 10:
            self.mode = "speed"
            self.speed = list(doubles[:6])
        elif cmd in (15, 16):
            self.mode = "idle"
            self.speed = [0.0] * 6
        elif cmd == 18:
            self.mode = "teach"
            self.teach_start = (self.now(), list(self.pose))
        elif cmd == 19:
            self.mode = "idle"
            self.speed = [0.0] * 6
            self.force = [0.0] * 6
        elif cmd == 35:
            self.watchdog_hz = doubles[0] if doubles else 10.0
        elif cmd == 36:  # IS_POSE_WITHIN_SAFETY_LIMITS: answer in output_int_register_1 (a sphere of --reach m)
            self.reach_checks += 1
            if self.args.stop_on_reach_check and self.reach_checks >= self.args.stop_on_reach_check:
                self.safety_mode = 3  # a protective stop ends the program before it answers
                self.stop_program()
                return
            self.out_int[1] = int(math.dist(doubles[:3], (0.0, 0.0, 0.163)) <= self.args.reach)
        elif cmd == 255:
            self.stop_program()
        if cmd not in STREAMING and cmd != 255:
            self.out_int[0] = 2  # done; the client clears with NO_CMD

    last_sent = 0.0


def recv_exact(conn: socket.socket, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        chunk = conn.recv(n - len(buf))
        if not chunk:
            raise ConnectionError("closed")
        buf += chunk
    return buf


def send_pkg(conn: socket.socket, kind: bytes, payload: bytes) -> None:
    conn.sendall(struct.pack(">HB", len(payload) + 3, kind[0]) + payload)


def rtde_client(ctl: Controller, conn: socket.socket) -> None:
    args = ctl.args
    inputs: dict[int, tuple[list[str], list[str]]] = {}
    output: tuple[int, list[str], list[str], float] | None = None
    streaming = threading.Event()
    closed = threading.Event()
    wlock = threading.Lock()

    def stream() -> None:
        assert output is not None
        rid, names, types, freq = output
        period = 1.0 / freq
        nxt = time.monotonic()
        while not closed.is_set():
            if not streaming.is_set() or ctl.frozen:
                time.sleep(0.002)
                nxt = time.monotonic()
                continue
            with ctl.lock:
                ctl.tick(period)
                payload = struct.pack(">B", rid)
                for n, t in zip(names, types, strict=True):
                    v = ctl.field(n)
                    payload += struct.pack(">" + FMT[t], *(v if isinstance(v, list) else [v]))
                stamp = ctl.now()
            try:
                with wlock:
                    send_pkg(conn, b"U", payload)
            except OSError:
                return
            Controller.last_sent = stamp
            nxt += period
            delay = nxt - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.05:
                nxt = time.monotonic()

    sender: threading.Thread | None = None
    try:
        while True:
            size, kind = struct.unpack(">HB", recv_exact(conn, 3))
            payload = recv_exact(conn, size - 3)
            if args.silent:
                continue
            k = bytes([kind])
            with wlock:
                if k == b"V":
                    send_pkg(conn, b"V", b"\x01")
                elif k == b"v":
                    send_pkg(conn, b"v", struct.pack(">IIII", *args.version_tuple))
                elif k == b"O":
                    freq = struct.unpack(">d", payload[:8])[0]
                    names = [n for n in payload[8:].decode().split(",") if n]
                    types = [out_type(n) for n in names]
                    output = (1, names, types, freq)
                    send_pkg(conn, b"O", b"\x01" + ",".join(types).encode())
                elif k == b"I":
                    names = [n for n in payload.decode().split(",") if n]
                    types = [in_type(n) for n in names]
                    rid = len(inputs) + 1
                    inputs[rid] = (names, types)
                    send_pkg(conn, b"I", bytes([rid]) + ",".join(types).encode())
                elif k == b"S":
                    send_pkg(conn, b"S", b"\x01")
                    streaming.set()
                    if sender is None and output is not None:
                        sender = threading.Thread(target=stream, daemon=True)
                        sender.start()
                elif k == b"P":
                    streaming.clear()
                    send_pkg(conn, b"P", b"\x01")
            if k == b"U":
                rid = payload[0]
                names, types = inputs.get(rid, ([], []))
                off = 1
                ints: dict[str, int] = {}
                doubles: list[float] = []
                for n, t in zip(names, types, strict=True):
                    f = ">" + FMT[t]
                    vals = struct.unpack_from(f, payload, off)
                    off += struct.calcsize(f)
                    if n.startswith("input_int_register_"):
                        ints[n] = vals[0]
                    elif n.startswith("input_double_register_"):
                        doubles.append(vals[0])
                with ctl.lock:
                    ctl.command(ints, doubles)
    except (ConnectionError, OSError):
        pass
    finally:
        closed.set()
        conn.close()


def dashboard_client(ctl: Controller, conn: socket.socket) -> None:
    f = conn.makefile("rwb", buffering=0)
    try:
        f.write(b"Connected: Universal Robots Dashboard Server\n")
        for raw in f:
            line = raw.decode(errors="replace").strip()
            with ctl.lock:
                running = ctl.runtime_state == 2
                mode, safety = ctl.robot_mode, ctl.safety_mode
            major, minor, bugfix, build = ctl.args.version_tuple
            replies = {
                "PolyscopeVersion": f"URSoftware {major}.{minor}.{bugfix}.{build} (Nov 08 2021)",
                "get serial number": "20185500000",
                "is in remote control": "true",
                "running": f"Program running: {'true' if running else 'false'}",
                "robotmode": "Robotmode: " + {7: "RUNNING", 5: "IDLE", 3: "POWER_OFF"}.get(mode, str(mode)),
                "safetystatus": "Safetystatus: " + {1: "NORMAL", 3: "PROTECTIVE_STOP"}.get(safety, str(safety)),
                "safetymode": "Safetymode: " + {1: "NORMAL", 3: "PROTECTIVE_STOP"}.get(safety, str(safety)),
                "programState": ("PLAYING" if running else "STOPPED") + " rtde_control",
            }
            if line == "stop":
                with ctl.lock:
                    ctl.runtime_state = 1
                reply = "Stopped"
            elif line == "quit":
                f.write(b"Disconnected\n")
                break
            else:
                reply = replies.get(line, f"could not understand: '{line}'")
            ctl.log({"event": "dashboard", "line": line, "host_t": time.monotonic()})
            f.write(reply.encode() + b"\n")
    except OSError:
        pass
    finally:
        conn.close()


def script_client(ctl: Controller, conn: socket.socket) -> None:
    total = 0
    try:
        conn.settimeout(0.05)
        while True:
            try:
                chunk = conn.recv(65536)
            except TimeoutError:
                chunk = None
            if chunk == b"":
                break
            if chunk:
                total += len(chunk)
                continue
            if total:  # a script arrived and the sender paused: "run" it (after --script-start-delay s)
                with ctl.lock:
                    ctl.log({"event": "script", "bytes": total, "host_t": time.monotonic()})
                threading.Timer(ctl.args.script_start_delay, ctl.start_program).start()
                total = 0
    except OSError:
        pass
    finally:
        conn.close()


def serve(host: str, port: int, handler, ctl: Controller) -> socket.socket:
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind((host, port))
    srv.listen(8)

    def loop() -> None:
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            threading.Thread(target=handler, args=(ctl, conn), daemon=True).start()

    threading.Thread(target=loop, daemon=True).start()
    return srv


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--host", default="127.0.0.2")
    p.add_argument("--log", default=None)
    p.add_argument("--version", default="5.11.1.108318")
    p.add_argument("--silent", action="store_true")
    p.add_argument("--no-dashboard", action="store_true")
    p.add_argument("--die-after-servo", type=int, default=0)
    p.add_argument("--freeze-after-servo", type=int, default=0)
    p.add_argument("--protective-stop-after-servo", type=int, default=0)
    p.add_argument("--script-start-delay", type=float, default=0.0, help="s between the script upload and PLAYING")
    p.add_argument("--teach-move", default="0.2,0.1,-0.05")
    p.add_argument("--teach-duration", type=float, default=1.5)
    p.add_argument("--robot-mode", type=int, default=7, help="7 RUNNING, 5 IDLE, 3 POWER_OFF")
    p.add_argument("--safety-mode", type=int, default=1, help="1 NORMAL, 3 PROTECTIVE_STOP")
    p.add_argument("--stop-on-reach-check", type=int, default=0, help="protective stop at the N-th reach check, unanswered")
    p.add_argument("--reach", type=float, default=1.0, help="m, poses within this of the shoulder are reachable")
    p.add_argument("--force-noise", type=float, default=0.05, help="N, std of the TCP force noise")
    p.add_argument("--lifetime", type=float, default=120.0, help="exit after this many seconds (safety net)")
    args = p.parse_args(argv)
    parts = [int(x) for x in args.version.split(".")] + [0, 0, 0, 0]
    args.version_tuple = tuple(parts[:4])
    args.teach_move = [float(x) for x in args.teach_move.split(",")]
    ctl = Controller(args)

    def watchdog() -> None:
        while True:
            time.sleep(0.001)
            with ctl.lock:
                ctl.check_watchdog()

    threading.Thread(target=watchdog, daemon=True).start()
    servers = [serve(args.host, 30004, rtde_client, ctl), serve(args.host, 30003, script_client, ctl)]
    if not args.no_dashboard:
        servers.append(serve(args.host, 29999, dashboard_client, ctl))
    sys.stdout.write("READY\n")
    sys.stdout.flush()
    time.sleep(args.lifetime)
    os._exit(0)


if __name__ == "__main__":
    main()
