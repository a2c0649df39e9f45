"""HandNet (seed 002, Sec. III-B, Fig. 3): convolutional input layers in front of OptiNet's LSTM.

Fig. 3: "HandNet has additional input convolutional layers combined with group normalization,
non-linear and max-pooling layers"; input frames 160 × 120 × 4 (RGB-D), m = 4 outputs. Ours:

``frame (4, 120, 160)`` → 3 × [conv 3 × 3 (first 5 × 5, stride 2) → GroupNorm → ReLU → max-pool 2]
→ flatten → fully connected + ReLU → dropout → LSTM → fully connected → softmax (Eq. 3) after every
frame. Channel counts (8, 16, 32), 128 features, 128 LSTM units and dropout 0.2 are our choice
(Fig. 3 gives layer types only), sized so the default training fits 30 min on 2 CPU cores and a
frame costs a few ms; all are stored in the model file. Loss, optimiser and early stop are
OptiNet's (``train``: Eqs. 4-6, RMSprop 1e-4, batch 20, 40 epochs patience).

Streaming (:class:`HandNetStream`): like OptiNet's stream (``stream.py``) the model keeps a bank
of ``stride`` LSTM states so a 30 Hz camera feeds a network trained on every k-th frame; each
frame costs one CNN pass and one LSTM cell step.

This module imports torch at load time: import it only inside functions (see ``require_torch``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from hrc_cli.intent.lstm.augment import INPUT_SIZE, resize_frames
from hrc_cli.intent.lstm.model import read_model_file, restore_model, write_model_file

FORMAT = "hrc-handnet"


@dataclass(frozen=True)
class HandNetConfig:
    """Layer sizes of HandNet and the input/output sizes it was built for."""

    n_classes: int = 4
    channels: tuple[int, ...] = (16, 32)
    patch: int = 4
    groups: int = 4
    fc: int = 128
    hidden: int = 128
    dropout: float = 0.2
    width: int = INPUT_SIZE[0]
    height: int = INPUT_SIZE[1]


class HandNet(nn.Module):
    """``forward(x (B, T, 4, H, W)) -> u (B, T, m)``; :meth:`probabilities` applies Eq. (3)."""

    def __init__(self, cfg: HandNetConfig) -> None:
        super().__init__()
        self.cfg = cfg
        layers: list[nn.Module] = []
        c_in = 4
        h, w = cfg.height, cfg.width
        for i, c in enumerate(cfg.channels):
            # first layer: a 4 x 4 stride-4 convolution (non-overlapping patches: cheap on a CPU)
            k, s, pad = (cfg.patch, cfg.patch, 0) if i == 0 else (3, 1, 1)
            layers += [nn.Conv2d(c_in, c, k, stride=s, padding=pad), nn.GroupNorm(min(cfg.groups, c), c),
                       nn.ReLU(), nn.MaxPool2d(2)]
            h, w = (h + 2 * pad - k) // s + 1, (w + 2 * pad - k) // s + 1
            h, w = h // 2, w // 2
            c_in = c
        self.conv = nn.Sequential(*layers)
        self.n_flat = c_in * h * w
        self.fc_in = nn.Linear(self.n_flat, cfg.fc)
        self.drop = nn.Dropout(cfg.dropout)
        self.lstm = nn.LSTM(cfg.fc, cfg.hidden, batch_first=True)
        self.fc_out = nn.Linear(cfg.hidden, cfg.n_classes)

    def features(self, frames: torch.Tensor) -> torch.Tensor:
        """Frames (N, 4, H, W) → LSTM inputs (N, fc): the convolutional part of Fig. 3."""
        z = self.conv(frames)
        return self.drop(torch.relu(self.fc_in(z.flatten(1))))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, t = x.shape[:2]
        f = self.features(x.reshape(b * t, *x.shape[2:])).reshape(b, t, -1)
        out, _ = self.lstm(f)
        return self.fc_out(out)

    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """Softmax over the scores after every frame, Eq. (3)."""
        return torch.softmax(self.forward(x), dim=-1)


def save_model(path: Path, model: HandNet, extra: dict[str, Any]) -> Path:
    """Versioned model file: format ``hrc-handnet``, config, weights and ``extra``."""
    cfg = asdict(model.cfg)
    cfg["channels"] = list(cfg["channels"])
    return write_model_file(path, FORMAT, cfg, model, extra)


def model_format(path: Path) -> str:
    """``hrc-handnet`` or ``hrc-optinet`` (or whatever the file says); InputError if unreadable."""
    return str(read_model_file(path).get("format", ""))


def load_model(path: Path) -> tuple[HandNet, dict[str, Any]]:
    """Read a HandNet model file written by :func:`save_model`; one clear line for anything else."""
    payload = read_model_file(path, FORMAT, "hrc HandNet")
    return restore_model(path, payload, lambda cfg: HandNet(HandNetConfig(**{**cfg, "channels": tuple(cfg["channels"])})),
                         "HandNet")


class HandNetStream:
    """Per-frame streaming inference: ``update(rgb (H, W, 3) uint8, depth (H, W) m) -> p (m,)``.

    A bank of ``stride`` LSTM states (see ``stream.py``): frame i advances state i mod k, which has
    then seen frames i mod k, i mod k + k, …, i — a stride-k video as in training (Sec. IV-B).
    """

    def __init__(self, model: HandNet, stride: int = 7, threads: int | None = 1) -> None:
        if threads:
            torch.set_num_threads(int(threads))
        self.model = model.eval()
        self.stride = max(1, int(stride))
        self.n_classes = model.cfg.n_classes
        self.reset()

    @classmethod
    def from_file(cls, path: Path, stride: int | None = None) -> tuple[HandNetStream, dict[str, Any]]:
        model, extra = load_model(path)
        return cls(model, stride=stride or int(extra.get("test_stride", 7))), extra

    def reset(self) -> None:
        """Forget the motion: every LSTM state back to zero."""
        h = self.model.cfg.hidden
        self.h = torch.zeros(1, self.stride, h)
        self.c = torch.zeros(1, self.stride, h)
        self.count = 0
        self.p = np.full(self.n_classes, 1.0 / self.n_classes)

    def update(self, rgb: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """Advance with one RGB-D frame; returns the slot probabilities after it (Eq. 3)."""
        from hrc_cli.intent.lstm.augment import to_tensor

        j = self.count % self.stride
        x = resize_frames(to_tensor(rgb[None], depth_m[None]), (self.model.cfg.width, self.model.cfg.height))
        with torch.no_grad():
            f = self.model.features(x)[:, None, :]
            out, (h, c) = self.model.lstm(f, (self.h[:, j : j + 1].contiguous(), self.c[:, j : j + 1].contiguous()))
            self.h[:, j], self.c[:, j] = h[:, 0], c[:, 0]
            u = self.model.fc_out(out[0, 0])
            self.p = torch.softmax(u, dim=-1).numpy().astype(float)
        self.count += 1
        return self.p

    @property
    def prediction(self) -> int:
        """The most probable slot, 1-based."""
        return int(np.argmax(self.p)) + 1
