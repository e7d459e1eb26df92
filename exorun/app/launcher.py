"""`hydra/launcher=pool`: a sweep's jobs on a pool of warm worker processes.

Hydra's basic launcher runs the jobs one after another in the sweep's own process; joblib's starts
loky workers that import everything afresh and pickle the whole sweep's context with every job.
On a sweep of short simulated sessions the per-job work around a session (composition, logging
setup, `.hydra/`) is most of the time, so this launcher keeps a few workers, each forked from a
fork server that has already imported exorun, and each job is composed once, in its worker, by
Hydra's own `load_sweep_config` and run by Hydra's own `run_job`: the same run directory, `.hydra/`
files, `cli.log` and return value (JobReturn) as the basic launcher gives, so the sweep summary,
the Optuna sweeper and the callbacks see what they always see.

A job that fails is recorded and the sweep goes on, as with every launcher (exorun.app.cli._fail);
so is a job whose worker dies (killed, out of memory): `failed_jobs.jsonl` names it and a fresh
worker takes the next job. Ctrl-C interrupts every running job as a single session is interrupted
(each prints how to resume its run directory), starts no further job, and exits 130.

Hydra builds a launcher only from a class named under `hydra_plugins.`, which an editable install
cannot reliably join (a wheel could), so `register()` enters this class into Hydra's plugin table
under such a name at CLI import, from a checkout and a wheel alike.
"""

from __future__ import annotations

import atexit
import contextlib
import itertools
import logging
import multiprocessing
import multiprocessing.connection
import multiprocessing.process
import os
import pickle
import signal
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra.core.utils import JobReturn, JobStatus, configure_log, filter_overrides
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig

from exorun.app.forkserver import preload_modules
from exorun.app.forkserver import start as start_forkserver
from exorun.errors import ConfigError

# The name Hydra's plugin table knows this launcher by (conf/hydra/launcher/pool.yaml's _target_).
TARGET = "hydra_plugins.exorun.PoolLauncher"
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")
# Ctrl-C: how long the running jobs get to stop as an interrupted session does before they are ended.
INTERRUPT_GRACE_S = 20.0
# How far down the pending jobs a free worker looks for one whose group choices it has composed.
LOOKAHEAD = 256
# Logged under hydra_plugins, whose INFO lines Hydra's launch logging shows (conf/hydra/hydra_logging).
log = logging.getLogger("hydra_plugins.exorun.pool")


# The CLI's own state a job in a worker needs (exorun.app.cli.launch_context, adopt_launch_context),
# handed over by the CLI at import: the CLI imports this module, so this one cannot import it.
_context: Callable[[], dict[str, Any]] | None = None
_adopt: Callable[[dict[str, Any]], None] | None = None


def register(context: Callable[[], dict[str, Any]], adopt: Callable[[dict[str, Any]], None]) -> None:
    """Enter PoolLauncher into Hydra's plugin table as TARGET (idempotent). `context()` is called in
    the sweep's process as the jobs start; its value is given to `adopt` in each worker."""
    global _context, _adopt
    from hydra.core.plugins import Plugins

    _context, _adopt = context, adopt
    plugins = Plugins.instance()
    if plugins.class_name_to_class.get(TARGET) is not PoolLauncher:
        plugins.class_name_to_class[TARGET] = PoolLauncher
        plugins.plugin_type_to_subclass_list[Launcher].append(PoolLauncher)


def cores() -> int:
    """The cores this process may run on (a container's or taskset's share, not the machine's)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def workers_for(n_jobs: Any) -> int:
    """`hydra.launcher.n_jobs`: null is one worker per core."""
    if n_jobs is None:
        return cores()
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ConfigError(
            f"`hydra.launcher.n_jobs` = {n_jobs!r}: give the number of worker processes (1 or more), "
            f"or null for one per core ({cores()} here)."
        )
    return n_jobs


class PoolLauncher(Launcher):
    def __init__(self, n_jobs: int | None = None) -> None:
        super().__init__()
        self.requested = n_jobs
        self.n_jobs = 1
        self.pool: Pool | None = None
        self.config: DictConfig | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        from exorun.app.sweep import is_optimiser

        self.config = config
        try:
            self.n_jobs = workers_for(self.requested)
            reason = needs_to_run_alone(config) if self.n_jobs > 1 else None
            if reason is not None:
                raise ConfigError(reason)
        except ConfigError as exc:  # every job would be refused alike: start none
            print(f"exorun: ConfigError: {exc}", file=sys.stderr)
            raise SystemExit(2) from None
        sweep_dir = Path(str(config.hydra.sweep.dir))  # resolved now: ${now:...} is cached for every job
        job = JobContext(
            hydra_context=hydra_context,
            task_function=task_function,
            config=config,
            sweep_dir=sweep_dir if sweep_dir.is_absolute() else Path.cwd() / sweep_dir,
            optimiser=is_optimiser(config.hydra.sweeper),
            side_by_side=self.n_jobs > 1,
        )
        self.pool = Pool(job, preload=_preload(config))

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        assert self.config is not None and self.pool is not None
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        self.pool.job.sweep_dir.mkdir(parents=True, exist_ok=True)
        if _context is not None and _adopt is not None:
            self.pool.job.cli_context, self.pool.job.adopt = _context(), _adopt
        workers = min(self.n_jobs, len(job_overrides))
        log.info(f"Launching {len(job_overrides)} jobs on {workers} worker process(es)")
        jobs = [(initial_job_idx + i, list(overrides)) for i, overrides in enumerate(job_overrides)]
        try:
            return self.pool.run(jobs, workers)
        except KeyboardInterrupt:
            finished, interrupted, waiting = self.pool.interrupt()
            print(
                f"exorun: sweep interrupted: {finished} job(s) finished, {interrupted} interrupted (a session cut "
                f"short says above how to resume it), {waiting} not started; the sweep directory is "
                f"{self.pool.job.sweep_dir}",
                file=sys.stderr,
            )
            raise SystemExit(130) from None


def needs_to_run_alone(config: DictConfig) -> str | None:
    """Why a job cannot run beside another: a real participant (one person, at one console) or
    the real exoskeleton (one device, one CAN bus). None for simulated jobs."""
    from omegaconf import OmegaConf

    what = None
    if OmegaConf.select(config, "participant.kind") == "human":
        what = "a real participant (participant=human)"
    elif OmegaConf.select(config, "hardware.kind") == "exo":
        what = "the real exoskeleton (hardware=exo)"
    if what is None:
        return None
    return (
        f"the jobs run on {what}, so they cannot run side by side: pass hydra.launcher.n_jobs=1 "
        "(or the basic launcher, hydra/launcher=basic) to run them one after another."
    )


def _preload(config: DictConfig) -> list[str]:
    """What the fork server imports once for every worker (exorun.app.forkserver)."""
    tracking = config.get("tracking")
    return preload_modules(tracking.get("kind") if tracking is not None else None)


@dataclass
class JobContext:
    """Everything a worker needs to compose and run any job of the sweep; sent once per worker."""

    hydra_context: HydraContext
    task_function: TaskFunction
    config: DictConfig
    sweep_dir: Path
    optimiser: bool
    side_by_side: bool = False  # more than one worker: a job that needs to run alone is refused
    cli_context: dict[str, Any] = field(default_factory=dict)  # register()'s context() and adopt
    adopt: Callable[[dict[str, Any]], None] | None = None
    singleton_state: dict[Any, Any] = field(default_factory=dict)
    config_files: dict[Any, Any] = field(default_factory=dict)  # exorun.app.sweep_check.config_files()


@dataclass
class Worker:
    process: multiprocessing.process.BaseProcess
    conn: multiprocessing.connection.Connection
    job: tuple[int, list[str]] | None = None  # the job it runs, if any
    run_dir: str | None = None  # that job's run directory, once the worker has composed it
    composed: set[tuple[str, ...]] = field(default_factory=set)  # the group choices it has composed


class Pool:
    """Worker processes forked from a fork server (a fresh interpreter that imported `preload`):
    no state of the sweep's own process (its MLflow store's connections, its threads) reaches a
    worker. Kept across batches (an optimiser launches a batch per round) and closed at exit."""

    def __init__(self, job: JobContext, preload: list[str]) -> None:
        self.job = job
        self.ctx = multiprocessing.get_context("forkserver")
        # Started by the front door already, as a rule (its imports overlap the CLI's); else now,
        # so that they overlap what the sweep does before its first launch.
        start_forkserver(preload)
        self.workers: list[Worker] = []
        self.pending: deque[tuple[int, list[str]]] = deque()  # the jobs of the batch no worker has taken
        self.groups: set[str] | None = None  # conf/'s config groups, read at the first choice
        self.choices: dict[int, tuple[str, ...]] = {}  # each job's group choices, by its number
        self.finished = 0
        atexit.register(self.close)

    def _start(self, threads: int) -> Worker:
        if not self.job.singleton_state:
            from exorun.app.sweep_check import config_files

            self.job.singleton_state = _hydra_singletons()
            self.job.config_files = config_files()  # a worker's first job reads no config file again
        parent, child = self.ctx.Pipe()
        process = self.ctx.Process(target=_worker_main, args=(child, self.job, threads), name="exorun-job")
        process.start()
        child.close()
        worker = Worker(process, parent)
        self.workers.append(worker)
        return worker

    def run(self, jobs: list[tuple[int, list[str]]], n_workers: int) -> list[JobReturn]:
        """Each job's JobReturn, in the order given."""
        threads = max(1, cores() // n_workers)  # two workers on two cores: one BLAS thread each
        pending = self.pending = deque(jobs)
        results: dict[int, JobReturn] = {}
        while True:
            self.workers = [w for w in self.workers if w.job or w.process.is_alive()]
            while pending and len(self.workers) < n_workers:
                self._start(threads)
            for worker in self.workers:
                if worker.job is None and pending:
                    worker.job = self._next_for(worker, n_workers)
                    log.info(f"\t#{worker.job[0]} : {' '.join(filter_overrides(worker.job[1]))}")
                    with contextlib.suppress(OSError):  # a worker that died already: _collect judges it
                        worker.conn.send(worker.job)
            busy = [w for w in self.workers if w.job]
            if not busy:
                return [results[idx] for idx, _ in jobs]
            multiprocessing.connection.wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
            for worker in busy:
                self._collect(worker, results)

    def _next_for(self, worker: Worker, n_workers: int) -> tuple[int, list[str]]:
        """The pending job this worker takes. One worker: the next in order. Several: composing a
        set of group choices for the first time costs a worker about as much as a short session,
        and every later job with the same choices is composed from its cache (exorun.app.sweep_check),
        so a worker takes the next job whose choices it has composed, else one whose choices no
        other worker has, else the next. No worker waits while a job is pending, and each job's
        result is the same whichever worker runs it; only the order the jobs start in changes."""
        pending = self.pending
        if n_workers > 1 and len(pending) > 1:
            others = set().union(*(w.composed for w in self.workers if w is not worker))
            ahead = [self._choices(job) for job in itertools.islice(pending, LOOKAHEAD)]
            pick = next((i for i, k in enumerate(ahead) if k in worker.composed), None)
            if pick is None:
                pick = next((i for i, k in enumerate(ahead) if k not in others), 0)
            job = pending[pick]
            del pending[pick]
        else:
            job = pending.popleft()
        worker.composed.add(self._choices(job))
        return job

    def _choices(self, job: tuple[int, list[str]]) -> tuple[str, ...]:
        """A job's config-group choices (`user=p2`, `hydra/launcher=pool`): what its composition is
        cached by, less Hydra's rule for a dict value (a value override), which only costs a miss.
        Worked out once per job."""
        idx, overrides = job
        if idx not in self.choices:
            if self.groups is None:
                from exorun.app.groups import conf_dir, groups

                self.groups = set(groups(conf_dir()))
            self.choices[idx] = tuple(sorted(o for o in overrides if o.partition("=")[0].lstrip("+~") in self.groups))
        return self.choices[idx]

    def _collect(self, worker: Worker, results: dict[int, JobReturn]) -> None:
        """The messages a worker sent; a job whose worker ended without its result failed."""
        try:
            while worker.job and worker.conn.poll():
                kind, idx, payload = worker.conn.recv()
                if kind == "started":
                    worker.run_dir = payload
                elif kind == "done":
                    results[idx] = payload
                    worker.job, worker.run_dir = None, None
                    self.finished += 1
        except (EOFError, OSError, pickle.UnpicklingError):
            pass  # it died mid-message: judged below, by whether it is still alive
        if worker.job and not worker.process.is_alive():
            worker.process.join()
            idx, overrides = worker.job
            results[idx] = self._lost(idx, overrides, worker.run_dir, worker.process.exitcode)
            worker.job, worker.run_dir = None, None

    def _lost(self, idx: int, overrides: list[str], run_dir: str | None, exitcode: int | None) -> JobReturn:
        error = f"its worker process ended ({_ending(exitcode)}) before the job finished"
        here = Path(run_dir) if run_dir else None
        resumable = here is not None and not (here / "summary.json").exists()
        resumable = resumable and any((here / f).exists() for f in ("session.json", "study.json"))
        where = f" Its run directory resumes with: exorun resume={run_dir}" if resumable else ""
        print(f"exorun: job #{idx} ({' '.join(overrides)}): {error}.{where}", file=sys.stderr)
        return _failed(self.job, idx, overrides, error, 1)

    def interrupt(self) -> tuple[int, int, int]:
        """Ctrl-C: each running job stops as an interrupted session does (the terminal sent it the
        same signal; the one sent here reaches a job when only this process got it), and every
        worker is told to end. Returns how many jobs had finished, were interrupted and never began."""
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut this short
        workers = list(self.workers)
        for worker in workers:
            if worker.process.is_alive():
                with contextlib.suppress(OSError):
                    os.kill(worker.process.pid, signal.SIGINT)
                with contextlib.suppress(OSError):
                    worker.conn.send(None)
        self._end_workers(INTERRUPT_GRACE_S)
        for worker in workers:  # a result sent as the signal came is still in the pipe
            with contextlib.suppress(EOFError, OSError, pickle.UnpicklingError):
                while worker.job and worker.conn.poll():
                    if worker.conn.recv()[0] == "done":
                        worker.job = None
                        self.finished += 1
        return self.finished, sum(1 for w in workers if w.job), len(self.pending)

    def close(self) -> None:
        """At exit: the workers end, then the fork server, which is waited for, so the sweep's
        process accounts for every worker's CPU time (bench/bench_sweep.py reads it)."""
        for worker in self.workers:
            with contextlib.suppress(OSError):
                worker.conn.send(None)
        self._end_workers(5.0)
        from multiprocessing import forkserver

        stop = getattr(forkserver._forkserver, "_stop", None)  # CPython's own, used by its test suite
        if stop is not None:
            with contextlib.suppress(OSError, ChildProcessError):
                stop()

    def _end_workers(self, grace_s: float) -> None:
        deadline = time.monotonic() + grace_s
        for worker in self.workers:
            worker.process.join(max(0.0, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.terminate()
                worker.process.join(2.0)
        self.workers = []


def _hydra_singletons() -> dict[Any, Any]:
    """Hydra's singletons (its config store, the job's runtime and Hydra config) for a worker, as
    joblib's launcher sends them, less two things a worker has already: the plugin table (the fork
    server imported exorun's CLI, which built it) and OmegaConf's resolvers (registered by that import
    and by Hydra's setup_globals; they are closures, which pickle cannot send)."""
    from hydra.core.plugins import Plugins
    from hydra.core.singleton import Singleton

    return {cls: instance for cls, instance in Singleton._instances.items() if cls is not Plugins}


def _ending(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


# -- in a worker -------------------------------------------------------------------------------------


class _Interrupt:
    """SIGINT in a worker. While the job's task runs, the first one interrupts it as Ctrl-C
    interrupts a session (exorun's run_job zeroes the torque, says how to resume, exits 130); the
    copy the sweep's process sends a moment later must not cut that clean-up short. Anywhere else
    (Hydra's bookkeeping around the task, sending a result, waiting for a job) it interrupts
    nothing: a task not yet begun is not begun, a finished one is reported, and the worker ends."""

    def __init__(self) -> None:
        self.in_task = False
        self.seen = False

    def __call__(self, signum: int, frame: Any) -> None:
        if self.seen:
            return
        self.seen = True
        if self.in_task:
            raise KeyboardInterrupt

    def guard(self, task: TaskFunction) -> TaskFunction:
        def guarded(cfg: DictConfig) -> Any:
            if self.seen:
                raise KeyboardInterrupt  # came before the task began: it does not begin
            self.in_task = True
            try:
                return task(cfg)
            finally:
                self.in_task = False

        return guarded


def pin_threads(threads: int) -> None:
    """One worker per core must not run a BLAS or OpenMP pool per core: the numeric libraries
    already loaded are limited now (threadpoolctl), those loaded later (torch, a session's control
    loop process) read the environment. A thread count the user set is kept."""
    for var in THREAD_VARS:
        os.environ.setdefault(var, str(threads))
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(int(os.environ["OMP_NUM_THREADS"]))
    except (ImportError, ValueError):
        pass


def _worker_main(conn: multiprocessing.connection.Connection, job: JobContext, threads: int) -> None:
    interrupt = _Interrupt()
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # a sweep run under nohup ignores it: so do its jobs
        signal.signal(signal.SIGINT, interrupt)
    pin_threads(threads)
    from hydra.core.singleton import Singleton
    from hydra.core.utils import setup_globals

    setup_globals()
    Singleton._instances.update(job.singleton_state)
    from exorun.app.sweep_check import adopt_config_files

    adopt_config_files(job.config_files)
    if job.adopt is not None:
        job.adopt(job.cli_context)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return  # the sweep's process is gone
        if task is None:
            return
        if interrupt.seen:  # a SIGINT came between jobs: this worker takes no further job
            sys.exit(130)
        idx, overrides = task
        try:
            ret = _run_one(job, idx, overrides, conn, interrupt.guard(job.task_function))
        except (KeyboardInterrupt, SystemExit) as exc:  # the job was interrupted (exorun's run_job exits 130)
            _flush()
            code = exc.code if isinstance(exc, SystemExit) and isinstance(exc.code, int) else 130
            sys.exit(code)  # no result: the sweep judges the job by how its worker ended
        _flush()
        _send(conn, idx, ret)


def _run_one(
    job: JobContext,
    idx: int,
    overrides: list[str],
    conn: multiprocessing.connection.Connection,
    task_function: TaskFunction,
) -> JobReturn:
    """The job as Hydra's basic launcher runs it: composed from the sweep's config and its overrides,
    numbered, then Hydra's run_job (run directory, `.hydra/`, job logging, callbacks, the task)."""
    from hydra.core.utils import run_job
    from omegaconf import open_dict

    try:
        config = job.hydra_context.config_loader.load_sweep_config(job.config, overrides)
    except Exception as exc:  # this job alone cannot be composed: it fails, the sweep goes on
        return _refused(job, idx, overrides, _first_line("cannot compose the job's config", exc))
    reason = needs_to_run_alone(config) if job.side_by_side else None
    if reason is not None:  # swept onto a person or the device: this job fails, the sweep goes on
        return _refused(job, idx, overrides, reason)
    with open_dict(config):
        config.hydra.job.id = idx
        config.hydra.job.num = idx
    run_dir = Path(str(config.hydra.sweep.dir)) / str(config.hydra.sweep.subdir)  # as run_job finds it
    conn.send(("started", idx, str(run_dir.absolute())))
    return run_job(
        hydra_context=job.hydra_context,
        task_function=task_function,
        config=config,
        job_dir_key="hydra.sweep.dir",
        job_subdir_key="hydra.sweep.subdir",
    )


def _first_line(what: str, exc: Exception) -> str:
    cause = exc.__cause__ or exc
    return f"{what} ({type(cause).__name__}: {(str(cause).strip().splitlines() or [''])[0]})"


def _refused(job: JobContext, idx: int, overrides: list[str], error: str) -> JobReturn:
    """A job that fails before it runs: one paragraph, and a failed job."""
    print(f"exorun: job #{idx} ({' '.join(overrides)}): {error}", file=sys.stderr)
    return _failed(job, idx, overrides, error, 2)


def _failed(job: JobContext, idx: int, overrides: list[str], error: str, code: int) -> JobReturn:
    """A failed job as exorun.app.cli._fail leaves it: a line in `failed_jobs.jsonl`, the sweep goes
    on (no value for a grid), and an optimiser is told its trial failed."""
    from exorun.app.sweep import TrialFailed, record_failed_job, trial_failed_message

    record_failed_job(job.sweep_dir, idx, overrides, code, error)
    ret = JobReturn(overrides=overrides, working_dir=os.getcwd(), status=JobStatus.COMPLETED)
    if job.optimiser:
        ret.status = JobStatus.FAILED
        ret.return_value = TrialFailed(trial_failed_message(idx, error, job.sweep_dir))
    return ret


def _send(conn: multiprocessing.connection.Connection, idx: int, ret: JobReturn) -> None:
    """The job's JobReturn without its two configs: no sweeper reads them (the job's callbacks had
    them, here), they are the job's `.hydra/` files, and pickling them back would cost the sweep's
    process more than the rest of the job's bookkeeping."""
    ret.cfg, ret.hydra_cfg = None, None
    try:
        conn.send(("done", idx, ret))
    except (pickle.PicklingError, TypeError, AttributeError) as exc:  # a return value that cannot travel
        value = ret._return_value
        ret.status = JobStatus.FAILED
        ret.return_value = RuntimeError(f"job {idx} returned {type(value).__name__}, which cannot be sent back: {exc}")
        conn.send(("done", idx, ret))


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
