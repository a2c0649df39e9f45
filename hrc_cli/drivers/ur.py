"""``UrArm``: a UR arm (CB3 / e-Series) over RTDE, a thin adapter over ``ur_rtde`` 1.6.5.

What ur_rtde gives: the receive interface (state) and the control interface (``servoL``, ``speedL``,
``teachMode``…, uploaded as a URScript program). What this driver adds (ur_rtde 1.6.5
behaviour as checked against loopback fakes, ``tests/fakes/fake_ur.py``):

- a **handshake probe** with timeouts (:mod:`hrc_cli.drivers.ur_probe`) before any ur_rtde
  constructor, which would block forever on a server that accepts but never answers;
- **fresh samples only**: :meth:`UrArm.wait_period` (and, if needed, :meth:`UrArm.state`) waits
  (at most ``stale_after_s``, not after a disconnect) for a controller timestamp newer than the
  last one returned, so the loop never records one packet twice when the host's and the
  controller's periods drift, and each cycle starts just after a packet arrived (the wait is not
  part of the loop's measured step time);
- a **staleness watchdog** in :meth:`UrArm.healthy`: the getters silently return the last values
  after a disconnect, so the driver checks ``isConnected()``, that the controller timestamp keeps
  advancing (host time since the last new timestamp ≤ ``[ur].stale_after_s``), the safety mode, the
  control script and the external F/T sensor;
- **clamps** from ``[safety]``: per-period TCP speed, acceleration and angular speed on ``servoL``
  targets and ``speedL`` twists (the control loop clamps too; this is the last line before the
  wire), and a wrench above ``max_force`` / ``max_torque`` makes :meth:`healthy` report a stop;
- on any fault, Ctrl+C or close: stop the motion (``servoStop`` / ``speedStop`` / ``endTeachMode``),
  then ``stopScript``; every such call runs with a timeout so a dead controller cannot hang us.

Conventions: orientations are quaternions ``(x, y, z, w)`` everywhere above this module; the UR
rotation vectors are converted here only (``quaternion.from_rotvec`` / ``to_rotvec``), with
hemisphere continuity between consecutive states. The state's time is the controller's clock
(``getTimestamp``). The wrench is ``getActualTCPForce()`` (base frame, at the TCP; on a CB3 it is
estimated from joint currents) unless an external sensor is given (``--ft``): then the sensor's
bias-free reading, rotated from the sensor frame to the base frame with the measured TCP
orientation and the fixed ``[ft_device].mount_rotvec``.

``servoL`` runs at the controller's rate (500 Hz e-Series, 125 Hz CB3, from the probe) with
``time = period``, ``lookahead_time`` and ``gain`` from ``[ur]``; :meth:`wait_period` is
``waitPeriod(initPeriod())`` of the control interface.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hrc_cli import signals
from hrc_cli.config import Profile, Settings, setting
from hrc_cli.drivers.base import Arm, ArmState, RobotModel, RobotParams, SafetyLimits, WrenchSensor
from hrc_cli.drivers.calls import abandon, call_with_timeout
from hrc_cli.drivers.ur_probe import DASHBOARD_PORT, SCRIPT_PORT, ProbeResult, port_open, probe
from hrc_cli.drivers.ur_start_guard import dashboard_stop_on_signal
from hrc_cli.errors import DeviceError, InputError, SafetyStop
from hrc_cli.extras import install_hint
from hrc_cli.motion import quaternion as qt

LOCAL_HOSTS = ("localhost", "127.0.0.1")
# the receive interface asks only for what the driver reads (smaller packets, no NOT_FOUND surprises)
RECEIVE_VARIABLES = [
    "timestamp", "actual_TCP_pose", "actual_TCP_speed", "actual_TCP_force", "actual_q", "actual_qd",
    "robot_mode", "safety_mode", "runtime_state",
]
ROBOT_MODES = {-1: "NO_CONTROLLER", 0: "DISCONNECTED", 1: "CONFIRM_SAFETY", 2: "BOOTING", 3: "POWER_OFF",
               4: "POWER_ON", 5: "IDLE", 6: "BACKDRIVE", 7: "RUNNING", 8: "UPDATING_FIRMWARE"}
SAFETY_MODES = {1: "NORMAL", 2: "REDUCED", 3: "PROTECTIVE_STOP", 4: "RECOVERY", 5: "SAFEGUARD_STOP",
                6: "SYSTEM_EMERGENCY_STOP", 7: "ROBOT_EMERGENCY_STOP", 8: "VIOLATION", 9: "FAULT",
                10: "VALIDATE_JOINT_ID", 11: "UNDEFINED_SAFETY_MODE", 12: "AUTOMATIC_MODE_SAFEGUARD_STOP",
                13: "SYSTEM_THREE_POSITION_ENABLING_STOP"}
RUNTIME_PLAYING = 2
#: builds an ArmState (a named tuple) in one C call, without the Python-level ``__new__`` (state())
_new_state = tuple.__new__
# the per-period path's functions as module globals (one lookup each, bench_devices.py)
_sqrt, _tan, _sin, _cos, _atan2, _INF = math.sqrt, math.tan, math.sin, math.cos, math.atan2, math.inf
_monotonic = time.monotonic
#: a free-threaded Python: servo_pose's lock-free hand-shake with _take needs the GIL, so it is not used
_NO_GIL = not getattr(sys, "_is_gil_enabled", lambda: True)()
UR_JOINT_NAMES = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
                  "wrist_3_joint")


def import_ur_rtde() -> tuple[Any, Any]:
    """(rtde_receive, rtde_control), imported lazily; DeviceError with the install hint if missing."""
    try:
        return importlib.import_module("rtde_receive"), importlib.import_module("rtde_control")
    except ImportError:
        raise DeviceError("--driver ur needs the ur_rtde package, which is not installed", hint=install_hint("ur")) from None


@dataclass(frozen=True)
class UrConfig(Settings, table="ur"):
    """``[ur]`` (SI units), the shared ``[safety]`` limits the driver enforces and the ``[robot]`` rate."""

    host: str | None = setting("", kind="str", help='controller IP, e.g. "192.168.1.10" (--host wins; "" = none)')
    rate_hz: float = setting(0.0, unit="Hz", min=0.0, max=1000.0,
                             help="0 = from the controller version (500 e-Series, 125 CB3); set only to run slower")
    lookahead_time: float = setting(0.1, unit="s", min=0.03, max=0.2, help="servoL lookahead: larger is smoother, lags more")
    gain: float = setting(300.0, min=100.0, max=2000.0, help="servoL proportional gain")
    connect_timeout_s: float = setting(1.0, unit="s", min=0.05, max=10.0, help="TCP connect of the pre-flight probe")
    probe_timeout_s: float = setting(1.5, unit="s", min=0.05, max=10.0, help="the RTDE handshake must answer within this")
    stale_after_s: float | None = setting(None, kind="float", unit="s", min=1e-4, max=10.0,
                                          help="host time without a new controller timestamp -> stop (unset: [safety] watchdog_s)")
    call_timeout_s: float = setting(1.0, unit="s", min=0.05, max=30.0,
                                    help="a stop / stopScript / disconnect call that takes longer is abandoned")
    watchdog_hz: float = setting(20.0, unit="Hz", min=1.0, max=500.0,
                                 help="the control script's RTDE watchdog (setWatchdog): no input for 1/f s stops the robot")
    realtime_priority: int = setting(80, min=0, max=99,
                                     help="SCHED_FIFO priority asked for the control thread (0 = do not ask)")
    stop_decel: float = setting(10.0, unit="m/s^2", min=0.1, max=40.0, help="deceleration of servoStop / speedStop")
    zero_ft_on_start: bool = setting(True, help="zero the external F/T sensor (or the UR's built-in one) at start")
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    profile_rate_hz: float = 500.0   # Hz, [robot] control_rate_hz: the period until the controller is probed

    def __post_init__(self) -> None:
        if self.stale_after_s is None:
            object.__setattr__(self, "stale_after_s", self.safety.watchdog_s)

    @classmethod
    def from_profile(cls, profile: Profile, host: str | None = None) -> UrConfig:
        """``[ur]`` with ``[safety]`` and ``[robot]``; ``host`` (``--host``) wins over ``[ur].host``."""
        cfg = cls.from_section(profile.section("ur"))
        return replace(cfg, host=host or cfg.host or None, safety=SafetyLimits.from_profile(profile),
                       stale_after_s=cfg.stale_after_s if profile.section("ur").has("stale_after_s") else None,
                       profile_rate_hz=RobotParams.from_profile(profile).control_rate_hz)


class UrArm(Arm):
    """A UR arm behind :class:`~hrc_cli.drivers.base.Arm`; build with :meth:`from_profile`, then ``start()``.

    ``control=False`` connects the receive interface only (``hrc devices check``: no program is
    uploaded, the robot cannot move).
    """

    name = "ur"

    def __init__(self, config: UrConfig, *, ft: WrenchSensor | None = None, ft_mount_rotvec: np.ndarray | None = None,
                 control: bool = True) -> None:
        if not config.host:
            raise InputError("--driver ur needs the controller address", hint="give --host 192.168.1.10 or [ur].host in the profile")
        self.config = config
        self.host = config.host
        self.ft = ft
        self.control = control
        self._mount = qt.from_rotvec(np.zeros(3) if ft_mount_rotvec is None else np.asarray(ft_mount_rotvec, float))
        self._rtde_r: Any = None
        self._rtde_c: Any = None
        self._probe: ProbeResult | None = None
        self._set_period(1.0 / (config.rate_hz or config.profile_rate_hz))
        self._mode = "idle"  # idle | servo | speed | teach
        self._cycle: Any = None
        self._last_ts = -math.inf
        self._fresh_host = -math.inf
        self._prev_q: tuple[float, float, float, float] | None = None
        self._cmd: tuple[Any, ...] | None = None  # last servoL target: x, y, z, vx, vy, vz, qx, qy, qz, qw, rk (rotvec = rk q)
        self._lock = threading.Lock()  # one caller of the control interface at a time (the loop or the keeper)
        self._held = _NO_GIL           # a caller other than servo_pose's servoL holds _lock (_take); always
                                       # on a free-threaded Python: servo_pose then takes the lock
        self._busy = False             # servo_pose's servoL is in flight without _lock (_take waits for it)
        self._sends = 0                # RTDE input packages sent (each one updates the script's watchdog)
        self._sends_seen = 0           # ... as counted at the last wait_period
        self._keeper: threading.Thread | None = None
        self._keeper_stop = threading.Event()
        self._sched: tuple[int, int] | None = None  # the control thread's policy and priority before start
        self._last_state: ArmState | None = None
        self._closed = False
        self.clamped = 0
        self.faults: list[str] = []

    @classmethod
    def from_profile(cls, profile: Profile, host: str | None = None, ft: str | WrenchSensor | None = None,
                     control: bool = True) -> UrArm:
        """Build from ``[ur]``, ``[safety]`` and ``[ft_device]``; fails at once if ur_rtde is missing.

        ``ft``: a spec ``KIND:PORT`` (or a started/unstarted sensor); None uses ``[ft_device].spec`` if
        set, else the robot's own TCP force.
        """
        import_ur_rtde()
        from hrc_cli.drivers.ft import FtDeviceParams, open_sensor

        config = UrConfig.from_profile(profile, host)
        fd = FtDeviceParams.from_profile(profile)
        spec = ft if ft is not None else (fd.spec or None)
        sensor = open_sensor(spec, profile) if isinstance(spec, str) else spec
        return cls(config, ft=sensor, ft_mount_rotvec=np.array(fd.mount_rotvec), control=control)

    # -- life cycle ----------------------------------------------------------------------------------
    @property
    def period(self) -> float:
        """Control period (s): the controller's (after :meth:`start`) unless ``[ur].rate_hz`` is set."""
        return self._period

    @property
    def probe_result(self) -> ProbeResult | None:
        return self._probe

    def start(self) -> None:
        """Probe, connect, upload the control script, enable its watchdog, zero the F/T sensor.

        Whatever fails or is interrupted (Ctrl+C, SIGTERM) on the way closes what has started: a
        signal that arrives while a ur_rtde constructor runs is held back until the interface is
        stored (:func:`hrc_cli.signals.deferred`), then raised, and ``close`` stops the script."""
        if self._rtde_r is not None:
            return
        try:
            self._start()
        except BaseException:
            self._closed = False
            self.close()
            raise

    def _set_period(self, period: float) -> None:
        """The control period and what :meth:`servo_pose` derives from it, ``[safety]`` and ``[ur]``
        once: dt and 1/dt, max speed and its square, max velocity change per period and its square, the
        max rotation per period and the cosine of its half, the servoL lookahead and gain."""
        lim, cfg = self.config.safety, self.config
        max_ang = lim.max_tcp_ang_speed * period
        cos_half = math.cos(0.5 * max_ang) if max_ang < math.pi else -1.0  # a half turn or more: never clamps
        dv = lim.max_tcp_accel * period
        self._period = period
        self._limits = (period, 1.0 / period, lim.max_tcp_speed, lim.max_tcp_speed ** 2, dv, dv * dv, max_ang, cos_half,
                        cfg.lookahead_time, cfg.gain)

    def _start(self) -> None:
        rtde_receive, rtde_control = import_ur_rtde()
        cfg, host = self.config, self.host
        self._probe = pr = probe(host, connect_timeout=cfg.connect_timeout_s, reply_timeout=cfg.probe_timeout_s,
                                 dashboard=self.control)
        rate = cfg.rate_hz or pr.rate_hz
        self._set_period(1.0 / rate)
        if self.control:
            if pr.dashboard_error:
                raise DeviceError(pr.dashboard_error, hint="the control interface needs the dashboard server (port 29999)")
            if host not in LOCAL_HOSTS and pr.remote_control is False:
                raise DeviceError(f"UR controller {host} is not in remote control",
                                  hint="switch to Remote Control on the teach pendant (top right), then retry")
            if not port_open(host, SCRIPT_PORT, cfg.connect_timeout_s):
                raise DeviceError(f"UR controller {host}: script port {SCRIPT_PORT} is closed", hint="check the controller's network settings")
        try:
            with signals.deferred():
                self._rtde_r = rtde_receive.RTDEReceiveInterface(host, rate, RECEIVE_VARIABLES)
        except RuntimeError as exc:
            raise DeviceError(f"UR controller {host}: RTDE receive interface: {exc}", hint="check --host and the network") from None
        self._first_state_wait()
        if self.control:
            mode = int(self._rtde_r.getRobotMode())
            safety = int(self._rtde_r.getSafetyMode())
            if mode != 7 or safety not in (1, 2):
                raise DeviceError(
                    f"UR robot {host} is not ready: robot mode {ROBOT_MODES.get(mode, mode)}, safety {SAFETY_MODES.get(safety, safety)}",
                    hint="power on, release the brakes and clear any stop on the teach pendant",
                )
            try:
                # the constructor uploads and starts the script, holding the GIL: a watcher process sends the
                # dashboard's stop on a signal meanwhile, and the interface is kept to be closed after
                with signals.deferred(), dashboard_stop_on_signal(host, DASHBOARD_PORT, cfg.connect_timeout_s):
                    self._rtde_c = rtde_control.RTDEControlInterface(host, rate)
            except RuntimeError as exc:
                raise DeviceError(f"UR controller {host}: RTDE control interface: {exc}",
                                  hint="enable remote control on the pendant; stop other programs using RTDE") from None
            self._start_watchdog()
        if self.ft is not None:
            self.ft.start()
            if cfg.zero_ft_on_start:
                self.ft.zero()
        elif self._rtde_c is not None and cfg.zero_ft_on_start:
            with self._exclusive():
                self._rtde_c.zeroFtSensor()
        self._cycle = self._rtde_c.initPeriod() if self._rtde_c is not None else None
        if self._rtde_c is not None:
            self._sched = request_realtime(cfg.realtime_priority)
        self._closed = False

    def _start_watchdog(self) -> None:
        """``setWatchdog(watchdog_hz)``: the control script stops itself (and the motion) when no RTDE
        input package arrives for ``1/watchdog_hz`` s (ur_rtde's ``rtde_set_watchdog`` on
        ``input_int_register_0``, URScript manual); every command is such a package, and
        :meth:`wait_period` kicks it in a period without one. Between runs, while the arm is idle or
        holds its last servo target, a keeper thread kicks it (a SIGKILLed or frozen process kicks no more)."""
        c, f = self._rtde_c, self.config.watchdog_hz
        with self._exclusive():
            ok = c.setWatchdog(f)
        if not ok:
            raise DeviceError(f"UR controller {self.host}: setWatchdog({f:g}) was refused")
        self._keeper_stop.clear()
        self._keeper = threading.Thread(target=self._keep, name="ur-watchdog-keeper", daemon=True)
        self._keeper.start()

    def _keep(self) -> None:
        """Kick when nothing was sent for a quarter of the watchdog period while the arm is idle or holds
        its last servo target (not in teach or speed mode: there only the control thread kicks)."""
        seen = -1
        while not self._keeper_stop.wait(0.25 / self.config.watchdog_hz):
            c = self._rtde_c
            if c is None:
                return
            if self._sends == seen and self._mode in ("idle", "servo"):
                with self._exclusive():
                    if self._rtde_c is None:
                        return
                    if self._sends == seen:  # not if servo_pose sent meanwhile (_take waited for it)
                        with contextlib.suppress(Exception):
                            c.kickWatchdog()
                        self._sends += 1
            seen = self._sends

    def _take(self, timeout: float = -1.0) -> bool:
        """Take the control interface for any call but servo_pose's ``servoL``: the command lock, then
        wait while that ``servoL`` is in flight. servo_pose takes no lock per period (``_busy``, then
        ``_held`` is read; here ``_held`` is set, then ``_busy`` is read: under the GIL one of the two
        sees the other, and servo_pose falls back to the lock). ``timeout`` (s, -1 = none) bounds each
        wait; returns whether the lock was got (:meth:`_exclusive` releases it)."""
        got = self._lock.acquire(timeout=timeout)
        if got:
            self._held = True
        if self._busy:
            deadline = time.monotonic() + timeout if timeout >= 0 else math.inf
            while self._busy and time.monotonic() < deadline:
                time.sleep(0.0001)
        return got

    @contextlib.contextmanager
    def _exclusive(self, timeout: float = -1.0) -> Iterator[None]:
        """The control interface for one call but servo_pose's ``servoL`` (:meth:`_take`), given back after."""
        got = self._take(timeout)
        try:
            yield
        finally:
            if got:
                self._held = _NO_GIL
                self._lock.release()

    def _first_state_wait(self) -> None:
        deadline = time.monotonic() + max(0.5, 20 * self._period)
        while time.monotonic() < deadline:
            if self._rtde_r.getTimestamp() > 0:
                return
            time.sleep(0.001)
        self._disconnect_receive()
        raise DeviceError(f"UR controller {self.host}: no RTDE state within {max(0.5, 20 * self._period):g} s")

    def _disconnect_receive(self) -> None:
        if self._rtde_r is not None:
            call_with_timeout(self._rtde_r.disconnect, timeout=self.config.call_timeout_s)
            self._rtde_r = None

    def _need_control(self) -> Any:
        if self._rtde_c is None:
            raise DeviceError("UR arm was opened without the control interface (receive only)")
        return self._rtde_c

    # -- state ---------------------------------------------------------------------------------------
    def state(self) -> ArmState:
        """The newest controller sample (waits for one newer than the last returned, see the module doc).

        Written for few bytecodes and one array: Python floats for the rotation, one ``np.array`` of
        all 19 values whose slices are the state's vectors, the named tuple built in one C call
        (bench_devices.py: after each period's wait the interpreter runs from cold caches, where
        every numpy call on a 3-vector, and every Python-level call, costs µs)."""
        r = self._rtde_r
        if r is None:
            raise DeviceError("UR arm not started")
        ts = r.getTimestamp()
        if ts > self._last_ts:
            self._last_ts, self._fresh_host = ts, _monotonic()
        else:
            ts = self._wait_fresh(r)
            if ts > self._last_ts:
                self._last_ts, self._fresh_host = ts, _monotonic()
        x, y, z, rx, ry, rz = r.getActualTCPPose()
        speed = r.getActualTCPSpeed()
        # quaternion.from_rotvec in floats, sin and cos of n/2 from one tan(n/4): t = tan(n/4) gives
        # sin(n/2) = 2t / (1 + t^2), cos(n/2) = (1 - t^2) / (1 + t^2), finite for every finite n
        n = _sqrt(rx * rx + ry * ry + rz * rz)
        if n > 2e-12:
            t = _tan(0.25 * n)
            tt = t * t
            u = 1.0 / (1.0 + tt)
            k = 2.0 * t * u / n
            qx, qy, qz, qw = rx * k, ry * k, rz * k, (1.0 - tt) * u
        else:
            qx, qy, qz, qw = 0.5 * rx, 0.5 * ry, 0.5 * rz, 1.0
        p = self._prev_q
        if p is not None:
            px, py, pz, pw = p
            if qx * px + qy * py + qz * pz + qw * pw < 0.0:  # same hemisphere as before
                qx, qy, qz, qw = -qx, -qy, -qz, -qw
        self._prev_q = (qx, qy, qz, qw)
        if self.ft is None:
            a = np.array([x, y, z, qx, qy, qz, qw, *speed, *r.getActualTCPForce()])
            wrench = a[13:19]
        else:
            a = np.array([x, y, z, qx, qy, qz, qw, *speed])
            sample = self.ft.latest()
            w_sensor = sample.wrench if sample is not None else np.full(6, np.nan)
            rot = qt.mul(a[3:7], self._mount)
            wrench = np.concatenate([qt.rotate(rot, w_sensor[:3]), qt.rotate(rot, w_sensor[3:])])
        st = self._last_state = _new_state(ArmState, (ts, a[0:3], a[3:7], a[7:10], a[10:13], wrench))
        return st

    def _wait_fresh(self, r: Any) -> float:
        """Wait for a controller timestamp newer than the last one returned (ur_rtde keeps only the latest
        packet), at most ``stale_after_s`` and never after a disconnect; then return what is there (a
        repeat is judged stale by :meth:`healthy`, never passed off as new)."""
        deadline = time.monotonic() + self.config.stale_after_s
        ts = float(r.getTimestamp())
        while ts <= self._last_ts and time.monotonic() < deadline and r.isConnected():
            time.sleep(0.0002)
            ts = float(r.getTimestamp())
        return ts

    def _refused(self, command: str, hint: str | None = None) -> DeviceError:
        """A command the controller refused, with the reason the controller gives: the state that says
        why (a stopped script, a protective stop) comes on the receive interface, up to one packet
        after the refusal, so wait for one packet newer than the current one (at most
        ``stale_after_s``) before asking :meth:`healthy`."""
        r = self._rtde_r
        if r is not None:
            ts, deadline = r.getTimestamp(), time.monotonic() + self.config.stale_after_s
            while r.getTimestamp() <= ts and time.monotonic() < deadline and r.isConnected():
                time.sleep(0.0002)
        why = self.healthy()
        return DeviceError(why or f"UR controller {self.host}: {command} was refused", hint=None if why else hint)

    def robot_status(self) -> dict[str, Any]:
        """Robot mode, safety mode and runtime state (numbers and names)."""
        r = self._rtde_r
        mode, safety, runtime = int(r.getRobotMode()), int(r.getSafetyMode()), int(r.getRuntimeState())
        return {"robot_mode": mode, "robot_mode_name": ROBOT_MODES.get(mode, str(mode)), "safety_mode": safety,
                "safety_mode_name": SAFETY_MODES.get(safety, str(safety)), "runtime_state": runtime}

    def robot_model(self) -> RobotModel:
        """Joint names as ur_description names them; no URDF (the robot's own description applies)."""
        return RobotModel(joint_names=UR_JOINT_NAMES)

    def joints(self) -> tuple[list[float], list[float]] | None:
        """``actual_q`` (rad) and ``actual_qd`` (rad/s) of the receive interface."""
        r = self._rtde_r
        return None if r is None else (list(r.getActualQ()), list(r.getActualQd()))

    def healthy(self, now: float | None = None) -> str | None:
        """None when the RTDE link, the state stream, the safety system and the F/T sensor are fine.

        ``now`` is ignored: staleness is measured on the host's monotonic clock since the last new
        controller timestamp seen by :meth:`state`.
        """
        r = self._rtde_r
        if r is None:
            return "UR arm not started"
        if not r.isConnected():
            return f"UR controller {self.host}: RTDE connection lost"
        age = time.monotonic() - self._fresh_host
        if age > self.config.stale_after_s:
            return f"UR controller {self.host}: stale state, no new sample for {age * 1e3:.0f} ms"
        safety = int(r.getSafetyMode())
        if safety not in (1, 2):
            return f"UR robot {self.host}: safety mode {SAFETY_MODES.get(safety, safety)}"
        if self._rtde_c is not None and int(r.getRuntimeState()) != RUNTIME_PLAYING:
            return f"UR controller {self.host}: the control script stopped (runtime state {int(r.getRuntimeState())})"
        if self.ft is not None:
            reason = getattr(self.ft, "healthy", lambda: None)()
            if reason:
                return reason
        # max_force / max_torque: the loop's watchdog checks them on the wrench with the payload's gravity
        # and the sensor bias removed (control/safety.py), the force the person feels, for every driver
        return None

    def reachable(self, pos: np.ndarray, quat: np.ndarray) -> bool | None:
        """The controller's own answer: ur_rtde ``isPoseWithinSafetyLimits`` (URScript
        ``is_within_safety_limits``: the pose is reachable and inside the configured safety limits)."""
        c = self._rtde_c
        if c is None:
            return None
        pose = [*np.asarray(pos, dtype=float).tolist(), *qt.to_rotvec(np.asarray(quat, dtype=float)).tolist()]

        def ask() -> tuple[bool, bool]:  # under the command lock: the keeper's kick would break the hand-shake
            with self._exclusive():
                self._sends += 1  # the request is an RTDE input package: it feeds the script's watchdog
                ok = bool(c.isPoseWithinSafetyLimits(pose))
                return ok, ok or bool(c.isProgramRunning())  # ur_rtde answers False when the script stopped

        # ur_rtde can wait for the script's answer without a timeout: bound it, or a dead script hangs the run
        done, result = call_with_timeout(ask, timeout=self.config.call_timeout_s)
        if not done or isinstance(result, Exception) or not result[1]:
            why = (f"no answer within {self.config.call_timeout_s:g} s" if not done else
                   str(result) if isinstance(result, Exception) else "the control script stopped")
            raise DeviceError(f"UR controller {self.host}: reach check failed ({why}); nothing was moved",
                              hint="the script's watchdog or a protective stop ends it; see the teach pendant log")
        return result[0]

    # -- commands --------------------------------------------------------------------------------------
    def teach_mode(self, enabled: bool) -> None:
        c = self._need_control()
        if enabled:
            with self._exclusive():
                ok = c.teachMode()
                self._sends += 1
            if not ok:
                raise self._refused("teachMode", hint="clear protective stops on the pendant")
            self._mode = "teach"
        elif self._mode == "teach":
            with self._exclusive():
                c.endTeachMode()
                self._sends += 1
            self._mode = "idle"

    def servo_pose(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """The ``[safety]`` clamps on the target (per period: TCP speed, acceleration, angular speed;
        a non-finite target or a zero quaternion is refused, nothing is sent), then
        ``servoL(pose, 0, 0, period, lookahead, gain)`` with the clamped pose.

        One method on Python floats, the limits derived once (``_set_period``) and compared on squares
        and on the rotation's cosine, so that a sqrt/sin runs only where a clamp acts and an atan2 only
        where the orientation changes, the refusals inside branches a good target skips, and no lock
        per period (two flags, see :meth:`_take`): each Python call and C call costs µs from the cold
        caches after a period's wait (bench_devices.py)."""
        c = self._rtde_c
        if c is None:
            raise DeviceError("UR arm was opened without the control interface (receive only)")
        dt, inv_dt, vmax, vmax2, dvmax, dvmax2, max_ang, cos_half, lookahead, gain = self._limits
        try:
            x, y, z = pos.tolist()
            qx, qy, qz, qw = quat.tolist()
        except AttributeError:  # not an ndarray (a list, a tuple)
            (x, y, z), (qx, qy, qz, qw) = (float(v) for v in pos), (float(v) for v in quat)
        # the refusals sit in the branches a good target skips (NaN fails every comparison): a quaternion
        # not of unit norm to 5e-15 is normalised unless zero or not finite; a position not finite gives a
        # speed not finite (from the last target sent, finite), checked where the speed clamp acts
        n2 = qx * qx + qy * qy + qz * qz + qw * qw
        if not 0.99999999999999 < n2 < 1.00000000000001:
            if not 1e-24 < n2 < _INF:
                raise self._target_refused()
            n = 1.0 / _sqrt(n2)
            qx, qy, qz, qw = qx * n, qy * n, qz * n, qw * n
        mode = self._mode
        if mode == "servo":
            cx, cy, cz, cvx, cvy, cvz, px, py, pz, pw, rk = self._cmd
        else:  # from where the arm is, at rest; the position is checked before anything changes
            if not -_INF < x + y + z < _INF:
                raise self._target_refused()
            if mode == "teach":
                self.teach_mode(False)
            st = self._last_state if self._last_state is not None else self.state()
            (cx, cy, cz), (px, py, pz, pw), cvx, cvy, cvz, rk = st.pos.tolist(), st.quat.tolist(), 0.0, 0.0, 0.0, None
        vx, vy, vz = (x - cx) * inv_dt, (y - cy) * inv_dt, (z - cz) * inv_dt
        clamped = False
        sp2 = vx * vx + vy * vy + vz * vz
        if not sp2 <= vmax2:  # |v| > max_tcp_speed, or not finite
            if not sp2 < _INF:
                raise self._target_refused()
            k = vmax / _sqrt(sp2)
            vx, vy, vz = vx * k, vy * k, vz * k
            clamped = True
        dx, dy, dz = vx - cvx, vy - cvy, vz - cvz
        dv2 = dx * dx + dy * dy + dz * dz
        if dv2 > dvmax2:  # |dv| / dt > max_tcp_accel
            k = dvmax / _sqrt(dv2)
            vx, vy, vz = cvx + dx * k, cvy + dy * k, cvz + dz * k
            clamped = True
        if clamped:  # the position the clamped velocity reaches (else the target as given)
            x, y, z = cx + vx * dt, cy + vy * dt, cz + vz * dt
        # an orientation held (the same floats as the last one sent): no rotation, and the rotation vector
        # is rk q with last period's rk; else the rotation clamp, then rk anew
        if qx != px or qy != py or qz != pz or qw != pw or rk is None:
            # the rotation d = q * conj(p) from the last commanded orientation p: |dw| = cos(angle / 2) (unit
            # quaternions), so the angle exceeds max_ang where |dw| < cos(max_ang / 2) (qt.rotvec_between)
            dw = qw * pw + qx * px + qy * py + qz * pz
            if -cos_half < dw < cos_half:  # rotate from p by max_ang about the same axis, the shortest way
                ex = -qw * px + qx * pw - qy * pz + qz * py
                ey = -qw * py + qx * pz + qy * pw - qz * px
                ez = -qw * pz - qx * py + qy * px + qz * pw
                h = 0.5 * max_ang
                s_ = _sin(h) / _sqrt(ex * ex + ey * ey + ez * ez)
                if dw < 0.0:
                    s_ = -s_
                ex, ey, ez, dw = ex * s_, ey * s_, ez * s_, _cos(h)
                qx = dw * px + ex * pw + ey * pz - ez * py
                qy = dw * py - ex * pz + ey * pw + ez * px
                qz = dw * pz + ex * py - ey * px + ez * pw
                qw = dw * pw - ex * px - ey * py - ez * pz
                clamped = True
            # quaternion.to_rotvec in floats: rotvec = rk q, rk = 2 atan2(|v|, |w|) / |v| with w's sign
            nv = _sqrt(qx * qx + qy * qy + qz * qz)
            if nv > 1e-12:
                rk = 2.0 * _atan2(nv, qw) / nv if qw >= 0.0 else -2.0 * _atan2(nv, -qw) / nv
            else:
                rk = 2.0 if qw >= 0.0 else -2.0
        if clamped:
            self.clamped += 1
        self._cmd = (x, y, z, vx, vy, vz, qx, qy, qz, qw, rk)
        if mode != "servo":
            self._mode = "servo"
        pose = [x, y, z, qx * rk, qy * rk, qz * rk]
        try:  # no lock per period: the keeper and the stop path wait while _busy (_take)
            self._busy = True
            if self._held:  # one of them is on the interface: wait for it under the lock
                self._busy = False
                with self._lock:
                    ok = c.servoL(pose, 0.0, 0.0, dt, lookahead, gain)
                    self._sends += 1
            else:
                ok = c.servoL(pose, 0.0, 0.0, dt, lookahead, gain)
                self._sends += 1
        finally:
            self._busy = False
        if not ok:
            raise self._refused("servoL", hint="check the pendant for a protective stop")

    def _target_refused(self) -> SafetyStop:
        """servo_pose's refusal of a target not finite or a zero quaternion."""
        return SafetyStop(f"UR controller {self.host}: servoL target refused (not finite, or a zero quaternion)")

    def speed(self, lin_vel: np.ndarray, ang_vel: np.ndarray) -> None:
        c = self._need_control()
        if self._mode == "teach":
            self.teach_mode(False)
        cfg = self.config
        lin, ang = np.asarray(lin_vel, dtype=float), np.asarray(ang_vel, dtype=float)
        n, m = float(np.linalg.norm(lin)), float(np.linalg.norm(ang))
        if not (math.isfinite(n) and math.isfinite(m)):
            raise DeviceError(f"UR controller {self.host}: speedL refused a non-finite twist")
        if n > cfg.safety.max_tcp_speed:
            lin, self.clamped = lin * (cfg.safety.max_tcp_speed / n), self.clamped + 1
        if m > cfg.safety.max_tcp_ang_speed:
            ang, self.clamped = ang * (cfg.safety.max_tcp_ang_speed / m), self.clamped + 1
        self._mode = "speed"
        self._cmd = None
        with self._exclusive():
            ok = c.speedL([*lin.tolist(), *ang.tolist()], cfg.safety.max_tcp_accel, 0.0)
            self._sends += 1
        if not ok:
            raise self._refused("speedL")

    def wait_period(self) -> None:
        """Kick the watchdog if nothing was sent this period (teach mode), then ``waitPeriod``."""
        c = self._rtde_c
        if c is None:
            time.sleep(self._period)
            return
        if self._sends == self._sends_seen:
            with self._exclusive():
                c.kickWatchdog()
                self._sends += 1
        self._sends_seen = self._sends
        c.waitPeriod(self._cycle)
        r = self._rtde_r
        if r is not None and r.getTimestamp() <= self._last_ts:
            self._wait_fresh(r)  # phase-lock the cycle to the controller's packets (see state())
        self._cycle = c.initPeriod()

    def _call(self, what: str, fn: Callable[..., Any], *args: Any) -> None:
        """A stop-path call with a timeout. It waits briefly for the command lock, then goes ahead
        without it: a call abandoned on a dead controller (still holding the lock) must not keep
        ``stopScript`` from being sent."""
        def locked(*a: Any) -> Any:
            with self._exclusive(timeout=0.05):
                return fn(*a)

        done, result = call_with_timeout(locked, *args, timeout=self.config.call_timeout_s)
        if not done:
            self.faults.append(f"{what}: no answer within {self.config.call_timeout_s:g} s")
        elif isinstance(result, Exception):
            self.faults.append(f"{what}: {result}")

    def stop(self) -> None:
        """Stop the motion now: servoStop / speedStop / endTeachMode (each with a timeout). Repeatable."""
        c = self._rtde_c
        if c is None or self._mode == "idle":
            self._mode = "idle"
            return
        mode, self._mode = self._mode, "idle"
        self._cmd = None
        if not c.isConnected():
            self.faults.append("stop: controller connection lost, the robot's own watchdog must stop it")
            return
        if mode == "servo":
            self._call("servoStop", c.servoStop, self.config.stop_decel)
        elif mode == "speed":
            self._call("speedStop", c.speedStop, self.config.stop_decel)
        elif mode == "teach":
            self._call("endTeachMode", c.endTeachMode)

    def close(self) -> None:
        """Stop the motion, ``stopScript``, disconnect both interfaces and close the F/T sensor.

        An ending signal that arrives meanwhile waits until all of it is done (``signals.deferred``)."""
        if self._closed:
            return
        self._closed = True
        with signals.deferred():
            self._close()

    def _close(self) -> None:
        self._keeper_stop.set()
        if self._keeper is not None and self._keeper is not threading.current_thread():
            self._keeper.join(self.config.call_timeout_s)  # a kick in flight would break the stop's hand-shake
        faults = len(self.faults)
        try:
            self.stop()
        finally:
            c = self._rtde_c
            if c is not None and c.isConnected():
                self._stop_script(c)
            self._rtde_c = None
            restore_scheduling(self._sched)
            self._sched = None
            # both disconnects sleep 0.5 s inside ur_rtde: run them side by side
            r, self._rtde_r = self._rtde_r, None
            threads = [threading.Thread(target=_quiet, args=(x.disconnect, self.faults), daemon=True)
                       for x in (c, r) if x is not None]
            for th in threads:
                th.start()
            for th in threads:
                th.join(self.config.call_timeout_s)
                if th.is_alive():
                    abandon(th)
            if len(self.faults) > faults or any(th.is_alive() for th in threads):
                _keep_forever(c, r)
            if self.ft is not None:
                self.ft.close()

    def _stop_script(self, c: Any, tries: int = 3) -> None:
        """``stopScript``, then check that the program left PLAYING (the receive interface's runtime
        state); sent again up to ``tries`` times: a call abandoned on a slow controller can still be
        inside ur_rtde's register hand-shake and swallow the first one."""
        r = self._rtde_r
        for _ in range(tries):
            self._call("stopScript", c.stopScript)
            if r is None:
                return
            try:
                t_sent = float(r.getTimestamp())
            except Exception:
                return
            fresh = False
            deadline = time.monotonic() + self.config.call_timeout_s
            while time.monotonic() < deadline:
                with contextlib.suppress(Exception):
                    fresh = fresh or float(r.getTimestamp()) > t_sent
                    if fresh and int(r.getRuntimeState()) != RUNTIME_PLAYING:
                        return
                time.sleep(0.01)
            if not fresh:  # no new state (a frozen controller): nothing to check against, not resent
                return
        self.faults.append(f"stopScript: the program still runs after {tries} tries; the robot's own watchdog must stop it")

    def __exit__(self, *exc: object) -> None:
        self.close()


def request_realtime(priority: int) -> tuple[int, int] | None:
    """Ask for SCHED_FIFO at ``priority`` for the calling (control) thread, as UR's client library
    does; returns the policy and priority to restore, or None. Where the system does not allow it
    (no CAP_SYS_NICE / rtprio limit, not Linux), one warning line on stderr per process."""
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        return None
    try:
        old = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return old
    except (OSError, AttributeError) as exc:
        global _RT_WARNED
        if not _RT_WARNED:
            _RT_WARNED = True
            sys.stderr.write(
                f"warning: no real-time scheduling for the UR control thread (SCHED_FIFO {priority}: "
                f"{getattr(exc, 'strerror', None) or exc}); periods may jitter under load "
                "(allow it with `ulimit -r 99`, an rtprio entry in /etc/security/limits.conf, or CAP_SYS_NICE)\n")
        return None


_RT_WARNED = False


def restore_scheduling(old: tuple[int, int] | None) -> None:
    """Undo :func:`request_realtime` (the thread goes back to its earlier policy)."""
    if old is not None:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, old[0], os.sched_param(old[1]))


def _keep_forever(*interfaces: Any) -> None:
    """Never destroy these ur_rtde interfaces (a deliberate, small leak). After a call was abandoned
    on a dead or frozen controller, the C++ destructor joins ur_rtde's background thread, which is
    still reconnecting: it blocked for 15-20 s, then ``std::terminate`` aborted the process
    ("terminate called without an active exception", exit -6) after the run had stopped."""
    import ctypes

    for x in interfaces:
        if x is not None:
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(x))


def _quiet(fn: Callable[[], Any], faults: list[str]) -> None:
    """Call ``fn`` and note (not raise) its error: closing must not fail on a dead controller."""
    try:
        fn()
    except Exception as exc:
        faults.append(f"{getattr(fn, '__name__', 'call')}: {exc}")


