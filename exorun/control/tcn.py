"""Hip-moment estimator: a temporal convolutional network after Molinaro et al. (the public
reference: kernel 4, 5 blocks × 50 channels, dilation 2^i, 187-sample window at 200 Hz,
14 inputs per side, left side mirrored and run as a second batch element).

`TCN` is the torch model (training, full-window inference). `StreamingTCN` computes one
new output per control tick from cached activations — the same arithmetic over the same
weights, O(layers) instead of O(window) — and must equal the full window (tested ≤ 1e-5).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

# The left leg's sensors are mounted mirrored: their lateral axes (acc y, gyro x and y of the thigh
# and pelvis) change sign. The controller multiplies the left inputs by this to see a right leg.
MIRROR_SIGNS = np.array([1, -1, 1, -1, -1, 1, 1, -1, 1, -1, -1, 1, 1, 1], dtype=np.float64)


@dataclass(frozen=True)
class TCNConfig:
    n_inputs: int = 14
    channels: int = 50
    blocks: int = 5
    kernel: int = 4
    convs_per_block: int = 2

    @property
    def receptive_field(self) -> int:
        return 1 + self.convs_per_block * (self.kernel - 1) * (2**self.blocks - 1)


class CausalConv(nn.Conv1d):
    def __init__(self, c_in: int, c_out: int, kernel: int, dilation: int):
        super().__init__(c_in, c_out, kernel, dilation=dilation)
        self.left_pad = (kernel - 1) * dilation

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(nn.functional.pad(x, (self.left_pad, 0)))


class TemporalBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, kernel: int, dilation: int, convs: int):
        super().__init__()
        self.convs = nn.ModuleList(
            [CausalConv(c_in if i == 0 else c_out, c_out, kernel, dilation) for i in range(convs)]
        )
        self.downsample = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = x
        for conv in self.convs:
            y = torch.relu(conv(y))
        res = x if self.downsample is None else self.downsample(x)
        return torch.relu(y + res)


class TCN(nn.Module):
    def __init__(self, cfg: TCNConfig = TCNConfig()):
        super().__init__()
        self.cfg = cfg
        chans = [cfg.n_inputs] + [cfg.channels] * cfg.blocks
        self.blocks = nn.ModuleList(
            [TemporalBlock(chans[i], chans[i + 1], cfg.kernel, 2**i, cfg.convs_per_block) for i in range(cfg.blocks)]
        )
        self.head = nn.Linear(cfg.channels, 1)
        self.register_buffer("input_mean", torch.zeros(cfg.n_inputs))
        self.register_buffer("input_std", torch.ones(cfg.n_inputs))
        self.register_buffer("output_scale_nm", torch.ones(()))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x: (batch, n_inputs, time) raw inputs → (batch, time) hip moment, N·m."""
        h = (x - self.input_mean[None, :, None]) / self.input_std[None, :, None]
        for block in self.blocks:
            h = block(h)
        return self.head(h.transpose(1, 2)).squeeze(-1) * self.output_scale_nm


def save_tcn(model: TCN, path: str | Path, metadata: dict) -> None:
    torch.save(
        {
            "state_dict": model.state_dict(),
            "config": json.dumps(asdict(model.cfg)),
            "metadata": json.dumps(metadata),
        },
        path,
    )


def load_tcn(path: str | Path) -> tuple[TCN, dict]:
    """Weights + architecture from a file written by `save_tcn` (weights_only: no pickle code)."""
    blob = torch.load(path, map_location="cpu", weights_only=True)
    model = TCN(TCNConfig(**json.loads(blob["config"])))
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model, json.loads(blob["metadata"])


class StreamingTCN:
    """One new estimate per tick for a batch of sides, from per-layer input histories."""

    def __init__(self, model: TCN, batch: int = 2, dtype: type = np.float64):
        self.batch = batch
        sd = {k: v.detach().cpu().numpy().astype(dtype) for k, v in model.state_dict().items()}
        self.mean = sd["input_mean"]
        self.inv_std = 1.0 / sd["input_std"]
        self.out_scale = float(sd["output_scale_nm"])
        self.layers = []  # per block: list of (W2d, b, dilation, history), downsample
        cfg = model.cfg
        for i in range(cfg.blocks):
            convs = []
            for j in range(cfg.convs_per_block):
                w = sd[f"blocks.{i}.convs.{j}.weight"]  # (C_out, C_in, k)
                c_out, c_in, k = w.shape
                d = 2**i
                hist = np.zeros((batch, c_in, (k - 1) * d + 1), dtype=dtype)
                convs.append(
                    (
                        np.ascontiguousarray(w.reshape(c_out, c_in * k).T),
                        sd[f"blocks.{i}.convs.{j}.bias"],
                        d,
                        hist,
                    )
                )
            ds = None
            if f"blocks.{i}.downsample.weight" in sd:
                ds = (
                    np.ascontiguousarray(sd[f"blocks.{i}.downsample.weight"][:, :, 0].T),
                    sd[f"blocks.{i}.downsample.bias"],
                )
            self.layers.append((convs, ds))
        self.head_w = np.ascontiguousarray(sd["head.weight"].T)  # (C, 1)
        self.head_b = sd["head.bias"]

    def reset(self) -> None:
        for convs, _ in self.layers:
            for *_, hist in convs:
                hist.fill(0.0)

    def step(self, x: np.ndarray) -> np.ndarray:
        """x: (batch, n_inputs) raw inputs at this tick → (batch,) hip moment, N·m."""
        h = (x - self.mean) * self.inv_std
        for convs, ds in self.layers:
            block_in = h
            for w2d, b, d, hist in convs:
                hist[:, :, :-1] = hist[:, :, 1:]  # shift one step (short buffers: cheaper than a ring)
                hist[:, :, -1] = h
                taps = hist[:, :, ::d].reshape(self.batch, -1)  # t−(k−1)d … t, kernel order
                h = taps @ w2d
                h += b
                np.maximum(h, 0.0, out=h)
            res = block_in if ds is None else block_in @ ds[0] + ds[1]
            h = np.maximum(h + res, 0.0)
        return (h @ self.head_w)[:, 0] * self.out_scale + self.head_b[0] * self.out_scale


class LowPass:
    """Second-order Butterworth low-pass (bilinear transform, pre-warped), one state per side."""

    def __init__(self, cutoff_hz: float, rate_hz: float, channels: int = 2):
        k = np.tan(np.pi * cutoff_hz / rate_hz)
        q = 1 / np.sqrt(2)
        norm = 1 / (1 + k / q + k * k)
        self.b = np.array([k * k * norm, 2 * k * k * norm, k * k * norm])
        self.a = np.array([2 * (k * k - 1) * norm, (1 - k / q + k * k) * norm])
        self.z = np.zeros((2, channels))

    def step(self, x: np.ndarray) -> np.ndarray:
        """Transposed direct form II."""
        y = self.b[0] * x + self.z[0]
        self.z[0] = self.b[1] * x - self.a[0] * y + self.z[1]
        self.z[1] = self.b[2] * x - self.a[1] * y
        return y
