"""Composition at a sweep's (and a study's) pace: the up-front check without composing every
job twice, each config file read once per process, and each set of config-group choices composed
once per process.

Hydra's basic sweeper checks each batch by composing every job's config in the sweep's own
process (`validate_batch_is_legal`), then the launcher composes each job again to run it. On a
sweep of short simulated sessions that check was over a third of the sweep's time, serially in
the parent. exorun's check composes the batch's first job only (a bad key, value or
interpolation common to the sweep fails before anything runs) and checks every job's group
choices against the config groups, which needs no composition (exorun.app.groups.unknown_choice).
A job that still cannot be composed fails alone; the sweep records it and goes on.

Installed on Hydra's sweepers when exorun's CLI is imported (`install()`): Hydra builds
sweepers only from its `hydra_plugins` namespace, which an editable install of exorun cannot
reliably join, so a sweeper class of exorun's own would work in a wheel and fail in a checkout.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import os
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from typing import Any

from hydra.errors import CompactHydraException
from omegaconf import OmegaConf

from exorun.app.groups import conf_dir, unknown_choice
from exorun.errors import ConfigError

_original: Any = None
_files: dict[tuple[tuple[str, ...], str], Any] = {}
# Composition by config-group choices, newest last; bounded, as a sweep may choose among many.
CACHED_CHOICES = 64
_defaults_lists: OrderedDict[tuple[Any, ...], Any] = OrderedDict()
_composed: dict[int, tuple[Any, Any]] = {}
_bypass = False  # set by uncached()


class UnknownChoice(CompactHydraException):
    """A job of the sweep chooses a config option that does not exist. Hydra prints a compact
    exception as its message alone (no traceback), and exorun's CLI exits 2."""


def validate_batch(sweeper: Any, batch: Sequence[Sequence[str]]) -> None:
    root = conf_dir()
    # The sweep's Hydra overrides too: a `hydra.searchpath` among them (a protocol given as a file
    # path, another config folder) adds options that conf/ does not have; unknown_choice then defers.
    config = getattr(sweeper, "config", None)
    hydra_overrides = list(OmegaConf.select(config, "hydra.overrides.hydra", default=None) or []) if config else []
    for overrides in batch:
        problem = unknown_choice([*hydra_overrides, *overrides], root)
        if problem is not None:
            raise UnknownChoice(f"exorun: {ConfigError.__name__}: sweep job {' '.join(overrides)}: {problem}")
    if batch:
        _original(sweeper, batch[:1])


def install() -> None:
    """Use `validate_batch` for Hydra's sweepers (idempotent). EXORUN_SWEEP_FULL_CHECK=1 keeps
    Hydra's own check (bench/bench_sweep.py measures against it in the same run). Set on Hydra's
    Sweeper base class, which the sweepers inherit it from: Hydra re-imports its plugin modules
    (the basic sweeper's among them) when it scans for plugins, the base class it does not."""
    global _original
    from hydra.plugins.sweeper import Sweeper

    if os.environ.get("EXORUN_SWEEP_FULL_CHECK") == "1":
        return
    if _original is None:
        _original = Sweeper.validate_batch_is_legal
        Sweeper.validate_batch_is_legal = validate_batch  # type: ignore[method-assign]
        _read_each_config_file_once()
        _compose_each_choice_once()


def config_files() -> dict[tuple[tuple[str, ...], str], Any]:
    """The config files this process has read (a sweep's: every file its first job composed), for
    a worker process of the sweep to start from (exorun.app.launcher)."""
    return dict(_files)


def adopt_config_files(files: dict[tuple[tuple[str, ...], str], Any]) -> None:
    """A worker: begin with the files the sweep's process read (each keyed by its search path, so
    one read elsewhere is never mistaken for one here), not with reading them all again."""
    for key, value in files.items():
        _files.setdefault(key, value)


@contextlib.contextmanager
def uncached() -> Iterator[None]:
    """Hydra's own composition while the block runs: no cache read or filled (what the caches are
    checked against, tests/test_sweep_pool.py)."""
    global _bypass
    _bypass = True
    try:
        yield
    finally:
        _bypass = False


def _read_each_config_file_once() -> None:
    """Hydra reads and parses every YAML file of the config groups anew for each composition: a
    sweep's jobs (and a study's sessions) compose the same files again and again. Keep what was
    read, per search path and file, for this process; each composition gets its own deep copy,
    so nothing it changes reaches another. Files do not change while one exorun process runs."""
    from hydra._internal.config_repository import ConfigRepository

    real = ConfigRepository.load_config

    def load_once(repo: ConfigRepository, config_path: str) -> Any:
        if _bypass:
            return real(repo, config_path)
        key = (tuple(str(src.path) for src in repo.get_sources()), config_path)
        if key not in _files:
            _files[key] = real(repo, config_path)
        return copy.deepcopy(_files[key])

    ConfigRepository.load_config = load_once  # type: ignore[method-assign]


def _compose_each_choice_once() -> None:
    """Composing a job is two steps: the defaults list (which file of each config group) and the
    merge of those files, then the job's value overrides (`seed=3`, `bandit.alpha=0.1`) are set on
    the result. The first two depend only on the config-group overrides (`user=p2`,
    `hydra/launcher=pool`), never on a value override, so a sweep of 36 jobs over 3 users needs
    them 3 times, not 36. Keep both per set of group overrides; each composition gets a deep copy
    of the merged config and Hydra applies the job's own value overrides to it as always, so the
    config is the one Hydra would compose (tests/test_sweep_pool.py compares them). Hydra also
    composes every invocation twice, a single session's too (once to read `hydra.mode`, once to
    run): the second reuses the first's list where no group was left `???`."""
    from hydra._internal import config_loader_impl
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    real_defaults = config_loader_impl.create_defaults_list
    real_compose = ConfigLoaderImpl._compose_config_from_defaults_list

    def defaults_once(repo: Any, config_name: Any, overrides_list: Any, prepend_hydra: bool, skip_missing: bool) -> Any:
        if _bypass:
            return real_defaults(repo, config_name, overrides_list, prepend_hydra, skip_missing)
        # Hydra's own rule (hydra._internal.defaults_list.Overrides): a dict value or a key that
        # is no config group is a value override; everything else shapes the defaults list.
        values = [
            o
            for o in overrides_list
            if not o.is_sweep_override() and (isinstance(o.value(), dict) or not repo.group_exists(o.key_or_group))
        ]
        shaping = [o for o in overrides_list if all(o is not v for v in values)]
        sources = tuple((src.scheme(), str(src.path)) for src in repo.get_sources())
        key = (sources, config_name, tuple(o.input_line for o in shaping), prepend_hydra, skip_missing)
        # Hydra composes every invocation twice: once to read `hydra.mode` (skipping a group left
        # `???`), once to run (refusing one). Where nothing was skipped the two lists are one.
        lenient = (*key[:-1], True)
        reusable = not skip_missing and key not in _defaults_lists and lenient in _defaults_lists
        if reusable and not _skipped_any(_defaults_lists[lenient].defaults_tree):
            key = lenient
        if key not in _defaults_lists:
            _defaults_lists[key] = real_defaults(repo, config_name, shaping, prepend_hydra, skip_missing)
            if len(_defaults_lists) > CACHED_CHOICES:
                _, dropped = _defaults_lists.popitem(last=False)
                _composed.pop(id(dropped.defaults), None)
        _defaults_lists.move_to_end(key)
        return dataclasses.replace(_defaults_lists[key], config_overrides=values)

    def compose_once(loader: ConfigLoaderImpl, defaults: Any, repo: Any) -> Any:
        # Keyed by the cached defaults list itself (kept alive by _defaults_lists, so its id is
        # not reused while the entry lives); a list from elsewhere is composed as Hydra would.
        if _bypass or not any(d.defaults is defaults for d in _defaults_lists.values()):
            return real_compose(loader, defaults, repo)
        if id(defaults) not in _composed:
            _composed[id(defaults)] = (defaults, real_compose(loader, defaults, repo))
        return copy.deepcopy(_composed[id(defaults)][1])

    config_loader_impl.create_defaults_list = defaults_once  # type: ignore[assignment]
    ConfigLoaderImpl._compose_config_from_defaults_list = compose_once  # type: ignore[method-assign]


def _skipped_any(tree: Any) -> bool:
    """Whether a defaults tree composed with skip_missing holds a default left `???` (skipped)."""
    nodes = [tree]
    while nodes:
        node = nodes.pop()
        item = getattr(node, "node", node)
        try:
            if not item.is_virtual() and item.get_config_path().endswith("???"):
                return True
        except Exception:  # an element that has no path: reuse nothing rather than guess
            return True
        nodes.extend(getattr(node, "children", None) or [])
    return False
