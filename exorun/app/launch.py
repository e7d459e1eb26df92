"""Running a simulated study's sessions in parallel: one task per participant (whose sessions
depend on each other through the participant's store, so they stay in order), on joblib's
process pool here or submitit's executors (local processes, or SLURM on a cluster).

The parallel phase only runs the session runs, each in its own run directory exactly as the
sequential loop would. The study runner then walks the schedule as usual: every run is found
finished and read back, and the steps between runs (breaks, questionnaires, the oracle's scoring)
happen in schedule order in the parent. So a parallel study writes the same files with the same
numbers as a sequential one; only the wall time differs.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from rich.console import Console

LAUNCHERS = ("joblib", "submitit")
Task = list[tuple[Any, dict[str, Any]]]  # (PlannedSession, resolved session config) in order
# runner(study_dir, launch_dir, planned, cfg, parent): runs one session (exorun.app.study's; passed
# in, and pickled by reference, so this module needs no import of the study runner)
Runner = Callable[[Path, Path, Any, DictConfig, Any], object]


def run_in_parallel(
    study_dir: Path,
    launch_dir: Path,
    groups: Sequence[Task],
    runner: Runner,
    parent_run_id: str | None,
    launcher: str,
    jobs: int,
    console: Console,
    submitit_options: dict[str, Any] | None = None,
) -> None:
    """Run each group (one participant's sessions, in order) as one task, `jobs` at a time."""
    groups = [g for g in groups if g]
    if not groups:
        return
    console.log(
        f"running {sum(map(len, groups))} sessions of {len(groups)} participants on {launcher}, {jobs} at a time"
    )
    if launcher == "submitit":
        _submitit(study_dir, launch_dir, groups, runner, parent_run_id, jobs, submitit_options or {})
        return
    from joblib import Parallel, delayed

    pool = Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")
    tasks = (delayed(run_group)(study_dir, launch_dir, g, runner, parent_run_id) for g in groups)
    for done, who in enumerate(pool(tasks), start=1):
        console.log(f"participant {who} done ({done}/{len(groups)})")


def _submitit(
    study_dir: Path,
    launch_dir: Path,
    groups: Sequence[Task],
    runner: Runner,
    parent_run_id: str | None,
    jobs: int,
    options: dict,
) -> None:
    import submitit

    executor = submitit.AutoExecutor(folder=study_dir / ".submitit", cluster=options.get("cluster"))
    executor.update_parameters(
        timeout_min=int(options.get("timeout_min", 60)),
        slurm_array_parallelism=jobs,
        **({"slurm_partition": options["partition"]} if options.get("partition") else {}),
    )
    # Local processes: at most `jobs` at once (the local executor starts every job it is given).
    for start in range(0, len(groups), jobs):
        batch = groups[start : start + jobs]
        submitted = [executor.submit(run_group, study_dir, launch_dir, g, runner, parent_run_id) for g in batch]
        for job in submitted:
            job.result()  # re-raises a task's failure here, in the study's process


def run_group(study_dir: Path, launch_dir: Path, group: Task, runner: Runner, parent_run_id: str | None) -> str:
    """One participant's session runs, in order, in this (worker) process; the participant."""
    # A worker per core: the policies' numpy and torch use one thread each, so two workers do not
    # oversubscribe two cores.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from exorun.tracking.mlflow_tracker import ParentRun

    parent = ParentRun(parent_run_id) if parent_run_id else None
    who = ""
    for planned, container in group:
        cfg: DictConfig = OmegaConf.create(container)  # type: ignore[assignment]
        runner(study_dir, launch_dir, planned, cfg, parent)
        who = planned.participant
    return who
