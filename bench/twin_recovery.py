"""Parameter recovery of the digital twin (`exorun-twin`, `exorun.sim.twin`): simulated participants
with KNOWN parameters, fitted from their logs alone, scored against the truth.

    python bench/twin_recovery.py [--cohort 18] [--seed 9000] [--dir /tmp/exorun_twin_recovery]
    python bench/twin_recovery.py --sessions 3 --modes ratings --free contrast_gain,lapse_rate   # identifiability

The participants are a `cohort=N` draw of the pilot's population model (`exorun.sim.population.draw_user`
around p1, p2, p3) at seeds reserved for this benchmark: 9000 and up (0–999 compare policies, 5000
calibrated the participant, 7000 tuned policies, 8000+ are the twin's own predictive checks). Their
sessions — the pilot protocol, F1, F2, F3 × 2 laps on `hardware=sim`, one
`exorun protocol=pilot cohort=N seed=…` subprocess — hold the true drawn
parameters in each session's config.yaml: this script reads them there to SCORE the fit, never to
fit it. Each participant is fitted from their first 1, 2 and 3 sessions (F1; F1+F2; all), with and
without the request directions, and the table gives, per parameter, the mean absolute error and the
coverage of the 95 % intervals, against the number of rated interactions used.

The truth is the *stable* preference of each task (`user.preferences`): every session's person drifts
from it by a day-to-day draw (`exorun.sim.rating.session_preference`, SD `drift_*_sd`), so even a
perfect fit of one session is off by about that much. A baseline row scores the base profile p1's
values (what a twin would be without the fit).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from exorun.app.twin import load_base
from exorun.sim.twin import CORE_FREE, FitOptions, ParticipantLog, TwinFit, fit_participant, load_logs, observations
from exorun.types import Params

RECOVERY_SEED = 9000  # 9000+: reserved for twin recovery
PARAMS = ("scale_pct", "delay_s", "scale_weight_per_pct", "delay_weight_per_s", "noise_sd")


def run_study(study_dir: Path, cohort: int, seed: int) -> None:
    if (study_dir / "summary.json").is_file():
        return
    cmd = [
        sys.executable,
        "-m",
        "exorun.app.cli",
        "protocol=pilot",
        f"cohort={cohort}",
        f"seed={seed}",
        "tracking=none",
        f"hydra.run.dir={study_dir}",
    ]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env={**os.environ, "PYTHONWARNINGS": "ignore"})


def truth_of(log: ParticipantLog) -> dict[str, Any]:
    """The drawn profile, from a session's config.yaml — scoring only."""
    cfg = yaml.safe_load((log.sessions[0].path / "config.yaml").read_text())
    return cfg["user"]


def score(
    fit: TwinFit | None, truth: dict[str, Any], base: dict[str, Any], extra: tuple[str, ...] = ()
) -> dict[str, list[tuple[float, bool]]]:
    """(absolute error, truth inside the interval) per parameter; `fit` None scores the base profile."""
    out: dict[str, list[tuple[float, bool]]] = {k: [] for k in (*PARAMS, *extra)}
    for task, pref in truth["preferences"].items():
        for key in ("scale_pct", "delay_s"):
            if fit is None:
                out[key].append((abs(base["preferences"][task][key] - pref[key]), False))
            elif task in fit.preferences:
                e = fit.preferences[task][key]
                out[key].append((abs(e.value - pref[key]), e.lo - 1e-9 <= pref[key] <= e.hi + 1e-9))
    for key in ("scale_weight_per_pct", "delay_weight_per_s", "noise_sd", *extra):
        true = truth["perception"][key]
        if fit is None:
            out[key].append((abs(base["perception"][key] - true), False))
        else:
            e = fit.perception[key]
            out[key].append((abs(e.value - true), e.lo - 1e-9 <= true <= e.hi + 1e-9))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cohort", type=int, default=9, help="simulated participants (3 per profile at 9)")
    parser.add_argument("--seed", type=int, default=RECOVERY_SEED, help="study seed (9000+ are reserved for this)")
    parser.add_argument("--dir", type=Path, default=Path("/tmp/exorun_twin_recovery"), help="study dir (reused)")
    parser.add_argument("--sessions", type=int, nargs="+", default=[1, 2, 3], help="sessions per participant to fit")
    parser.add_argument("--starts", type=int, default=2, help="optimizer starts per fit")
    parser.add_argument("--free", default="", help="perception keys to fit beyond the core ones (identifiability)")
    parser.add_argument("--modes", default="requests,ratings", help="requests (with the request directions), ratings")
    parser.add_argument("--no-drift", action="store_true", help="joint method: no day shift per session")
    parser.add_argument("--method", default="integrated", choices=("integrated", "joint"), help="FitOptions.method")
    args = parser.parse_args()
    extra = tuple(k for k in args.free.split(",") if k)
    params = (*PARAMS, *extra)
    if args.seed < 9000:
        parser.error("--seed: recovery uses seeds 9000 and up (0–999 compare policies)")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    # The base (population) values as the study is drawn from them: a study is reused only while
    # the three profiles it was drawn around are unchanged.
    _, base = load_base("p1")
    profiles = "".join(yaml.safe_dump(load_base(p)[1], sort_keys=True) for p in ("p1", "p2", "p3"))
    tag = hashlib.sha256(profiles.encode()).hexdigest()[:8]
    study = args.dir / f"cohort{args.cohort}_seed{args.seed}_{tag}"
    t0 = time.perf_counter()
    run_study(study, args.cohort, args.seed)
    print(f"study: {study} ({time.perf_counter() - t0:.1f} s)")
    base_prefs = {t: Params(float(p["scale_pct"]), float(p["delay_s"])) for t, p in base["preferences"].items()}
    from exorun.sim.rating import PerceptionSettings

    base_perception = PerceptionSettings.load(dict(base["perception"]))
    logs = load_logs([study])
    fixed = [k for k in base["perception"] if k not in (*CORE_FREE, *extra)]
    for log in logs.values():  # scoring-side check: the fixed values are the population's
        off = [k for k in fixed if truth_of(log)["perception"][k] != base["perception"][k]]
        if off:
            print(f"warning: {log.participant}'s {', '.join(off)} differ from p1's: the fixed values are not the truth")
    rows = []
    baseline: dict[str, list[tuple[float, bool]]] = {k: [] for k in params}
    for log in logs.values():
        for k, v in score(None, truth_of(log), base, extra).items():
            baseline[k] += v
    modes = [m == "requests" for m in args.modes.split(",")]
    for n_sessions in args.sessions:
        for requests in modes:
            errors: dict[str, list[tuple[float, bool]]] = {k: [] for k in params}
            interactions, seconds = [], []
            for pid, log in logs.items():
                sessions = tuple(sorted(log.sessions, key=lambda s: s.path.name))[:n_sessions]
                sub = ParticipantLog(pid, sessions)
                obs, req = observations(sub)
                t1 = time.perf_counter()
                options = FitOptions(
                    free=(*CORE_FREE, *extra),
                    requests=requests,
                    starts=args.starts,
                    drift=not args.no_drift,
                    method=args.method,
                )
                fit = fit_participant(pid, obs, req, base_perception, base_prefs, options)
                seconds.append(time.perf_counter() - t1)
                interactions.append(fit.n_rated)
                for key, v in score(fit, truth_of(log), base, extra).items():
                    errors[key] += v
            rows.append((n_sessions, requests, float(np.mean(interactions)), errors, float(np.mean(seconds))))
            print(
                f"  fitted {len(logs)} participants × {n_sessions} session(s), requests={requests}: "
                f"{np.mean(seconds):.1f} s per fit",
                flush=True,
            )
    print()
    print(
        f"recovery, {len(logs)} participants (cohort={args.cohort}, seed={args.seed}, pilot protocol, hardware=sim), "
        f"method {args.method}{', no day shifts' if args.no_drift and args.method == 'joint' else ''};"
    )
    print("MAE against the stable (pre-drift) truth, (coverage of the 95 % intervals)")
    head = "| sessions | requests | interactions | " + " | ".join(params) + " | s/fit |"
    print(head)
    print("|" + "---|" * (len(params) + 4))
    cells = [f"{np.mean([e for e, _ in baseline[k]]):.3g}" for k in params]
    print("| base p1, no fit | — | 0 | " + " | ".join(cells) + " | — |")
    for n_sessions, requests, n, errors, sec in rows:
        cells = [f"{np.mean([e for e, _ in errors[k]]):.3g} ({np.mean([c for _, c in errors[k]]):.0%})" for k in params]
        print(f"| {n_sessions} | {'yes' if requests else 'no'} | {n:.1f} | " + " | ".join(cells) + f" | {sec:.1f} |")


if __name__ == "__main__":
    main()
