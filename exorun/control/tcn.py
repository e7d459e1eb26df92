"""Hip-moment estimator: a temporal convolutional network after Molinaro et al. (the public
reference: kernel 4, 5 blocks × 50 channels, dilation 2^i, 187-sample window at 200 Hz,
14 inputs per side, left side mirrored and run as a second batch element).

`TCN` is the torch model (training, full-window inference; `exorun.control.tcn_torch`, imported
only when one of its names is asked for: torch costs ≈ 2 s to import). `StreamingTCN` computes
one new output per control tick from cached activations — the same arithmetic over the same
weights, O(layers) instead of O(window) — and must equal the full window (tested ≤ 1e-5 in
float64, ≤ 1e-4 in float32). It runs on numpy alone: `StreamingTCN.from_state` over
`load_tcn_arrays` needs no torch at all.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from exorun.control.tcn_file import TCNConfig, expected_shapes, load_tcn_arrays

if TYPE_CHECKING:
    from exorun.control.tcn_torch import TCN, CausalConv, TemporalBlock, load_tcn, save_tcn

__all__ = [
    "MIRROR_SIGNS",
    "TCN",
    "CausalConv",
    "LowPass",
    "StreamingTCN",
    "TCNConfig",
    "TemporalBlock",
    "expected_shapes",
    "load_tcn",
    "load_tcn_arrays",
    "save_tcn",
]

# The left leg's sensors are mounted mirrored: their lateral axes (acc y, gyro x and y of the thigh
# and pelvis) change sign. The controller multiplies the left inputs by this to see a right leg.
MIRROR_SIGNS = np.array([1, -1, 1, -1, -1, 1, 1, -1, 1, -1, -1, 1, 1, 1], dtype=np.float64)

_TORCH_NAMES = frozenset({"TCN", "CausalConv", "TemporalBlock", "load_tcn", "save_tcn"})


def __getattr__(name: str) -> Any:
    """The torch model and its file functions, imported on first use (keeps torch off the
    controller's import path)."""
    if name in _TORCH_NAMES:
        from exorun.control import tcn_torch

        return getattr(tcn_torch, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class StreamingTCN:
    """One new estimate per tick for a batch of sides, from per-layer input histories.

    Each conv's inputs live in a ring (time, batch, channel) of `RING` slots plus the conv's
    history, so a tick writes one row instead of shifting the history, and every view a tick
    needs is built once per ring position: `step` allocates nothing but its result (nothing
    with `out=`). The taps, weights and bias keep the layout and order of the earlier
    shifting implementation, so float64 outputs are bit for bit what they were (and the
    `hardware=mock` records with them); float32 is the same code in another dtype.
    Float64 stays the default: the per-call overhead, not the arithmetic, dominates here."""

    RING = 64  # ticks between the (amortised) copies of each history to the ring's front

    def __init__(self, model: Any, batch: int = 2, dtype: type | np.dtype = np.float64):
        """From the torch model `model` (its state_dict, as numpy)."""
        state = {k: v.detach().cpu().numpy() for k, v in model.state_dict().items()}
        self._build(state, model.cfg, batch, np.dtype(dtype))

    @classmethod
    def from_state(
        cls, state: dict[str, np.ndarray], config: TCNConfig, batch: int = 2, dtype: type | np.dtype = np.float64
    ) -> StreamingTCN:
        """From a numpy state_dict (`load_tcn_arrays`): no torch involved."""
        self = cls.__new__(cls)
        self._build(state, config, batch, np.dtype(dtype))
        return self

    def _build(self, state: dict[str, np.ndarray], cfg: TCNConfig, batch: int, dtype: np.dtype) -> None:
        def sd(key: str) -> np.ndarray:
            return np.asarray(state[key]).astype(dtype)

        self.state, self.config, self.batch, self.dtype = state, cfg, batch, dtype
        self.mean = sd("input_mean")
        self.inv_std = 1.0 / sd("input_std")
        self.out_scale = float(state["output_scale_nm"])
        self.head_w = np.ascontiguousarray(sd("head.weight").T)  # (C, 1)
        self.head_b = sd("head.bias")
        self._bias_out = self.head_b[0] * self.out_scale  # in `dtype`, as the head computes it
        k = cfg.kernel
        chans = [cfg.n_inputs] + [cfg.channels] * cfg.blocks
        self.ring = max(self.RING, (k - 1) * 2 ** (cfg.blocks - 1))  # ≥ the longest history
        self._buffers: list[tuple[np.ndarray, int]] = []  # (ring buffer, history length) per conv
        blocks = []
        for i in range(cfg.blocks):
            d, length = 2**i, (k - 1) * 2**i + 1
            convs = []
            for j in range(cfg.convs_per_block):
                c_in = chans[i] if j == 0 else cfg.channels
                w = sd(f"blocks.{i}.convs.{j}.weight")  # (C_out, C_in, k)
                # Rows channel-major, tap-minor (t−(k−1)d … t): the shifting version's layout, its sums.
                w2d = np.ascontiguousarray(w.reshape(w.shape[0], c_in * k).T)
                buf = np.zeros((length - 1 + self.ring, batch, c_in), dtype)
                taps = np.zeros((batch, c_in * k), dtype)
                convs.append((buf, taps, w2d, sd(f"blocks.{i}.convs.{j}.bias")))
                self._buffers.append((buf, length))
            ds = None
            if f"blocks.{i}.downsample.weight" in state:
                wd = np.ascontiguousarray(sd(f"blocks.{i}.downsample.weight")[:, :, 0].T)
                ds = (wd, sd(f"blocks.{i}.downsample.bias"))
            blocks.append((d, length, convs, ds))
        self._h = np.zeros((batch, cfg.channels), dtype)  # the last block's output
        self._tmp = np.zeros((batch, cfg.channels), dtype)  # a block's last conv, before the residual
        self._res = np.zeros((batch, cfg.channels), dtype)  # a downsampled residual
        self._head = np.zeros((batch, 1), dtype)
        self._head_flat = self._head[:, 0]
        self._plans = [self._plan(blocks, q) for q in range(self.ring)]
        self._q = 0

    def _plan(self, blocks: list, q: int) -> tuple[np.ndarray, list]:
        """Every view one tick at ring position q works on: (the first input row, per block
        (convs: (window, taps as (batch, C_in, k), taps, weights, bias, output row), block input
        row, downsample (weights, bias) or None, block output row))."""
        plan = []
        for i, (d, length, convs, ds) in enumerate(blocks):
            stages = []
            for j, (buf, taps, w2d, bias) in enumerate(convs):
                if j + 1 < len(convs):
                    nxt_buf, nxt_len = convs[j + 1][0], length
                    out = nxt_buf[q + nxt_len - 1]
                else:
                    out = self._tmp
                window = buf[q : q + length : d].transpose(1, 2, 0)  # (batch, C_in, k)
                taps3 = taps.reshape(self.batch, buf.shape[2], -1)
                stages.append((window, taps3, taps, w2d, bias, out))
            block_in = convs[0][0][q + length - 1]
            if i + 1 < len(blocks):
                _, nlen, nconvs, _ = blocks[i + 1]
                block_out = nconvs[0][0][q + nlen - 1]
            else:
                block_out = self._h
            plan.append((stages, block_in, ds, block_out))
        first = blocks[0][2][0][0][q + blocks[0][1] - 1]
        return first, plan

    def reset(self) -> None:
        for buf, _ in self._buffers:
            buf.fill(0.0)
        self._q = 0

    def step(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """x: (batch, n_inputs) raw inputs at this tick → (batch,) hip moment, N·m (into `out`
        when given, else a new array)."""
        first, plan = self._plans[self._q]
        copyto, dot, maximum, add = np.copyto, np.dot, np.maximum, np.add
        np.subtract(x, self.mean, out=first)
        np.multiply(first, self.inv_std, out=first)
        for stages, block_in, ds, block_out in plan:
            for window, taps3, taps, w2d, bias, row in stages:
                copyto(taps3, window)
                dot(taps, w2d, out=row)
                add(row, bias, out=row)
                maximum(row, 0.0, out=row)
            if ds is None:
                add(self._tmp, block_in, out=block_out)
            else:
                dot(block_in, ds[0], out=self._res)
                add(self._res, ds[1], out=self._res)
                add(self._tmp, self._res, out=block_out)
            maximum(block_out, 0.0, out=block_out)
        dot(self._h, self.head_w, out=self._head)
        if out is None:
            out = np.empty(self.batch, self.dtype)
        np.multiply(self._head_flat, self.out_scale, out=out)
        np.add(out, self._bias_out, out=out)
        self._q += 1
        if self._q == self.ring:  # the ring is full: each history moves to its front
            for buf, length in self._buffers:
                buf[: length - 1] = buf[self.ring : self.ring + length - 1]
            self._q = 0
        return out


class LowPass:
    """Second-order Butterworth low-pass (bilinear transform, pre-warped), one state per side."""

    def __init__(self, cutoff_hz: float, rate_hz: float, channels: int = 2):
        k = np.tan(np.pi * cutoff_hz / rate_hz)
        q = 1 / np.sqrt(2)
        norm = 1 / (1 + k / q + k * k)
        self.b = np.array([k * k * norm, 2 * k * k * norm, k * k * norm])
        self.a = np.array([2 * (k * k - 1) * norm, (1 - k / q + k * k) * norm])
        self.z = np.zeros((2, channels))
        # The coefficients as numpy float64 scalars (not Python floats: those would let a float32
        # input stay float32) and scratch rows, so a step allocates only its result.
        self._b0, self._b1, self._b2 = self.b
        self._a0, self._a1 = self.a
        self._t = np.zeros(channels)
        self._u = np.zeros(channels)

    def step(self, x: np.ndarray) -> np.ndarray:
        """Transposed direct form II (each line's arithmetic in the order of the formula)."""
        z0, z1, t, u = self.z[0], self.z[1], self._t, self._u
        y = np.multiply(self._b0, x)  # y = b0·x + z0
        y += z0
        np.multiply(self._b1, x, out=t)  # z0 = b1·x − a0·y + z1
        np.multiply(self._a0, y, out=u)
        np.subtract(t, u, out=t)
        np.add(t, z1, out=z0)
        np.multiply(self._b2, x, out=z1)  # z1 = b2·x − a1·y
        np.multiply(self._a1, y, out=u)
        np.subtract(z1, u, out=z1)
        return y
