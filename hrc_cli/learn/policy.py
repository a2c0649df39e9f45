"""The learned collaboration policy: skill + offsets + speed profile + stiffness (seed 001 Sec. II).

A :class:`Policy` holds the demonstrated path ``p0(s), q0(s)`` (the SCDMP rollout sampled once on a
phase grid, Eq. 1) and RBF weights (Eq. 3) for every learned signal: position offset ``p~``
(Eqs. 5-7), orientation offset ``q~`` as its log map (Eqs. 8-10), commanded speed factor ``nu_c``
(Eqs. 3, 11-12), and the covariances ``Sigma_p`` (Eq. 13), ``Sigma_nu`` (Eq. 14), ``Sigma_q``
(Eq. 21) from which the stiffness (Eqs. 15-20) and damping follow.

The grid is uniform in nominal time: ``u_j = j / (G-1)``, phase ``s_j = exp(-alpha_x u_j)``, so
``s`` runs from 1 to ``exp(-alpha_x)`` over ``tau`` seconds at ``nu = 1``.

Saved as human-readable JSON ``{"format": "hrc-policy", "version": 1, ...}``; :func:`load_policy`
rejects other formats/versions and, given ``expect_skill``, a policy learned for another skill, with
one clear line. :meth:`Policy.trajectory` rolls the learned policy out at its learned speed, and
:meth:`Policy.replay_skill` fits that rollout as a DMP; the session stores it as an ``hrc-skill``
document under ``"replay"`` (and as ``learned-skill.json``) so ``hrc replay`` can play it.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli.errors import InputError
from hrc_cli.learn.basis import PhaseBasis
from hrc_cli.learn.stiffness import (
    StiffnessBounds,
    damping_diag,
    frenet_serret,
    rotational_stiffness_frame,
    stiffness_path_frame,
    to_base,
    to_path_frame,
)
from hrc_cli.motion import quaternion as Q
from hrc_cli.motion.trajectory import Trajectory

FORMAT = "hrc-policy"
VERSION = 1
_TRIU = (np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2]))


def skill_id(skill: dict[str, Any]) -> str:
    """A short digest of a skill's parameters (which skill a policy belongs to)."""
    text = json.dumps(skill, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def sym_to_vec(m: np.ndarray) -> np.ndarray:
    """(G, 3, 3) symmetric -> (G, 6) upper triangle."""
    return m[:, _TRIU[0], _TRIU[1]]


def vec_to_sym(v: np.ndarray) -> np.ndarray:
    """(G, 6) upper triangle -> (G, 3, 3) symmetric."""
    out = np.zeros((v.shape[0], 3, 3))
    out[:, _TRIU[0], _TRIU[1]] = v
    out[:, _TRIU[1], _TRIU[0]] = v
    return out


@dataclass
class PolicyTables:
    """Everything the controller needs, evaluated on the phase grid (G samples)."""

    u: np.ndarray          # (G,) nominal time fraction
    phase: np.ndarray      # (G,) s
    pos: np.ndarray        # (G, 3) p_l (Eq. 5)
    quat: np.ndarray       # (G, 4) q_l (Eq. 8)
    dpos_du: np.ndarray    # (G, 3) dp_l/du (m per unit u)
    rot_du: np.ndarray     # (G, 3) angular rate per unit u (rad)
    tangent: np.ndarray    # (G, 3) t_p
    rot_tangent: np.ndarray  # (G, 3) t_r (zero where the orientation does not change)
    frame: np.ndarray      # (G, 3, 3) R_p = [t n b]
    nu_c: np.ndarray       # (G,)
    kdiag: np.ndarray      # (G, 3) K' (N/m) along t, n, b
    stiffness: np.ndarray  # (G, 3, 3) K (N/m), base frame
    damping: np.ndarray    # (G, 3, 3) D (N s/m), base frame
    rot_stiffness: np.ndarray  # (G,) mean rotational stiffness (N m/rad)
    sigma_p: np.ndarray    # (G, 3, 3)
    sigma_path: np.ndarray  # (G, 3, 3) Sigma_p in the path frame (Eq. 19)
    sigma_nu: np.ndarray   # (G,)
    sigma_q: np.ndarray    # (G, 3, 3)


@dataclass
class Policy:
    """Demonstrated path on the phase grid + RBF weights of the learned signals (see module doc)."""

    skill: dict[str, Any]
    tau: float
    alpha_x: float
    p0: np.ndarray
    q0: np.ndarray
    basis: PhaseBasis
    bounds: StiffnessBounds
    w_pos: np.ndarray
    w_rot: np.ndarray
    w_nu: np.ndarray
    w_sigma_p: np.ndarray
    w_sigma_nu: np.ndarray
    w_sigma_q: np.ndarray
    nu_prev: np.ndarray | None = None   # last cycle's aligned speed factor on the grid (Eq. 12)
    cycles: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)
    replay: dict[str, Any] | None = None  # an "hrc-skill" document of the learned motion (for hrc replay)

    # --- construction -------------------------------------------------------------------------

    @classmethod
    def initial(
        cls,
        skill: dict[str, Any],
        nominal: Trajectory,
        *,
        alpha_x: float,
        n_basis: int = 40,
        grid: int = 400,
        bounds: StiffnessBounds | None = None,
        initial_variance: float = 2.5e-5,
        initial_speed_variance: float = 0.0,
        initial_rot_variance: float = 0.01,
    ) -> Policy:
        """Policy of cycle 1: zero offsets, ``nu_c = 1`` (Eq. 3 with zero weights), initial covariances.

        ``nominal`` is the SCDMP rollout at ``nu = 1`` over ``tau = nominal.duration``; it is sampled
        on a grid of ``grid`` phases. The paper starts from ``Sigma = 0``, which by Eq. 20 would make
        the robot as stiff as it gets, while it says the robot starts compliant; we start from
        ``initial_variance`` (m^2) instead, which fades by ``(1 - zeta)`` per cycle (Eq. 13).
        """
        tau = float(nominal.duration)
        if tau <= 0:
            raise ValueError("the nominal trajectory needs a positive duration")
        u = np.linspace(0.0, 1.0, grid)
        tt = nominal.t - nominal.t[0]
        p0 = np.column_stack([np.interp(u * tau, tt, nominal.pos[:, k]) for k in range(3)])
        qs = Q.make_continuous(nominal.orientations)
        q0 = Q.normalize(np.column_stack([np.interp(u * tau, tt, qs[:, k]) for k in range(4)]))
        basis = PhaseBasis(n_basis, phase_end=math.exp(-alpha_x))
        eye = sym_to_vec(np.tile(np.eye(3), (grid, 1, 1)))
        return cls(
            skill=skill, tau=tau, alpha_x=alpha_x, p0=p0, q0=q0, basis=basis, bounds=bounds or StiffnessBounds(),
            w_pos=np.zeros((n_basis, 3)), w_rot=np.zeros((n_basis, 3)), w_nu=np.zeros(n_basis),
            w_sigma_p=basis.fit(np.exp(-alpha_x * u), initial_variance * eye),
            w_sigma_nu=np.full(n_basis, float(initial_speed_variance)),
            w_sigma_q=basis.fit(np.exp(-alpha_x * u), initial_rot_variance * eye),
        )

    @property
    def grid_size(self) -> int:
        return int(self.p0.shape[0])

    @property
    def u(self) -> np.ndarray:
        return np.linspace(0.0, 1.0, self.grid_size)

    @property
    def phase(self) -> np.ndarray:
        return np.exp(-self.alpha_x * self.u)

    # --- evaluation ----------------------------------------------------------------------------

    def offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """Learned offsets on the grid: p~ (G, 3) m and q~ (G, 4)."""
        s = self.phase
        return self.basis.eval(self.w_pos, s), Q.exp(self.basis.eval(self.w_rot, s))

    def nu_c(self) -> np.ndarray:
        """Eq. 3: ``nu_c(s) = 1 + sum w psi / sum psi`` on the grid."""
        return 1.0 + self.basis.eval(self.w_nu, self.phase)

    def tables(self) -> PolicyTables:
        """Evaluate the policy on its grid: reference, tangents, Frenet-Serret frame, K, D (Eqs. 5, 8, 15-20)."""
        s = self.phase
        u = self.u
        p_t, q_t = self.offsets()
        pos = self.p0 + p_t
        quat = Q.make_continuous(Q.normalize(Q.mul(q_t, self.q0)))
        du = u[1] - u[0]
        dpos = np.gradient(pos, du, axis=0)
        ddpos = np.gradient(dpos, du, axis=0)
        rot = np.zeros_like(pos)
        rot[1:-1] = Q.rotvec_between(quat[:-2], quat[2:]) / (2 * du)
        rot[0] = Q.rotvec_between(quat[0], quat[1]) / du
        rot[-1] = Q.rotvec_between(quat[-2], quat[-1]) / du
        length_scale = max(float(np.max(np.linalg.norm(dpos, axis=1))), 1e-9)
        frame = frenet_serret(dpos, ddpos, speed_eps=1e-3 * length_scale, straight_eps=1e-4)
        tangent = frame[:, :, 0].copy()
        rn = np.linalg.norm(rot, axis=1, keepdims=True)
        rot_tan = np.where(rn > 1e-6, rot / np.maximum(rn, 1e-300), 0.0)
        sigma_p = vec_to_sym(self.basis.eval(self.w_sigma_p, s))
        sigma_q = vec_to_sym(self.basis.eval(self.w_sigma_q, s))
        sigma_nu = np.maximum(self.basis.eval(self.w_sigma_nu, s), 0.0)
        sigma_path = to_path_frame(sigma_p, frame)
        kd = stiffness_path_frame(sigma_path, sigma_nu, self.bounds)
        k = to_base(kd, frame)
        d = to_base(damping_diag(kd, self.bounds.mass, self.bounds.damping_ratio), frame)
        rframe = frenet_serret(rot, np.gradient(rot, du, axis=0), speed_eps=1e-4, straight_eps=1e-6)
        kr = rotational_stiffness_frame(to_path_frame(sigma_q, rframe), self.bounds)
        return PolicyTables(
            u=u, phase=s, pos=pos, quat=quat, dpos_du=dpos, rot_du=rot, tangent=tangent, rot_tangent=rot_tan,
            frame=frame, nu_c=self.nu_c(), kdiag=kd, stiffness=k, damping=d, rot_stiffness=kr.mean(axis=1),
            sigma_p=sigma_p, sigma_path=sigma_path, sigma_nu=sigma_nu, sigma_q=sigma_q,
        )

    def trajectory(self, dt: float = 0.01) -> Trajectory:
        """The learned policy rolled out at its learned speed ``nu_c(s)`` (phase integrated), for replay."""
        tab = self.tables()
        g = self.grid_size
        ts, ps, qs, ss = [0.0], [tab.pos[0]], [tab.quat[0]], [1.0]
        s = 1.0
        end = math.exp(-self.alpha_x)
        t = 0.0
        while s > end + 1e-12 and t < 100.0 * self.tau:
            x = -math.log(s) / self.alpha_x * (g - 1)
            nu = max(float(np.interp(x, np.arange(g), tab.nu_c)), 0.05)
            s = max(s * math.exp(-self.alpha_x * nu * dt / self.tau), end)
            t += dt
            x = min(-math.log(s) / self.alpha_x * (g - 1), g - 1.0)
            i = min(int(x), g - 2)
            w = x - i
            ts.append(t)
            ps.append(tab.pos[i] * (1 - w) + tab.pos[i + 1] * w)
            qs.append(Q.normalize(tab.quat[i] * (1 - w) + tab.quat[i + 1] * w))
            ss.append(s)
        meta = {"source": "hrc-policy", "skill": self.skill.get("name"), "phase": np.array(ss)}
        return Trajectory(np.array(ts), np.array(ps), np.array(qs), meta)

    def replay_skill(self, params: Any = None, dt: float = 0.01) -> Any:
        """The learned motion (path at the learned speed) fitted as a Cartesian DMP, the form ``hrc replay``
        plays; returns the ``CartesianDMP`` (stiffness is not part of it: replay is position-controlled)."""
        from hrc_cli.motion.dmp import CartesianDMP

        return CartesianDMP.fit(self.trajectory(dt), params)

    # --- files ---------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        b = self.bounds
        return {
            "format": FORMAT,
            "version": VERSION,
            "skill": self.skill,
            "cycles": self.cycles,
            "tau": self.tau,
            "alpha_x": self.alpha_x,
            "basis": {"n": self.basis.n, "phase_end": self.basis.phase_end, "width": self.basis.width},
            "bounds": {k: getattr(b, k) for k in b.__dataclass_fields__},
            "nominal": {"pos": self.p0.tolist(), "quat": self.q0.tolist()},
            "weights": {
                "pos_offset": self.w_pos.tolist(),
                "rot_offset": self.w_rot.tolist(),
                "nu_c": self.w_nu.tolist(),
                "sigma_p": self.w_sigma_p.tolist(),
                "sigma_nu": self.w_sigma_nu.tolist(),
                "sigma_q": self.w_sigma_q.tolist(),
            },
            "nu_prev": None if self.nu_prev is None else self.nu_prev.tolist(),
            "history": self.history,
            **({"replay": self.replay} if self.replay is not None else {}),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "policy") -> Policy:
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise InputError(f"{source}: not an hrc policy file (expected \"format\": \"{FORMAT}\")")
        if d.get("version") != VERSION:
            raise InputError(f"{source}: unsupported hrc-policy version {d.get('version')!r} (this hrc reads {VERSION})")
        try:
            bb = d["basis"]
            basis = PhaseBasis(int(bb["n"]), float(bb["phase_end"]), float(bb["width"]))
            w = d["weights"]
            pol = cls(
                skill=dict(d["skill"]), tau=float(d["tau"]), alpha_x=float(d["alpha_x"]),
                p0=np.asarray(d["nominal"]["pos"], dtype=float).reshape(-1, 3),
                q0=np.asarray(d["nominal"]["quat"], dtype=float).reshape(-1, 4),
                basis=basis, bounds=StiffnessBounds(**d["bounds"]),
                w_pos=np.asarray(w["pos_offset"], dtype=float).reshape(basis.n, 3),
                w_rot=np.asarray(w["rot_offset"], dtype=float).reshape(basis.n, 3),
                w_nu=np.asarray(w["nu_c"], dtype=float).reshape(basis.n),
                w_sigma_p=np.asarray(w["sigma_p"], dtype=float).reshape(basis.n, 6),
                w_sigma_nu=np.asarray(w["sigma_nu"], dtype=float).reshape(basis.n),
                w_sigma_q=np.asarray(w["sigma_q"], dtype=float).reshape(basis.n, 6),
                nu_prev=None if d.get("nu_prev") is None else np.asarray(d["nu_prev"], dtype=float),
                cycles=int(d.get("cycles", 0)), history=list(d.get("history", [])),
                replay=d.get("replay") if isinstance(d.get("replay"), dict) else None,
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{source}: malformed hrc-policy file ({type(exc).__name__}: {exc})") from None
        if pol.p0.shape[0] != pol.q0.shape[0] or pol.p0.shape[0] < 3:
            raise InputError(f"{source}: malformed hrc-policy file (nominal path and orientation differ in length)")
        return pol

    def save(self, path: Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=1, default=float))
        tmp.replace(path)
        return path


def load_policy(path: Path, expect_skill: dict[str, Any] | None = None) -> Policy:
    """Read a policy file; with ``expect_skill`` (``{"name", "id"}``) refuse one learned for another skill."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"policy file not found: {path}") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: cannot read the policy file ({exc})") from None
    pol = Policy.from_dict(data, str(path))
    if expect_skill is not None:
        mine, theirs = pol.skill, expect_skill
        if mine.get("id") != theirs.get("id") or mine.get("name") != theirs.get("name"):
            raise InputError(
                f"{path}: policy was learned for skill {mine.get('name')!r} (id {mine.get('id')}), "
                f"not for {theirs.get('name')!r} (id {theirs.get('id')})"
            )
    return pol
