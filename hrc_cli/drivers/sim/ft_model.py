"""The simulated F/T sensor between handle and object (``[ft]``): what ``SimArm`` reads once per period.

The MuJoCo force/torque sensor at the ``ft`` site plus a per-run bias and white noise (one random
generator, seeded per run), zeroed like a user zeroes a real sensor. :meth:`FtModel.measure` turns the
reading into the operator's wrench at the grip point in the base frame, the handle's own weight removed
with its known mass and centre of mass (a payload setting, as on a Robotiq/ATI sensor); with ``raw``
it is what a wrist sensor reports, gravity included (payload identification).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hrc_cli.config import Settings, setting
from hrc_cli.drivers.sim.model import SimModel

_G = 9.81
_NOISE_ROWS = 4096  # noise drawn in blocks of this many readings


@dataclass(frozen=True)
class FtParams(Settings, table="ft"):
    """``[ft]``: the simulated sensor's noise (per-axis standard deviations) and per-run bias."""

    noise_force_sd: float = setting(0.05, unit="N", min=0.0, help="per-axis white noise at the control rate")
    noise_torque_sd: float = setting(0.002, unit="N·m", min=0.0, help="per-axis white torque noise")
    bias_force_sd: float = setting(2.0, unit="N", min=0.0, help="per-run bias drawn from N(0, sd) per axis (zeroed at start)")
    bias_torque_sd: float = setting(0.05, unit="N·m", min=0.0, help="per-run torque bias")
    zero_samples: int = setting(100, min=1, help="readings averaged when zeroing")


class FtModel:
    """Bias, noise, zeroing and the statics of the handle: one reading per :meth:`measure` into :attr:`wrench`.

    ``start`` draws the run's bias and zeroes; ``zero`` averages readings like a user and keeps the
    handle's expected weight, so the offset removes the bias (and whatever else was applied then).
    """

    def __init__(self, sim_model: SimModel, params: FtParams, *, seed: int, raw: bool = False) -> None:
        m = sim_model.model
        self.p = params
        self.ft_site = sim_model.site["ft"]
        self.handle_mass = float(m.body_mass[sim_model.handle_body])
        # grip point relative to the sensor, in the handle (= sensor site) frame
        self._r_local = m.body_ipos[sim_model.handle_body] - m.site_pos[self.ft_site]
        self._r_local_t = tuple(float(x) for x in self._r_local)
        self._fa, self._ta = sim_model.force_adr, sim_model.torque_adr
        self.raw = bool(raw)  # the reading keeps the handle's gravity (payload identification)
        self.wrench = np.zeros(6)  # the latest reading (written in place: SimArm holds this array)
        self.bias = np.zeros(6)  # the true bias of this run (sensor frame)
        self.bias_est = np.zeros(6)  # what the last zeroing estimated
        self._rng = np.random.default_rng(seed)
        self._noise = np.zeros((0, 6))
        self._noise_rows: list[tuple[float, ...]] = []
        self._noise_i = 0
        self._offset = [0.0] * 6
        self._d: mujoco.MjData | None = None  # the data whose views below measure reads
        self._sensordata = np.zeros(0)
        self._site_mat = np.zeros(9)

    def start(self, d: mujoco.MjData) -> None:
        """Draw the run's bias, then zero with ``zero_samples`` readings at the current pose."""
        p = self.p
        self.bias = np.concatenate([self._rng.normal(0.0, p.bias_force_sd, 3), self._rng.normal(0.0, p.bias_torque_sd, 3)])
        self._refill_noise()
        self.zero(d, p.zero_samples)

    def zero(self, d: mujoco.MjData, samples: int | None = None) -> np.ndarray:
        """Average ``samples`` readings now and subtract them from the next; returns the bias estimate
        (sensor frame, force then torque), the unloaded handle's expected weight kept out of it."""
        n = samples or self.p.zero_samples
        noise = self._draw_noise(n).mean(axis=0)
        fa, ta = self._fa, self._ta
        raw = np.concatenate([d.sensordata[fa : fa + 3], d.sensordata[ta : ta + 3]])
        self.bias_est = raw + self.bias + noise - (0.0 if self.raw else self.expected_unloaded(d))
        self._offset = (self.bias - self.bias_est).tolist()
        return self.bias_est.copy()

    def expected_unloaded(self, d: mujoco.MjData) -> np.ndarray:
        """Sensor-frame reading of the handle's weight alone (parent-on-handle force, torque at the site)."""
        rot = d.site_xmat[self.ft_site].reshape(3, 3)
        weight = np.array([0.0, 0.0, -_G * self.handle_mass])
        f_w = -weight
        tau_w = -np.cross(rot @ self._r_local, weight)
        return np.concatenate([rot.T @ f_w, rot.T @ tau_w])

    def _refill_noise(self) -> None:
        sd = np.array([self.p.noise_force_sd] * 3 + [self.p.noise_torque_sd] * 3)
        self._noise = self._rng.standard_normal((_NOISE_ROWS, 6)) * sd
        self._noise_rows = list(map(tuple, self._noise.tolist()))  # tuples: untracked by the garbage collector
        self._noise_i = 0

    def _draw_noise(self, n: int) -> np.ndarray:
        out = np.empty((n, 6))
        k = 0
        while k < n:
            if self._noise_i >= self._noise.shape[0]:
                self._refill_noise()
            take = min(n - k, self._noise.shape[0] - self._noise_i)
            out[k : k + take] = self._noise[self._noise_i : self._noise_i + take]
            self._noise_i += take
            k += take
        return out

    def measure(self, d: mujoco.MjData) -> None:
        """The reading of this period as the operator's wrench at the grip point, base frame.

        The sensor gives the force/torque of the object on the handle (sensor frame, about the
        sensor site); statics of the handle body give the operator's part:
        ``F_op = -R f - m_h g`` and ``tau_op = -R tau + r x (R f)`` with ``r`` from sensor to grip.
        Scalar arithmetic: numpy on 3-vectors costs ~1 µs a call (``bench/bench_sim.py``
        times the numpy variant).

        With ``raw`` the reading is what a real wrist sensor reports, rotated to the base frame:
        ``(-R f, -R tau)`` about the sensor origin, the handle's gravity included (zeroed at the
        start pose like a user zeroes it), for the payload model to remove.
        """
        if self._noise_i >= len(self._noise_rows):
            self._refill_noise()
        n = self._noise_rows[self._noise_i]
        self._noise_i += 1
        if d is not self._d:  # persistent views of d's arrays (a property read costs as much as the tolist)
            self._d, self._sensordata, self._site_mat = d, d.sensordata, d.site_xmat[self.ft_site]
        fa, ta = self._fa, self._ta
        s = self._sensordata.tolist()
        o = self._offset
        fx, fy, fz = s[fa] + o[0] + n[0], s[fa + 1] + o[1] + n[1], s[fa + 2] + o[2] + n[2]
        tx, ty, tz = s[ta] + o[3] + n[3], s[ta + 1] + o[4] + n[4], s[ta + 2] + o[5] + n[5]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._site_mat.tolist()
        px = r00 * fx + r01 * fy + r02 * fz
        py = r10 * fx + r11 * fy + r12 * fz
        pz = r20 * fx + r21 * fy + r22 * fz
        qx = r00 * tx + r01 * ty + r02 * tz
        qy = r10 * tx + r11 * ty + r12 * tz
        qz = r20 * tx + r21 * ty + r22 * tz
        if self.raw:
            self.wrench[:] = (-px, -py, -pz, -qx, -qy, -qz)
            return
        lx, ly, lz = self._r_local_t
        rx = r00 * lx + r01 * ly + r02 * lz
        ry = r10 * lx + r11 * ly + r12 * lz
        rz = r20 * lx + r21 * ly + r22 * lz
        self.wrench[:] = (
            -px,
            -py,
            -pz + _G * self.handle_mass,
            -qx + ry * pz - rz * py,
            -qy + rz * px - rx * pz,
            -qz + rx * py - ry * px,
        )
