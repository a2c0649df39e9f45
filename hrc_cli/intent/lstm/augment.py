"""The paper's data processing for RGB-D videos (seed 002, Sec. IV-B), for HandNet.

A video is a float32 torch tensor ``(T, 4, H, W)``: RGB in [0, 1] and depth in m divided by
:data:`DEPTH_SCALE` (so ~[0, 1] over the table). How we read Sec. IV-B:

- **Temporal randomisation** — the same as OptiNet's (``train.random_subsample``): every k-th
  frame, k ∈ [4, 16] and offset ∈ [0, k) random (:func:`temporal_indices`).
- **Medium randomisation** (most training videos): a small rotation (±``rot_deg``), contrast,
  saturation and hue changes, brightness, Gaussian noise — one draw per video, applied to every
  frame of it (a camera does not change its colour balance from frame to frame), the noise fresh
  per frame. Rotation also moves the depth channel; colour changes touch RGB only; noise both.
- **Heavy randomisation** (a ``heavy_fraction`` of training videos, 0.3): medium plus a random
  crop of 75-100 % of the image resized back to the full size, a random perspective warp (corners
  moved by up to ``perspective`` of the size) and stronger noise.
- **Minimal variation** (validation): brightness ±3 % and noise σ = 0.005 only.
- **Test**: every 7th frame, no randomisation (:func:`test_indices`).
- **Resize**: frames larger than 160 × 120 (e.g. the D435's 640 × 480) are area-averaged down to
  160 × 120 (:func:`resize_frames`); smaller sizes are rejected by the model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

INPUT_SIZE = (160, 120)  # width, height (Fig. 3: 160 x 120 x 4)
DEPTH_SCALE = 3.0  # m: depth channel = depth_m / DEPTH_SCALE
MODES = ("none", "minimal", "medium", "heavy")


@dataclass(frozen=True)
class AugmentParams:
    """Amplitudes of the Sec. IV-B randomisations (our choice; the paper names only the kinds)."""

    rot_deg: float = 5.0
    contrast: float = 0.25
    saturation: float = 0.3
    hue_deg: float = 12.0
    brightness: float = 0.12
    noise: float = 0.02
    crop_min: float = 0.75
    perspective: float = 0.08
    heavy_noise: float = 0.04
    heavy_fraction: float = 0.3


def to_tensor(rgb: np.ndarray, depth_m: np.ndarray) -> torch.Tensor:
    """RGB (T, H, W, 3) uint8 + depth (T, H, W) m → float32 video (T, 4, H, W) as the network reads it."""
    x = np.empty((rgb.shape[0], 4, rgb.shape[1], rgb.shape[2]), dtype=np.float32)
    x[:, :3] = np.moveaxis(rgb, -1, 1).astype(np.float32) * (1.0 / 255.0)
    x[:, 3] = np.asarray(depth_m, dtype=np.float32) * (1.0 / DEPTH_SCALE)
    return torch.from_numpy(x)


def resize_frames(x: torch.Tensor, size: tuple[int, int] = INPUT_SIZE) -> torch.Tensor:
    """Area-average (T, C, H, W) frames down to ``size`` = (W, H) when they are larger (640 × 480 → 160 × 120)."""
    w, h = size
    if x.shape[-1] == w and x.shape[-2] == h:
        return x
    if x.shape[-1] < w or x.shape[-2] < h:
        raise ValueError(f"frames of {x.shape[-1]} x {x.shape[-2]} are smaller than the input size {w} x {h}")
    return F.interpolate(x, size=(h, w), mode="area")


def temporal_indices(n: int, rng: np.random.Generator, k_min: int = 4, k_max: int = 16) -> np.ndarray:
    """Every k-th frame, k ∈ [k_min, k_max], offset ∈ [0, k) random; at least 2 frames (Sec. IV-B)."""
    k = max(1, min(int(rng.integers(k_min, k_max + 1)), n - 1))
    off = int(rng.integers(0, k))
    idx = np.arange(off, n, k)
    return idx if idx.size >= 2 else np.arange(0, n, k)


def test_indices(n: int, stride: int = 7) -> np.ndarray:
    """Every ``stride``-th frame from the first (test subsampling, Sec. IV-B)."""
    return np.arange(0, n, max(1, int(stride)))


def _hue_matrix(deg: float) -> torch.Tensor:
    """RGB → RGB rotation of the hue by ``deg`` about the grey axis (YIQ rotation)."""
    a = np.deg2rad(deg)
    to_yiq = np.array([[0.299, 0.587, 0.114], [0.596, -0.274, -0.322], [0.211, -0.523, 0.312]])
    rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    return torch.as_tensor(np.linalg.inv(to_yiq) @ rot @ to_yiq, dtype=torch.float32)


def _colour(x: torch.Tensor, rng: np.random.Generator, p: AugmentParams) -> torch.Tensor:
    rgb = x[:, :3]
    c = 1.0 + rng.uniform(-p.contrast, p.contrast)
    mean = rgb.mean(dim=(1, 2, 3), keepdim=True)
    rgb = (rgb - mean) * c + mean
    s = 1.0 + rng.uniform(-p.saturation, p.saturation)
    grey = (0.299 * rgb[:, 0:1] + 0.587 * rgb[:, 1:2] + 0.114 * rgb[:, 2:3])
    rgb = (rgb - grey) * s + grey
    m = _hue_matrix(rng.uniform(-p.hue_deg, p.hue_deg))
    rgb = torch.einsum("ij,tjhw->tihw", m, rgb)
    rgb = rgb + rng.uniform(-p.brightness, p.brightness)
    return torch.cat([rgb.clamp(0.0, 1.0), x[:, 3:]], dim=1)


def _warp(x: torch.Tensor, theta: np.ndarray) -> torch.Tensor:
    """Apply a 3 × 3 homography in normalised coordinates (output → input) to every frame."""
    t, _, h, w = x.shape
    ys, xs = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
    pts = torch.stack([xs, ys, torch.ones_like(xs)], dim=-1) @ torch.as_tensor(theta.T, dtype=torch.float32)
    grid = (pts[..., :2] / pts[..., 2:3].clamp(min=1e-6)).expand(t, h, w, 2)
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=True)


def _homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """3 × 3 H with H @ [src, 1] ∝ [dst, 1] for four point pairs (DLT)."""
    a = []
    for (x, y), (u, v) in zip(src, dst, strict=True):
        a.append([x, y, 1, 0, 0, 0, -u * x, -u * y, -u])
        a.append([0, 0, 0, x, y, 1, -v * x, -v * y, -v])
    _, _, vt = np.linalg.svd(np.asarray(a))
    return vt[-1].reshape(3, 3) / vt[-1, -1]


def _geometry(rng: np.random.Generator, p: AugmentParams, heavy: bool) -> np.ndarray:
    a = np.deg2rad(rng.uniform(-p.rot_deg, p.rot_deg))
    m = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    if heavy:
        s = rng.uniform(p.crop_min, 1.0)  # crop of s × the size, anywhere inside, resized to the full size
        cx, cy = rng.uniform(-(1 - s), 1 - s, 2)
        crop = np.array([[s, 0.0, cx], [0.0, s, cy], [0.0, 0.0, 1.0]])
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
        moved = corners + rng.uniform(-2 * p.perspective, 2 * p.perspective, corners.shape)
        m = crop @ _homography(corners, moved) @ m
    return m


def augment(x: torch.Tensor, mode: str, rng: np.random.Generator, p: AugmentParams | None = None) -> torch.Tensor:
    """One video (T, 4, H, W) randomised as ``mode``: none | minimal | medium | heavy (see module doc)."""
    p = p or AugmentParams()
    if mode == "none":
        return x
    if mode == "minimal":
        out = x.clone()
        out[:, :3] = (out[:, :3] + rng.uniform(-0.03, 0.03)).clamp(0.0, 1.0)
        return out + 0.005 * torch.from_numpy(rng.standard_normal(x.shape).astype(np.float32))
    if mode not in ("medium", "heavy"):
        raise ValueError(f"augmentation mode {mode!r} not in {MODES}")
    heavy = mode == "heavy"
    out = _warp(x, _geometry(rng, p, heavy))
    out = _colour(out, rng, p)
    sigma = p.heavy_noise if heavy else p.noise
    return out + sigma * torch.from_numpy(rng.standard_normal(x.shape).astype(np.float32))


def training_mode(rng: np.random.Generator, p: AugmentParams | None = None) -> str:
    """medium for most training videos, heavy for a ``heavy_fraction`` of them (Sec. IV-B)."""
    p = p or AugmentParams()
    return "heavy" if rng.uniform() < p.heavy_fraction else "medium"


def describe(p: AugmentParams | None = None) -> dict[str, Any]:
    """The augmentation settings as a plain dict (stored in the model file)."""
    from dataclasses import asdict

    return asdict(p or AugmentParams())
