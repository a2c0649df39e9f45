"""The driver interface every arm and wrench sensor implements (sim, UR over RTDE, serial F/T).

Nothing above this layer knows which driver runs. Conventions: SI units, quaternions
``(x, y, z, w)``, poses and wrenches in the robot base frame, time in float seconds on the
driver's own clock.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from hrc_cli.config import Section, Settings, setting


@dataclass(frozen=True)
class RobotParams(Settings, table="robot"):
    """``[robot]``: which arm and its control rate (the UR's own rate replaces it once probed)."""

    driver: str = setting("sim", choices=("sim", "ur"), help="default driver (--driver wins)")
    model: str = setting("ur5e", help="arm model name, recorded in the metadata")
    # 10 kHz, not the UR's 1 kHz: the simulation runs at any rate dividing into its physics steps, and
    # the rate sent to a UR controller is [ur] rate_hz (<= 1000) or the controller's own from the probe
    control_rate_hz: float = setting(500.0, unit="Hz", min=1.0, max=10000.0,
                                     help="control loop rate (UR e-Series 500 Hz, CB3 125 Hz)")


#: default ``[safety]`` workspace box (m, base frame): a UR5e's reach (0.85 m) plus its tools, with margin
WORKSPACE_MIN = (-1.2, -1.2, -0.3)
WORKSPACE_MAX = (1.2, 1.2, 1.5)


@dataclass(frozen=True)
class SafetyLimits(Settings, table="safety"):
    """``[safety]`` (SI units): command clamps and the thresholds that stop the loop (and the UR driver).

    Declared here, with the driver interface, because the UR driver enforces them in its own thread as
    the control loop does (:mod:`hrc_cli.control.safety`, which re-exports it): drivers sit below control."""

    max_tcp_speed: float = setting(0.5, unit="m/s", min=1e-4, max=5.0, help="commanded TCP speed is clamped to this")
    max_tcp_accel: float = setting(2.0, unit="m/s^2", min=1e-3, max=100.0, help="commanded TCP acceleration clamp")
    max_tcp_ang_speed: float = setting(1.0, unit="rad/s", min=1e-4, max=10.0, help="commanded TCP angular speed clamp")
    max_force: float = setting(80.0, unit="N", min=0.1, max=5000.0, help="a measured force above this stops the robot")
    max_torque: float = setting(15.0, unit="N·m", min=0.01, max=1000.0, help="a measured torque above this stops the robot")
    watchdog_s: float = setting(0.01, unit="s", min=1e-4, max=10.0,
                                help="a state older than this (loop clock) is stale and stops the loop")
    max_tracking_error: float = setting(0.05, unit="m", min=1e-4, max=10.0,
                                        help="|reference - measured| above this stops the loop")
    stale_periods: int = setting(3, unit="periods", min=1, max=1000,
                                 help="periods without a new state (or wrench) sample before stopping")
    wrench_stale_s: float = setting(0.0, unit="s", min=0.0, max=10.0,
                                    help="an unchanged wrench is stale after max(this, stale_periods periods)")
    workspace_min: tuple[float, float, float] = setting(WORKSPACE_MIN, unit="m", min=-10.0, max=10.0,
                                                        help="base frame: no reference may leave this box (lower corner)")
    workspace_max: tuple[float, float, float] = setting(WORKSPACE_MAX, unit="m", min=-10.0, max=10.0,
                                                        help="upper corner of the workspace box, above workspace_min on every axis")

    def check(self, section: Section) -> None:
        lo, hi = self.workspace_min, self.workspace_max
        if not all(a < b for a, b in zip(lo, hi, strict=True)):
            raise section.error("workspace_max", f"must be above workspace_min on every axis, got {list(lo)} .. {list(hi)}")


class ArmState(NamedTuple):
    """One sample of the arm: time (s), TCP pose (m, xyzw), TCP twist (m/s, rad/s), wrench (N, N·m).

    Immutable; a copy with other fields is ``state._replace(wrench=...)``. A named tuple rather than
    a frozen dataclass: a driver builds one per control period, and the dataclass's ``__init__``
    (one ``object.__setattr__`` per field) was a measurable part of the UR period (bench_devices.py)."""

    t: float
    pos: np.ndarray
    quat: np.ndarray
    lin_vel: np.ndarray
    ang_vel: np.ndarray
    wrench: np.ndarray  # (6,) force then torque, at the handle (external sensor) or the flange


@dataclass(frozen=True)
class WrenchSample:
    """One F/T reading: host time (s), wrench (6,), the device's sequence number if it has one."""

    t: float
    wrench: np.ndarray
    seq: int = -1


@dataclass
class SensorHealth:
    """Counters the control loop's watchdog reads. Nothing is invented: bad frames are dropped and counted."""

    samples: int = 0
    bad_frames: int = 0     # checksum/CRC failures, malformed frames
    rejected: int = 0       # NaN, saturated or out-of-range values
    gaps: int = 0           # missing sequence numbers
    resyncs: int = 0        # times the decoder searched for the next header
    last_t: float = float("nan")
    connected: bool = False
    error: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def age(self, now: float) -> float:
        """Seconds since the last good sample (inf if none)."""
        return float("inf") if not np.isfinite(self.last_t) else now - self.last_t


class WrenchSensor(ABC):
    """A 6-axis force/torque sensor."""

    @abstractmethod
    def start(self) -> None: ...

    @abstractmethod
    def latest(self) -> WrenchSample | None:
        """The newest good sample (bias removed), or None if none arrived yet."""

    @abstractmethod
    def zero(self, duration_s: float = 0.2) -> np.ndarray:
        """Average readings for ``duration_s`` and subtract them from now on; returns the bias."""

    @property
    @abstractmethod
    def health(self) -> SensorHealth: ...

    @abstractmethod
    def close(self) -> None: ...

    def __enter__(self) -> WrenchSensor:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class RobotModel:
    """What ROS tools need to draw an arm: joint names, the URDF (None when the arm's own description
    is to be used, e.g. a real UR's ``ur_description``), the fixed frames (``/tf_static``) and the
    link transforms for given joint angles (``/tf``; None: only ``base → tcp`` from the TCP pose).
    A transform is ``(parent, child, translation (m), rotation (x, y, z, w))``."""

    joint_names: tuple[str, ...]
    urdf: str | None = None
    static: tuple[tuple[str, str, tuple[float, ...], tuple[float, ...]], ...] = ()
    links: Callable[[list[float]], list[tuple[str, str, tuple[float, ...], tuple[float, ...]]]] | None = None


class Arm(ABC):
    """A collaborative arm seen from the control loop.

    The loop calls :meth:`state`, then one command (:meth:`servo_pose`, :meth:`speed` or nothing in
    teach mode), then :meth:`wait_period`, once per control period. :meth:`stop` is safe to call at
    any time, repeatedly, also after a fault.
    """

    name: str = "arm"

    @property
    @abstractmethod
    def period(self) -> float:
        """Control period in seconds (e.g. 0.002 for 500 Hz)."""

    @abstractmethod
    def start(self) -> None:
        """Connect (real) or build the model (sim). Raises DeviceError with what to check."""

    @abstractmethod
    def state(self) -> ArmState: ...

    @abstractmethod
    def teach_mode(self, enabled: bool) -> None:
        """Compliant, gravity-compensated, back-drivable (kinesthetic teaching) when enabled."""

    @abstractmethod
    def servo_pose(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """Track this TCP pose from now on (position-controlled; admittance lives in the loop)."""

    @abstractmethod
    def speed(self, lin_vel: np.ndarray, ang_vel: np.ndarray) -> None:
        """Move the TCP at this twist (m/s, rad/s) until the next command."""

    @abstractmethod
    def wait_period(self) -> None:
        """Block until the next control period (real) or advance the physics one period (sim)."""

    @abstractmethod
    def stop(self) -> None:
        """Stop motion now (decelerate within limits) and hold."""

    @abstractmethod
    def close(self) -> None: ...

    # Optional hooks with safe defaults -------------------------------------------------------------

    def begin_episode(self, index: int) -> None:
        """A new repetition starts (the sim's operator draws its next plan; a real arm does nothing)."""
        return None

    def ground_truth(self) -> dict[str, np.ndarray | float] | None:
        """What only a simulation knows (operator's intended pose, applied force, intention), else None."""
        return None

    def healthy(self, now: float | None = None) -> str | None:
        """None when every input is fresh, else a one-line reason the loop must stop."""
        return None

    def reachable(self, pos: np.ndarray, quat: np.ndarray) -> bool | None:
        """Whether the arm can put its TCP at this pose (m, xyzw) within its joint and safety limits;
        None when the driver cannot tell. Asked for a whole path before any motion, in path order."""
        return None

    def robot_model(self) -> RobotModel | None:
        """The arm's description for ``/robot_description`` and ``/tf`` (None: not known)."""
        return None

    def joints(self) -> tuple[list[float], list[float]] | None:
        """Joint positions (rad) and velocities (rad/s) of the latest sample, or None."""
        return None

    def __enter__(self) -> Arm:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.stop()
        finally:
            self.close()
