"""Train the TCN hip-moment estimator on exorun's synthetic gait and save demo weights.

    exorun-train-tcn --out exorun/control/weights/tcn_synthetic_demo.pt

The shipped `tcn_synthetic_demo.pt` was made by this script: it has learnt exorun's
SYNTHETIC gait generator, not human data — it exists so the controller runs end to end.
A lab uses its own model by saving it with `exorun.control.tcn.save_tcn` (same
architecture config) and passing `hardware.controller.weights=/path/to/model.pt`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from exorun.control.tcn import MIRROR_SIGNS, TCN, TCNConfig, save_tcn
from exorun.sim.gait import TASKS, GaitGenerator

RATE_HZ = 200.0


def make_dataset(n_people: int, seconds: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(sequences, 14, T) inputs and (sequences, T) biological moments, both legs."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE_HZ)
    xs, ys = [], []
    for person in range(n_people):
        mass = float(rng.uniform(55, 90))
        tilt = float(rng.normal(0, 3))
        for task in TASKS:
            gen = GaitGenerator(task, RATE_HZ, seed, f"p{person}", mass, tilt)
            chunk = gen.chunk(n)
            for side in ("right", "left"):
                x = chunk.inputs[side] * (MIRROR_SIGNS if side == "left" else 1.0)
                xs.append(x.T)
                ys.append(chunk.tau_bio[side])
    return np.asarray(xs, dtype=np.float32), np.asarray(ys, dtype=np.float32)


def train(steps: int, seed: int, batch: int = 24) -> tuple[TCN, dict]:
    torch.manual_seed(seed)
    x_train, y_train = make_dataset(12, 4.0, seed)
    x_val, y_val = make_dataset(3, 4.0, seed + 1)
    model = TCN(TCNConfig())
    rf = model.cfg.receptive_field
    with torch.no_grad():
        model.input_mean.copy_(torch.from_numpy(x_train.mean(axis=(0, 2))))
        model.input_std.copy_(torch.from_numpy(x_train.std(axis=(0, 2)) + 1e-6))
        model.output_scale_nm.fill_(float(y_train.std()))
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    xt, yt = torch.from_numpy(x_train), torch.from_numpy(y_train)
    g = torch.Generator().manual_seed(seed)
    t0 = time.perf_counter()
    for step in range(steps):
        idx = torch.randint(0, len(xt), (batch,), generator=g)
        pred = model(xt[idx])[:, rf - 1 :]  # only outputs with a full receptive field
        loss = torch.mean((pred - yt[idx][:, rf - 1 :]) ** 2) / model.output_scale_nm**2
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 100 == 0 or step == steps - 1:
            print(f"step {step:4d}  loss {loss.item():.4f}  ({time.perf_counter() - t0:.0f} s)", flush=True)
    model.eval()
    with torch.no_grad():
        pv = model(torch.from_numpy(x_val))[:, rf - 1 :].numpy()
    err = pv - y_val[:, rf - 1 :]
    rmse = float(np.sqrt(np.mean(err**2)))
    meta = {
        "synthetic": True,
        "description": "DEMO WEIGHTS trained on exorun's synthetic gait generator — not human data",
        "val_rmse_nm": rmse,
        "val_target_std_nm": float(y_val.std()),
        "steps": steps,
        "seed": seed,
        "rate_hz": RATE_HZ,
    }
    print(f"validation RMSE {rmse:.2f} N·m (target std {y_val.std():.2f} N·m)")
    return model, meta


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="exorun-train-tcn", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("tcn_synthetic_demo.pt"))
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.set_num_threads(max(1, torch.get_num_threads()))
    model, meta = train(args.steps, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_tcn(model, args.out, meta)
    print(f"saved {args.out} ({args.out.stat().st_size / 1024:.0f} KiB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
