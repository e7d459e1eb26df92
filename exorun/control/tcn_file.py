"""The TCN's architecture (`TCNConfig`) and a torch-free reader of the weights files that
`exorun.control.tcn.save_tcn` writes, so the controller runs without importing torch (≈ 2 s).

The file is torch's zip format: `<name>/data.pkl`, a pickle of {"state_dict", "config",
"metadata"}, whose tensors point at raw storages `<name>/data/<key>`. The pickle is read with an
unpickler that knows only the few globals a state_dict needs, each mapped to numpy; anything
else (code, another kind of object) is refused with a ValueError naming the file.
"""

from __future__ import annotations

import collections
import io
import json
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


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


def expected_shapes(cfg: TCNConfig) -> dict[str, tuple[int, ...]]:
    """Every state_dict entry of `TCN(cfg)` and its shape (what a weights file must hold)."""
    shapes: dict[str, tuple[int, ...]] = {
        "input_mean": (cfg.n_inputs,),
        "input_std": (cfg.n_inputs,),
        "output_scale_nm": (),
    }
    c_in = cfg.n_inputs
    for i in range(cfg.blocks):
        for j in range(cfg.convs_per_block):
            shapes[f"blocks.{i}.convs.{j}.weight"] = (cfg.channels, c_in if j == 0 else cfg.channels, cfg.kernel)
            shapes[f"blocks.{i}.convs.{j}.bias"] = (cfg.channels,)
        if c_in != cfg.channels:
            shapes[f"blocks.{i}.downsample.weight"] = (cfg.channels, c_in, 1)
            shapes[f"blocks.{i}.downsample.bias"] = (cfg.channels,)
        c_in = cfg.channels
    shapes["head.weight"] = (1, cfg.channels)
    shapes["head.bias"] = (1,)
    return shapes


# torch's storage classes as a state_dict pickle names them → the numpy dtype of their bytes.
_STORAGE_DTYPES = {
    "DoubleStorage": np.float64,
    "FloatStorage": np.float32,
    "HalfStorage": np.float16,
    "LongStorage": np.int64,
    "IntStorage": np.int32,
    "ShortStorage": np.int16,
    "CharStorage": np.int8,
    "ByteStorage": np.uint8,
    "BoolStorage": np.bool_,
}


@dataclass(frozen=True)
class _StorageType:
    """Stands in for `torch.<X>Storage` in the pickle: only its dtype matters."""

    dtype: type


def _rebuild_tensor_v2(
    storage: np.ndarray,
    offset: int,
    size: tuple[int, ...],
    stride: tuple[int, ...],
    requires_grad: bool = False,
    backward_hooks: object = None,
    metadata: object = None,
) -> np.ndarray:
    """torch._utils._rebuild_tensor_v2 over a numpy storage: an owned, C-contiguous copy."""
    item = storage.itemsize
    if offset < 0 or any(s < 0 for s in (*size, *stride)):
        raise pickle.UnpicklingError(f"tensor with negative size, stride or offset ({size}, {stride}, {offset})")
    extent = offset + sum((n - 1) * s for n, s in zip(size, stride, strict=True)) + 1 if all(size) else 0
    if extent > storage.size:
        raise pickle.UnpicklingError(f"tensor of size {size} reaches past its storage of {storage.size} items")
    view = np.lib.stride_tricks.as_strided(storage[offset:], size, tuple(s * item for s in stride), writeable=False)
    return np.array(view, order="C")


class _StateDictUnpickler(pickle.Unpickler):
    """Builds only what a `save_tcn` file holds: dicts, OrderedDicts, strings, numbers and tensors."""

    def __init__(self, data: bytes, storage: Any):
        super().__init__(io.BytesIO(data))
        self._storage = storage  # key, dtype → the storage's items as a 1-D numpy array

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) == ("collections", "OrderedDict"):
            return collections.OrderedDict
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor_v2
        if module == "torch" and name in _STORAGE_DTYPES:
            return _StorageType(_STORAGE_DTYPES[name])
        raise pickle.UnpicklingError(f"refusing global {module}.{name} (not part of a TCN state_dict)")

    def persistent_load(self, pid: Any) -> np.ndarray:
        # ('storage', storage type, key, location, number of items), as torch.save writes it.
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
            raise pickle.UnpicklingError(f"unknown persistent id {pid!r}")
        _, kind, key, _location, numel = pid
        if not isinstance(kind, _StorageType) or not isinstance(key, str) or not isinstance(numel, int):
            raise pickle.UnpicklingError(f"malformed storage reference {pid!r}")
        return self._storage(key, kind.dtype, numel)


def load_tcn_arrays(path: str | Path) -> tuple[dict[str, np.ndarray], TCNConfig, dict]:
    """(state_dict as numpy arrays, architecture, metadata) from a file written by `save_tcn`,
    without torch. Raises ValueError naming the file for anything that is not such a file."""
    try:
        return _read(Path(path))
    except ValueError as exc:
        raise ValueError(f"{path}: not a TCN weights file exorun can read ({exc})") from None
    except (OSError, EOFError, zipfile.BadZipFile, pickle.UnpicklingError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a TCN weights file exorun can read ({type(exc).__name__}: {exc})") from None


def _read(path: Path) -> tuple[dict[str, np.ndarray], TCNConfig, dict]:
    with zipfile.ZipFile(path) as z:
        pickles = [n for n in z.namelist() if n.count("/") == 1 and n.endswith("/data.pkl")]
        if len(pickles) != 1:
            raise ValueError("no single <name>/data.pkl inside (torch's zip format)")
        root = pickles[0].removesuffix("data.pkl")
        if root + "byteorder" in z.namelist() and z.read(root + "byteorder").decode() != "little":
            raise ValueError("big-endian storages are not supported")

        def storage(key: str, dtype: type, numel: int) -> np.ndarray:
            raw = z.read(f"{root}data/{key}")
            if len(raw) != numel * np.dtype(dtype).itemsize:
                raise ValueError(f"storage {key} holds {len(raw)} bytes, not {numel} items")
            return np.frombuffer(raw, dtype=np.dtype(dtype).newbyteorder("<"))

        blob = _StateDictUnpickler(z.read(pickles[0]), storage).load()
    if not (isinstance(blob, dict) and {"state_dict", "config", "metadata"} <= blob.keys()):
        raise ValueError("the pickle is not a save_tcn checkpoint (state_dict, config, metadata)")
    cfg = TCNConfig(**json.loads(blob["config"]))
    metadata = json.loads(blob["metadata"])
    state = {str(k): v for k, v in blob["state_dict"].items()}
    want = expected_shapes(cfg)
    if set(state) != set(want) or any(not isinstance(v, np.ndarray) for v in state.values()):
        raise ValueError(f"its state_dict has entries {sorted(state)}, a {cfg} TCN has {sorted(want)}")
    for key, shape in want.items():
        if state[key].shape != shape:
            raise ValueError(f"{key} has shape {state[key].shape}, expected {shape}")
    return state, cfg, metadata
