"""The simulated arm's Cartesian servo: the command of each mode turned into joint targets or torques.

Once per control period, after ``mj_step1``, :meth:`CartesianServo.control` writes for the mode:

- **servo**: one damped least-squares step on the current Jacobian, ``q* = q + J^T (J J^T + l^2 I)^-1 e``
  with ``e = [p* - p; rotvec(q* conj(q))]``, plus a velocity feed-forward ``J^+ v*`` from the change of
  the command; the joints track ``q*`` with a stiff PD (MuJoCo ``general`` actuators, gains
  ``kp = M_ii w^2``, ``kv = 2 zeta M_ii w`` from the joint-space inertia at the start pose; the
  damping is integrated implicitly by ``implicitfast``). Within the period the targets ramp on at the
  feed-forward rate (:meth:`control` returns the substeps' targets), so the joints follow the ramp
  between commands at any control rate, not a staircase.
- **speed**: servo to a pose integrated from the commanded twist.
- **stop**: servo to a pose integrated from the current twist while it decelerates at
  ``stop_decel_lin`` / ``stop_decel_ang``, then hold.
- **teach**: PD gains zero; a Cartesian damping ``tau = -J^T D J qdot`` at the TCP.
- **impedance**: ``w = K e - D (v - v*)`` at the TCP as joint torques ``J^T w``, joint servo off.

Gravity (arm, tool, handle) is compensated by body ``gravcomp`` in the model, not here.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy.linalg.lapack import dposv

from hrc_cli.drivers.sim.model import SimModel
from hrc_cli.errors import InputError

TEACH, SERVO, SPEED, STOP, IMPEDANCE = "teach", "servo", "speed", "stop", "impedance"

_ZERO3 = np.zeros(3)
_PINV_AGE = 0.008  # s


class CartesianServo:
    """The TCP's commanded pose and twist, the joint gains, and the control law of each mode.

    Keeps the command (``set_target``, ``set_twist``, ``hold``, ``brake``), the PD gains
    (``set_gains``), the impedance gains (``set_impedance``), and the TCP's orientation once per step
    (``tcp_quat(step)``: the arm's step counter says when the kinematics changed).
    """

    def __init__(
        self,
        sim_model: SimModel,
        *,
        period: float,
        n_sub: int,
        servo_omega: float,
        servo_zeta: float,
        ik_damping: float,
        teach_damping_lin: float,
        teach_damping_ang: float,
        stop_decel_lin: float,
        stop_decel_ang: float,
        impedance_stiffness: tuple[float, ...],
        impedance_damping: tuple[float, ...],
    ) -> None:
        m = sim_model.model
        self.model = m
        self.tcp_site = sim_model.site[sim_model.task.tcp]
        self.data: mujoco.MjData | None = None
        self._period = period
        self._omega, self._zeta, self._ik_damping = servo_omega, servo_zeta, ik_damping
        self._stop_lin, self._stop_ang = stop_decel_lin, stop_decel_ang
        nu = int(m.nu)
        self._limits = [tuple(r) for r in m.jnt_range[:nu].tolist()]
        self._tpos = np.zeros(3)  # persistent views of the TCP site's position and frame (set in start)
        self._tmat = np.zeros(9)
        self._quat4 = np.zeros(4)
        self._vel6 = np.zeros(6)
        self._tcp_q: list[float] = [1.0, 0.0, 0.0, 0.0]  # wxyz of the TCP at step _tcp_q_step
        self._tcp_q_step = -1
        self._pinv = np.zeros((m.nv, 6))
        self._pinv_age = 0
        self._pinv_every = max(1, int(_PINV_AGE / period + 1e-9))
        self._jac = np.zeros((6, m.nv))
        self._jacp, self._jacr = self._jac[:3], self._jac[3:]  # views: mj_jacSite's outputs
        self._jacT = self._jac.T  # a view too (making it costs as much as the product)
        self._rhs = np.zeros((6, 2))
        self._rhs_flat = self._rhs.reshape(-1)  # a view: one assignment fills both columns
        dt = float(m.opt.timestep)
        self._kdts = [k * dt for k in range(1, n_sub)]  # substep offsets k dt of the servo ramp
        self._teach_d = np.array([teach_damping_lin] * 3 + [teach_damping_ang] * 3)
        self.imp_k = np.asarray(impedance_stiffness, dtype=float).copy()
        self.imp_d = np.asarray(impedance_damping, dtype=float).copy()
        self._imp_e = np.zeros(6)
        self._imp_v = np.zeros(6)
        self._cmd_pos = np.zeros(3)
        self._cmd_quat = np.array([1.0, 0.0, 0.0, 0.0])  # wxyz
        self._cmd_lin = np.zeros(3)
        self._cmd_ang = np.zeros(3)
        self._cmd_t = -np.inf
        self._ff_pending = False
        self.kp = np.zeros(nu)
        self.kv = np.zeros(nu)
        self._ff_gain_t: tuple[float, ...] = (0.0,) * nu
        self._vd: mujoco.MjData | None = None  # the data of the views below (_bind)
        self._qpos = self._qvel = self._ctrl = self._qfrc = np.zeros(0)

    # --- set up ---------------------------------------------------------------------------------

    def start(self, d: mujoco.MjData) -> None:
        """Bind the TCP site's views of ``d`` and the PD gains from the joint-space inertia there."""
        self.data = d
        self._tpos = d.site_xpos[self.tcp_site]
        self._tmat = d.site_xmat[self.tcp_site]
        self._bind(d)
        self._tcp_q_step = -1
        m = self.model
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        diag = np.diag(full)[: m.nu]
        w, z = self._omega, self._zeta
        self.kp = diag * w * w
        self.kv = 2.0 * z * diag * w
        self._ff_gain_t = tuple((self.kv / self.kp).tolist())

    def set_gains(self, servo: bool) -> None:
        """The joint PD on (servo, speed, stop) or off (teach, impedance); clears any applied torque."""
        m = self.model
        if servo:
            m.actuator_gainprm[:, 0] = self.kp
            m.actuator_biasprm[:, 1] = -self.kp
            m.actuator_biasprm[:, 2] = -self.kv
        else:
            m.actuator_gainprm[:, 0] = 0.0
            m.actuator_biasprm[:, 1] = 0.0
            m.actuator_biasprm[:, 2] = 0.0
        if self.data is not None:
            self.data.qfrc_applied[:] = 0.0

    def set_impedance(self, stiffness: np.ndarray | None, damping: np.ndarray | None) -> None:
        """6 values each (N/m ×3, N·m/rad ×3; N·s/m ×3, N·m·s/rad ×3); None keeps the current ones."""
        for name, value in (("stiffness", stiffness), ("damping", damping)):
            if value is None:
                continue
            arr = np.asarray(value, dtype=float).reshape(-1)
            if arr.shape != (6,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise InputError(f"impedance: {name} must be 6 finite values >= 0")
            if name == "stiffness":
                if np.any(arr[:3] > 2e4) or np.any(arr[3:] > 2e3):
                    raise InputError("impedance: stiffness above 20000 N/m or 2000 N·m/rad; use servo_pose")
                self.imp_k = arr
            else:
                self.imp_d = arr

    def _bind(self, d: mujoco.MjData) -> None:
        """Persistent views of the arrays :meth:`control` reads and writes (a property read of
        ``MjData`` builds a new view each time, as costly as the work on it)."""
        self._vd, self._qpos, self._qvel, self._ctrl, self._qfrc = d, d.qpos, d.qvel, d.ctrl, d.qfrc_applied

    # --- the TCP --------------------------------------------------------------------------------

    def tcp_quat(self, step: int) -> list[float]:
        """The TCP's orientation (w, x, y, z) at ``step``, computed once per step."""
        if self._tcp_q_step != step:
            mujoco.mju_mat2Quat(self._quat4, self._tmat)
            self._tcp_q, self._tcp_q_step = self._quat4.tolist(), step
        return self._tcp_q

    def kinematics_changed(self) -> None:
        """The TCP moved within a step (a reset): the next ``tcp_quat`` recomputes."""
        self._tcp_q_step = -1

    def tcp_pose_wxyz(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        return self._tpos.copy(), np.array(self.tcp_quat(step))

    # --- the command ----------------------------------------------------------------------------

    def hold(self, step: int) -> None:
        """Command the TCP's current pose at rest (the mode becomes servo)."""
        self._pinv_age = 0
        self._cmd_pos, self._cmd_quat = self.tcp_pose_wxyz(step)
        self._cmd_lin = np.zeros(3)
        self._cmd_ang = np.zeros(3)
        self._cmd_t = -np.inf
        self._ff_pending = False

    def brake(self, step: int) -> None:
        """Command the TCP's current pose and twist (``stop`` then decelerates the twist)."""
        self._cmd_pos, self._cmd_quat = self.tcp_pose_wxyz(step)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self.tcp_site, self._vel6, 0)
        self._cmd_lin = self._vel6[3:].copy()
        self._cmd_ang = self._vel6[:3].copy()

    def command(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The commanded pose (m; w, x, y, z) and twist (m/s, rad/s) as new arrays."""
        return (np.array(self._cmd_pos, dtype=float), np.array(self._cmd_quat, dtype=float),
                np.array(self._cmd_lin, dtype=float), np.array(self._cmd_ang, dtype=float))

    def set_twist(self, lin: np.ndarray, ang: np.ndarray) -> None:
        """The commanded twist (speed mode; zero to stop where the command is)."""
        self._cmd_lin, self._cmd_ang = lin, ang

    def set_target(self, t: float, pos: np.ndarray, quat: np.ndarray, continuing: bool) -> None:
        """Store a commanded pose at time ``t``; its velocity (feed-forward) is the change since the
        last one when ``continuing`` the same mode within 2.5 periods, else zero."""
        try:
            px, py, pz = pos.tolist() if isinstance(pos, np.ndarray) else map(float, pos)
            x, y, z, w = quat.tolist() if isinstance(quat, np.ndarray) else map(float, quat)
        except (TypeError, ValueError):
            raise InputError("the commanded pose must be 3 + 4 numbers (m; quaternion x, y, z, w)") from None
        n = math.sqrt(x * x + y * y + z * z + w * w)
        if not (math.isfinite(px + py + pz) and math.isfinite(n) and n > 1e-9):
            raise InputError("the commanded pose must be finite with a non-zero quaternion")
        w, x, y, z = w / n, x / n, y / n, z / n
        if continuing and self._cmd_t < t <= self._cmd_t + 2.5 * self._period:
            inv = 1.0 / (t - self._cmd_t)
            ox, oy, oz = self._cmd_pos
            self._cmd_lin = ((px - ox) * inv, (py - oy) * inv, (pz - oz) * inv)
            bw, bx, by, bz = self._cmd_quat
            if w * bw + x * bx + y * by + z * bz < 0.0:
                w, x, y, z = -w, -x, -y, -z
            # world-frame rotation vector of q conj(q_prev)
            dw = w * bw + x * bx + y * by + z * bz
            dx = -w * bx + x * bw - y * bz + z * by
            dy = -w * by + y * bw - z * bx + x * bz
            dz = -w * bz + z * bw - x * by + y * bx
            sn = math.sqrt(dx * dx + dy * dy + dz * dz)
            k = (2.0 * math.atan2(sn, dw) / sn if sn > 1e-12 else 2.0) * inv
            self._cmd_ang = (k * dx, k * dy, k * dz)
        else:
            self._cmd_lin = _ZERO3
            self._cmd_ang = _ZERO3
        # plain tuples (servo/impedance read them as floats); speed/stop/hold set arrays again
        self._cmd_pos = (px, py, pz)
        self._cmd_quat = (w, x, y, z)
        self._cmd_t = t
        self._ff_pending = True

    # --- once per period ------------------------------------------------------------------------

    def control(self, d: mujoco.MjData, mode: str, step: int) -> list[list[float]] | None:
        """The period's joint targets (``d.ctrl``) or torques (``d.qfrc_applied``) for ``mode``; returns
        the targets of substeps ``0..n-1`` when they ramp within the period, else None."""
        m = self.model
        jac = self._jac
        if d is not self._vd:
            self._bind(d)
        if mode == TEACH:
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.tcp_site)
            v = jac.dot(self._qvel)  # ndarray.dot: half the call cost of @ on these tiny matrices
            v *= self._teach_d
            np.negative(self._jacT.dot(v), self._qfrc)  # qfrc_applied = -J^T v
            return None
        if mode == IMPEDANCE:
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.tcp_site)
            err = self._imp_e
            err[:] = self._pose_error(step)
            if self._ff_pending:  # moving target: damp the velocity error, not the velocity
                self._ff_pending = False
                self._imp_v[:3], self._imp_v[3:] = self._cmd_lin, self._cmd_ang
            else:
                self._imp_v[:] = 0.0
            w = self.imp_k * err - self.imp_d * (jac.dot(self._qvel) - self._imp_v)
            self._qfrc[:] = self._jacT.dot(w)
            return None
        per = self._period
        if mode == SERVO:
            if self._ff_pending:
                lin, ang = self._cmd_lin, self._cmd_ang
                self._ff_pending = False
            else:
                lin = ang = _ZERO3
        else:
            if mode == STOP:
                self._cmd_lin = _decay(np.asarray(self._cmd_lin, dtype=float), self._stop_lin * per)
                self._cmd_ang = _decay(np.asarray(self._cmd_ang, dtype=float), self._stop_ang * per)
            lin, ang = np.asarray(self._cmd_lin, dtype=float), np.asarray(self._cmd_ang, dtype=float)
            self._cmd_pos = np.asarray(self._cmd_pos, dtype=float) + lin * per
            self._cmd_quat = _integrate_wxyz(np.asarray(self._cmd_quat, dtype=float), ang, per)
        # The DLS pseudo-inverse J^T (J J^T + l^2 I)^-1 changes little in a few ms: refresh it
        # every ``_PINV_AGE`` seconds of simulated time (it only maps small errors and the feed-forward).
        if self._pinv_age <= 0:
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.tcp_site)
            a = jac.dot(self._jacT)
            a.flat[::7] += self._ik_damping**2
            _, x, info = dposv(a, jac)  # Cholesky solve (J J^T + l^2 I) X = J: X^T is the pseudo-inverse
            self._pinv = x.T if info == 0 else np.linalg.pinv(jac)  # singular only without damping
            self._pinv_age = self._pinv_every
        self._pinv_age -= 1
        ex, ey, ez, rx, ry, rz = self._pose_error(step)
        lx, ly, lz = lin.tolist() if type(lin) is np.ndarray else lin
        wx, wy, wz = ang.tolist() if type(ang) is np.ndarray else ang
        self._rhs_flat[:] = (ex, lx, ey, ly, ez, lz, rx, wx, ry, wy, rz, wz)  # rhs (6, 2): [e | v*]
        sol = self._pinv.dot(self._rhs).tolist()
        # The velocity feed-forward rides in the target so the torque limit clips the total:
        # kp (q* + kv/kp qd* - q) - kv qd = kp (q* - q) + kv (qd* - qd).
        # Within the period the target moves on at qd* (substeps 1..n-1 add qd* k dt).
        out = []
        rate = []
        # (zips without strict=: the keyword costs a parse per call; qpos is longer only with a free body)
        for (lo, hi), fg, (de, v), qj in zip(self._limits, self._ff_gain_t, sol, self._qpos.tolist()):  # noqa: B905
            t = qj + de
            t = lo if t < lo else hi if t > hi else t
            out.append(t + fg * v)
            rate.append(v)
        self._ctrl[:] = out
        if any(rate):  # targets of substeps 1..n-1: base + rate * (k dt), as floats once per period
            return [out] + [[b + r * kdt for b, r in zip(out, rate)] for kdt in self._kdts]  # noqa: B905
        return None

    def _pose_error(self, step: int) -> tuple[float, float, float, float, float, float]:
        """``[p* - p; rotvec(q* conj(q))]`` of the TCP (world frame, m and rad), scalar arithmetic."""
        bw, bx, by, bz = self.tcp_quat(step)
        aw, ax, ay, az = self._cmd_quat
        # q* conj(q), conj(q) = (bw, -bx, -by, -bz)
        dw = aw * bw + ax * bx + ay * by + az * bz
        dx = -aw * bx + ax * bw - ay * bz + az * by
        dy = -aw * by + ay * bw - az * bx + ax * bz
        dz = -aw * bz + az * bw - ax * by + ay * bx
        if dw < 0.0:
            dw, dx, dy, dz = -dw, -dx, -dy, -dz
        sn = math.sqrt(dx * dx + dy * dy + dz * dz)
        k = 2.0 * math.atan2(sn, dw) / sn if sn > 1e-12 else 2.0
        cx, cy, cz = self._tpos.tolist()
        gx, gy, gz = self._cmd_pos
        return gx - cx, gy - cy, gz - cz, k * dx, k * dy, k * dz


def _integrate_wxyz(q: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """``exp(w dt) * q`` for a world-frame angular velocity ``w`` (rad/s)."""
    ang = math.sqrt(float(w @ w)) * dt
    if ang < 1e-15:
        return q
    s = math.sin(0.5 * ang) / (ang / dt)
    dq = np.array([math.cos(0.5 * ang), w[0] * s, w[1] * s, w[2] * s])
    out = np.empty(4)
    mujoco.mju_mulQuat(out, dq, q)
    return out / math.sqrt(float(out @ out))


def _decay(v: np.ndarray, dv: float) -> np.ndarray:
    """``v`` shortened by ``dv`` (zero once shorter than that)."""
    n = math.sqrt(float(v @ v))
    if n <= dv:
        return np.zeros(3)
    return v * ((n - dv) / n)
