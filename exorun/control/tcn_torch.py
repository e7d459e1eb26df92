"""The torch side of the hip-moment TCN (`exorun.control.tcn`): the model for training and
full-window inference, and its weights files. Imported only by those who need torch; the
controller itself runs on numpy (`StreamingTCN.from_state` over `load_tcn_arrays`)."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import torch
from torch import nn

from exorun.control.tcn_file import TCNConfig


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


DEFAULT_CONFIG = TCNConfig()  # the reference architecture


class TCN(nn.Module):
    def __init__(self, cfg: TCNConfig = DEFAULT_CONFIG):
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
