"""Alignment of a measured cycle to the reference path: which sample belongs to each phase.

Seed 001 Section III, Eq. 22. Three methods, each returning a *fractional* measured index
``kappa_j`` for every reference point ``j`` (so ``sample_at(x, kappa)`` interpolates):

``projection``  the paper's method. Eq. 22 asks for the measured sample whose offset from the
                reference point ``p_l(s_j)`` has no component along the path tangent ``t_p(s_j)``,
                subject to ``k_j >= k_{j-1}`` ("the projected trajectory should never go back").
                The literal rule "stop when the tangential distance stops decreasing" gets stuck
                on noisy dense data (``bench/bench_align.py``), so we use the *crossing test*: advance the
                measured pointer while the next sample is still behind the normal plane of the
                reference point (``g_j(k+1) < 0``, ``g_j(k) = (p_m,k - p_l(s_j)) . t_p(s_j)``) and
                interpolate the crossing between the last sample behind and the first beyond.
                Fig. 2b (the centre of curvature between the two paths): the next plane is already
                crossed by the current sample, its projection would lie behind the previous one,
                and we keep the previous projected point. O(N + M), monotone, and computable
                online sample by sample (:class:`OnlineProjector`); the batch function runs the
                same recursion and gives the same indices.
                The orientation term of Eq. 22 enters through ``rot_weight`` (m/rad): the
                signed distance becomes ``g + rot_weight * (r_m,k - r_l,j) . t_r,j`` with
                rotation vectors in one common chart (a small-rotation approximation of
                ``2 log(q_m * conj(q_l))``). Default 0: position only.
``dtw``         dynamic time warping from ``dtaidistance`` (C library), each reference point
                gets the mean of the measured indices the warping path matches it with.
``phase``       plain same-phase pairing (the paper's "Euclidean average"): the sample at which
                the commanded phase equalled the reference phase.
"""

from __future__ import annotations

import math
from bisect import bisect_left

import numpy as np

from hrc_cli.motion.trajectory import arc_length


def path_tangents(pos: np.ndarray) -> np.ndarray:
    """Unit tangents (N, D) of a sampled path by central differences (zero where it does not move)."""
    pos = np.asarray(pos, dtype=float)
    if pos.shape[0] < 2:
        return np.zeros_like(pos)
    d = np.empty_like(pos)
    d[1:-1] = pos[2:] - pos[:-2]  # central differences (the step is irrelevant: normalised)
    d[0] = pos[1] - pos[0]
    d[-1] = pos[-1] - pos[-2]
    n = np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
    return np.where(n > 1e-15, d / np.maximum(n, 1e-300), 0.0)


def chord_tangents(pos: np.ndarray, chord: float) -> np.ndarray:
    """Unit tangents (N, D) over a chord of at least ``chord`` (m of arc length) centred on each point.

    Robust to sub-chord wiggles of the reference (a demonstration that jitters while leaving the
    groove): central differences there point backwards, and a normal plane that faces back is only
    crossed again at the far end of the measured cycle.
    """
    pos = np.asarray(pos, dtype=float)
    if pos.shape[0] < 2 or chord <= 0.0:
        return path_tangents(pos)
    s = arc_length(pos)
    lo = np.clip(np.searchsorted(s, s - chord / 2, side="right") - 1, 0, pos.shape[0] - 1)
    hi = np.clip(np.searchsorted(s, s + chord / 2, side="left"), 0, pos.shape[0] - 1)
    d = pos[hi] - pos[lo]
    n = np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
    moving = n > 1e-15
    if moving.all():
        return d / n
    return np.where(moving, d / np.maximum(n, 1e-300), path_tangents(pos))


def augment(pos: np.ndarray, rotvec: np.ndarray | None, weight: float) -> np.ndarray:
    """Stack positions (N, 3) with ``weight`` (m/rad) times rotation vectors (N, 3) for Eq. 22's
    orientation term; returns the positions alone when ``weight`` is 0 or there is no orientation."""
    pos = np.asarray(pos, dtype=float)
    if weight <= 0.0 or rotvec is None:
        return pos
    return np.hstack([pos, weight * np.asarray(rotvec, dtype=float)])


def project(
    ref_pos: np.ndarray, meas_pos: np.ndarray, ref_tan: np.ndarray | None = None, max_gap: float | None = None
) -> np.ndarray:
    """Projection alignment with the crossing test (Eq. 22): fractional indices (M,), non-decreasing.

    ``ref_pos`` (M, D) and ``meas_pos`` (N, D) are positions, or :func:`augment`-ed poses; the
    tangents default to :func:`path_tangents` of the reference. ``max_gap`` (m), a guard for the
    learning session: a crossing farther than this from its reference point is not accepted, the
    previous projected point is kept and the pointer stays (the online projector has no guard).
    """
    ref_pos = np.asarray(ref_pos, dtype=float)
    meas_pos = np.asarray(meas_pos, dtype=float)
    if meas_pos.shape[0] == 0 or ref_pos.shape[0] == 0:
        raise ValueError("no samples to align")
    if ref_pos.shape[1] != meas_pos.shape[1]:
        raise ValueError("reference and measured samples must have the same dimension")
    t_ref = path_tangents(ref_pos) if ref_tan is None else np.asarray(ref_tan, dtype=float)
    offs = np.einsum("ij,ij->i", ref_pos, t_ref).tolist()
    gap2 = math.inf if max_gap is None else float(max_gap) ** 2
    if meas_pos.shape[1] == 3:
        step = np.diff(meas_pos, axis=0)
        travel = np.zeros(meas_pos.shape[0])
        np.cumsum(np.sqrt(np.einsum("ij,ij->i", step, step)), out=travel[1:])
        t_len = np.sqrt(np.einsum("ij,ij->i", t_ref, t_ref))
        inv_len = np.divide(1.0, t_len, out=np.zeros_like(t_len), where=t_len > 0.0).tolist()
        xs, ys, zs = (memoryview(col) for col in np.ascontiguousarray(meas_pos.T))
        return np.asarray(_crossing_3d(xs, ys, zs, memoryview(travel), t_ref.tolist(), offs, inv_len,
                                       ref_pos.tolist(), gap2))
    return np.asarray(_crossing_nd(meas_pos.tolist(), t_ref.tolist(), offs, ref_pos.tolist(), gap2))


def _crossing_3d(xs: memoryview, ys: memoryview, zs: memoryview, travel: memoryview, tans: list[list[float]],
                 offs: list[float], inv_len: list[float], refs: list[list[float]], gap2: float) -> list[float]:
    """The crossing recursion for 3-D samples (coordinates ``xs``, ``ys``, ``zs``), with the guard: a
    crossing farther than ``sqrt(gap2)`` from its reference point keeps the previous projected point
    and the pointer where it was.

    An exact skip: ``travel`` is the measured path length up to each sample, and ``|g_j(m) - g_j(k)| <=
    |t_j| (travel_m - travel_k)``, so every sample less than ``-g_j(k) / |t_j|`` of travel beyond the
    pointer is still behind the plane. Where that is more than a few samples' travel, one bisection
    jumps over them instead of testing each: the same indices as the sample-by-sample test, about 2x
    faster on a learning cycle's samples (15 per reference point, most of them where the arm is slow)."""
    out: list[float] = []
    app = out.append
    guarded = gap2 != math.inf
    slack = 1e-9 * (travel[-1] + 1.0)  # m: the cumulative sum's rounding, so that the skip stays exact
    reach = 4.0 * travel[-1] / max(len(travel) - 1, 1)  # m: skip when the plane is 4 mean steps ahead or more
    k = 0
    prev = 0.0
    px, py, pz = xs[0], ys[0], zs[0]
    qx = qy = qz = 0.0
    last = len(travel) - 1
    for (a, b, c), o, il, (rx, ry, rz) in zip(tans, offs, inv_len, refs, strict=True):
        k0, ax, ay, az = k, px, py, pz
        gk = px * a + py * b + pz * c - o
        if gk * il < -reach:
            m = bisect_left(travel, travel[k] - gk * il - slack, k + 1) - 1  # samples k+1 .. m are behind
            if m > k:
                k = m
                px, py, pz = xs[k], ys[k], zs[k]
                gk = px * a + py * b + pz * c - o
        w = 0.0
        while k < last:
            k1 = k + 1
            qx, qy, qz = xs[k1], ys[k1], zs[k1]
            g1 = qx * a + qy * b + qz * c - o
            if g1 >= 0.0:  # the next sample is beyond the plane: interpolate (or hold, Fig. 2b)
                if gk < 0.0:
                    w = gk / (gk - g1)
                break
            k = k1
            px, py, pz = qx, qy, qz
            gk = g1
        kap = k + w
        if guarded:
            dx, dy, dz = px + w * (qx - px) - rx, py + w * (qy - py) - ry, pz + w * (qz - pz) - rz
            if dx * dx + dy * dy + dz * dz > gap2:  # no acceptable crossing near this reference point
                k, kap, px, py, pz = k0, prev, ax, ay, az
        if kap < prev:
            kap = prev
        app(kap)
        prev = kap
    return out


def _crossing_nd(pts: list[list[float]], tans: list[list[float]], offs: list[float], refs: list[list[float]],
                 gap2: float) -> list[float]:
    """:func:`_crossing_3d` for any dimension (augmented poses, Eq. 22's orientation term)."""
    out: list[float] = []
    k = 0
    prev = 0.0
    last = len(pts) - 1
    for t, o, r in zip(tans, offs, refs, strict=True):
        k0 = k
        gk = sum(x * y for x, y in zip(pts[k], t, strict=True)) - o
        cross = pts[k]
        kap = float(k)
        while k < last:
            g1 = sum(x * y for x, y in zip(pts[k + 1], t, strict=True)) - o
            if g1 >= 0.0:
                if gk < 0.0:
                    w = gk / (gk - g1)
                    kap = k + w
                    cross = [x + w * (y - x) for x, y in zip(pts[k], pts[k + 1], strict=True)]
                break
            k += 1
            gk = g1
            cross = pts[k]
            kap = float(k)
        if sum((x - y) ** 2 for x, y in zip(cross, r, strict=True)) > gap2:
            k, kap = k0, prev
        if kap < prev:
            kap = prev
        out.append(kap)
        prev = kap
    return out


class OnlineProjector:
    """Eq. 22 computed during the cycle: feed measured samples one by one, read resolved phases.

    ``update(x)`` costs O(1) amortised (a few microseconds in Python) and returns the reference
    indices resolved by this sample as ``(j, kappa_j)`` pairs; ``finish()`` resolves the rest to the
    last sample. The indices equal those of :func:`project` on the same data.
    """

    def __init__(self, ref_pos: np.ndarray, ref_tan: np.ndarray | None = None) -> None:
        ref_pos = np.asarray(ref_pos, dtype=float)
        tan = path_tangents(ref_pos) if ref_tan is None else np.asarray(ref_tan, dtype=float)
        self._tan = tan.tolist()
        self._off = np.einsum("ij,ij->i", ref_pos, tan).tolist()
        self._m = len(self._off)
        self.j = 0
        self._n = 0
        self._g_prev_x: list[float] | None = None
        self._prev = 0.0
        self.kappa = np.full(self._m, np.nan)

    @property
    def done(self) -> bool:
        return self.j >= self._m

    def update(self, x: np.ndarray | list[float]) -> list[tuple[int, float]]:
        """Add one measured sample (position, or augmented position); resolve the planes it crosses."""
        xs = x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]
        resolved: list[tuple[int, float]] = []
        n = self._n
        self._n += 1
        prev_x = self._g_prev_x
        self._g_prev_x = xs
        if n == 0 or prev_x is None:
            return resolved
        k = n - 1  # the pointer: last sample known to be behind the current plane (or the start)
        tans, offs, m = self._tan, self._off, self._m
        three = len(xs) == 3
        if three:
            a0, a1, a2 = xs
            b0, b1, b2 = prev_x
        while self.j < m:
            t = tans[self.j]
            o = offs[self.j]
            if three:
                g1 = a0 * t[0] + a1 * t[1] + a2 * t[2] - o
            else:
                g1 = sum(a * b for a, b in zip(xs, t, strict=False)) - o
            if g1 < 0.0:
                break  # still behind this plane: wait for more samples
            if three:
                gk = b0 * t[0] + b1 * t[1] + b2 * t[2] - o
            else:
                gk = sum(a * b for a, b in zip(prev_x, t, strict=False)) - o
            kap = k + (-gk) / (g1 - gk) if gk < 0.0 else float(k)
            if kap < self._prev:
                kap = self._prev
            self.kappa[self.j] = kap
            resolved.append((self.j, kap))
            self._prev = kap
            self.j += 1
        return resolved

    def finish(self) -> np.ndarray:
        """Resolve every remaining reference point to the last sample; return all indices (M,)."""
        last = float(max(self._n - 1, 0))
        while self.j < self._m:
            kap = max(last, self._prev)
            self.kappa[self.j] = kap
            self._prev = kap
            self.j += 1
        return self.kappa.copy()


def dtw_align(ref_pos: np.ndarray, meas_pos: np.ndarray, window: int | None = None) -> np.ndarray:
    """DTW alignment (dtaidistance, C): mean matched measured index per reference point (M,)."""
    from dtaidistance import dtw_ndim

    a = np.ascontiguousarray(ref_pos, dtype=np.float64)
    b = np.ascontiguousarray(meas_pos, dtype=np.float64)
    kwargs = {"use_c": True}
    if window is not None:
        kwargs["window"] = int(window)
    path = np.asarray(dtw_ndim.warping_path(a, b, **kwargs), dtype=float)
    ref_idx = path[:, 0].astype(int)
    sums = np.bincount(ref_idx, weights=path[:, 1], minlength=a.shape[0])
    counts = np.bincount(ref_idx, minlength=a.shape[0])
    return sums / np.maximum(counts, 1)


def phase_align(ref_phase: np.ndarray, meas_phase: np.ndarray) -> np.ndarray:
    """Same-phase pairing: the first (interpolated) sample at which the measured phase reached s_j."""
    ref_phase = np.asarray(ref_phase, dtype=float)
    mp = np.minimum.accumulate(np.asarray(meas_phase, dtype=float))  # phase never increases
    n = mp.size
    # first index where mp <= s_j; mp is non-increasing, so search on -mp (non-decreasing)
    k = np.searchsorted(-mp, -ref_phase, side="left")
    k = np.clip(k, 0, n - 1)
    km = np.maximum(k - 1, 0)
    denom = mp[km] - mp[k]
    frac = np.where(denom > 1e-15, (mp[km] - ref_phase) / np.where(denom > 1e-15, denom, 1.0), 1.0)
    frac = np.clip(frac, 0.0, 1.0)
    out = np.where(k > 0, km + frac, 0.0)
    return np.maximum.accumulate(out)


def sample_at(values: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Rows of ``values`` (N, ...) linearly interpolated at fractional indices (M,)."""
    values = np.asarray(values, dtype=float)
    index = np.clip(np.asarray(index, dtype=float), 0.0, values.shape[0] - 1)
    lo = np.floor(index).astype(int)
    hi = np.minimum(lo + 1, values.shape[0] - 1)
    f = (index - lo).reshape(-1, *([1] * (values.ndim - 1)))
    return values[lo] * (1.0 - f) + values[hi] * f
