"""Sec. IV-B augmentation for HandNet: shapes, value ranges, strides, resize, determinism."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from hrc_cli.intent.lstm import augment as A  # noqa: E402


def _video(t: int = 6, h: int = 120, w: int = 160) -> torch.Tensor:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (t, h, w, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 2.5, (t, h, w)).astype(np.float32)
    return A.to_tensor(rgb, depth)


def test_to_tensor_channels_and_scale():
    rgb = np.full((2, 120, 160, 3), 255, np.uint8)
    depth = np.full((2, 120, 160), 1.5, np.float32)
    x = A.to_tensor(rgb, depth)
    assert x.shape == (2, 4, 120, 160) and x.dtype == torch.float32
    assert torch.allclose(x[:, :3], torch.ones(1)) and torch.allclose(x[:, 3], torch.tensor(1.5 / A.DEPTH_SCALE))


@pytest.mark.parametrize("mode", A.MODES)
def test_modes_keep_shape_and_range(mode):
    x = _video()
    y = A.augment(x, mode, np.random.default_rng(1))
    assert y.shape == x.shape and y.dtype == torch.float32
    assert torch.isfinite(y).all()
    # colour stays within [0, 1] up to the added noise (<= 6 sigma of the heavy noise)
    assert float(y[:, :3].min()) > -0.3 and float(y[:, :3].max()) < 1.3
    if mode == "none":
        assert torch.equal(y, x)
    else:
        assert not torch.equal(y, x)


def test_heavy_changes_more_than_minimal():
    x = _video()
    d_min = float((A.augment(x, "minimal", np.random.default_rng(2)) - x).abs().mean())
    d_heavy = float((A.augment(x, "heavy", np.random.default_rng(2)) - x).abs().mean())
    assert d_heavy > 3 * d_min


def test_same_rng_same_result():
    x = _video()
    a = A.augment(x, "heavy", np.random.default_rng(5))
    b = A.augment(x, "heavy", np.random.default_rng(5))
    assert torch.equal(a, b)


def test_geometry_is_shared_by_all_frames_and_moves_depth():
    x = _video(t=1).repeat(3, 1, 1, 1)  # three identical frames
    y = A.augment(x, "medium", np.random.default_rng(3), A.AugmentParams(noise=0.0))
    assert torch.allclose(y[0], y[1]) and torch.allclose(y[1], y[2])
    assert not torch.allclose(y[:, 3], x[:, 3])  # rotation moved the depth channel too


def test_unknown_mode():
    with pytest.raises(ValueError, match="not in"):
        A.augment(_video(), "extreme", np.random.default_rng(0))


def test_temporal_indices_strides_4_to_16():
    rng = np.random.default_rng(0)
    strides = set()
    for _ in range(400):
        idx = A.temporal_indices(70, rng)
        d = np.diff(idx)
        assert idx.size >= 2 and idx[0] < d[0] and np.all(d == d[0])
        strides.add(int(d[0]))
    assert strides == set(range(4, 17))
    assert A.temporal_indices(3, rng).size >= 2


def test_test_indices_every_7th():
    assert A.test_indices(30).tolist() == [0, 7, 14, 21, 28]


def test_resize_640x480_to_160x120():
    x = torch.rand(2, 4, 480, 640)
    y = A.resize_frames(x)
    assert y.shape == (2, 4, 120, 160)
    assert torch.allclose(y[0, 0, 0, 0], x[0, 0, :4, :4].mean())
    assert A.resize_frames(y) is y
    with pytest.raises(ValueError, match="smaller"):
        A.resize_frames(torch.rand(1, 4, 60, 80))


def test_training_mode_mix():
    rng = np.random.default_rng(0)
    modes = [A.training_mode(rng) for _ in range(2000)]
    heavy = modes.count("heavy") / len(modes)
    assert 0.25 < heavy < 0.35 and set(modes) == {"medium", "heavy"}
