"""Decision + update latency of F4 against F3's LinUCB, measured in the same run.

Each policy walks the same scripted participant history: per step a request (which parameter,
which way, a proposed step), `propose`, then `learn` of the rated record, over 5 tasks × 3 laps
× up to 3 iterations, 20 repetitions interleaved, numpy's thread pools pinned to one thread.
Prints the median and the 90th percentile per decision (propose + learn) and F4's ratio to F3.
Target for F4: median ≤ 1 ms on these 2-core machines.

    python3 bench/bench_policy.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: a decision is one thread's work
os.environ.setdefault("OMP_NUM_THREADS", "1")

import statistics
import time

import numpy as np

from exorun.app.config import compose_config
from exorun.app.factory import build_policy
from exorun.frameworks.base import likert_reward
from exorun.interpret.schema import TASKS, Interpretation
from exorun.records.interaction import Interaction, record_id
from exorun.types import Params

REPETITIONS = 20


def script(seed: int) -> list[tuple[str, int, int, int, str, str, int]]:
    """(task, lap, task_index, iteration, parameter, direction, likert) per step."""
    rng = np.random.default_rng(seed)
    steps = []
    for lap in (1, 2, 3):
        for ti, task in enumerate(TASKS[:5]):
            for it in range(1, int(rng.integers(1, 4)) + 1):
                steps.append(
                    (task, lap, ti, it, str(rng.choice(["scale", "delay", "both"])),
                     str(rng.choice(["increase", "decrease"])), int(rng.integers(1, 8)))
                )  # fmt: skip
    return steps


def walk(framework: str, steps: list) -> list[float]:
    policy = build_policy(compose_config([f"framework={framework}"]))
    policy.rebuild([])
    current = Params(10.0, 0.1)
    times = []
    for episode, (task, lap, ti, it, parameter, direction, likert) in enumerate(steps, start=1):
        sign = 1.0 if direction == "increase" else -1.0
        request = Interpretation(
            parameter, direction, task, "gentle", "moderate", "indoor",
            scale_pct=min(30.0, max(0.0, current.scale_pct + 6 * sign)),
            delay_s=min(0.3, max(0.0, current.delay_s + 0.05 * sign)),
        )  # fmt: skip
        label = f"L{lap}/T{ti}/I{it}"
        t0 = time.perf_counter()
        decision = policy.propose(request, current, label)
        record = Interaction(
            record_id=record_id("bench", lap, ti, it), session_id="bench", participant="p", framework=framework,
            seed=0, lap=lap, task=task, task_index=ti, episode=episode, iteration=it, transcript="",
            pelvis_pitch_deg=0.0, interpretation=request, params_before=current, params_after=decision.params,
            decision=decision.detail, interpreter={"name": "bench"}, speech={"source": "text"}, likert=likert,
            reward=likert_reward(likert), episode_end=None if likert < 5 else "satisfied", latency_s={},
            timestamp="2026-12-15T00:00:00+00:00",
        )  # fmt: skip
        policy.learn(record)
        times.append(time.perf_counter() - t0)
        current = decision.params
    return times


def main() -> None:
    steps = script(0)
    samples: dict[str, list[float]] = {"f3": [], "f4": []}
    for _ in range(REPETITIONS):  # interleaved: both see the same machine state
        for fw in samples:
            samples[fw] += walk(fw, steps)
    load = os.getloadavg()
    print(
        f"policy decision + update, {len(steps)} steps × {REPETITIONS} repetitions, 1 BLAS thread, "
        f"load average {load[0]:.2f} (2-core machine)"
    )
    base = statistics.median(samples["f3"])
    for fw, t in samples.items():
        med, p90 = statistics.median(t), float(np.percentile(t, 90))
        ratio = "(baseline)" if fw == "f3" else f"ratio {med / base:.1f}× F3"
        target = "  target ≤ 1 ms: " + ("met" if med <= 1e-3 else "NOT met") if fw == "f4" else ""
        print(f"  {fw}: median {med * 1e6:8.0f} µs   p90 {p90 * 1e6:8.0f} µs   {ratio}{target}")


if __name__ == "__main__":
    main()
