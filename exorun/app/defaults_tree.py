"""exorun's conf tree composed as Hydra composes it, without importing Hydra: the front door's
check of a refused config (exorun.app.composed) needs the composed config on a cold cache too, and
importing Hydra to compose it costs a third of a second on a small board.

Hydra's composition (its "defaults tree") is reproduced for the part of its grammar conf/ uses:

- a defaults list of `group: option` entries, `- name` (another config of the same group, as
  `framework/f2_loop.yaml` builds on `f2`), `override group: option|null` (relative, or absolute
  with `/`, optionally `@_global_.<the group's own package>`), `null` options and an explicit
  `_self_`; nested groups (`hardware/imu`) are relative to the config that names them;
- each config placed at its group's package and merged in the tree's depth-first order;
- overrides as Hydra applies them: a config's entries are visited last to first, so an override
  in a later entry (participant=human's `override /user: human`) reaches an earlier one; the first
  override registered for a group wins, and the command line's are registered before any.

Anything else (a `@package` header, `optional`, an options list, an interpolated choice, a
defaults list without `_self_` or with two, an override before another entry, a group chosen
twice, a choice Hydra would refuse or not use) returns None: the caller then asks Hydra itself.
Files are read with OmegaConf's own YAML loader, as Hydra reads them.
tests/test_defaults_tree.py compares the result with Hydra's for every option of every group.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SELF = "_self_"
HYDRA = "hydra"  # Hydra's own groups and node: composed by Hydra, dropped from the job's config
# `/user@_global_.user`: an override of a group named from the root, placed at its own package.
ABSOLUTE = re.compile(r"/(?P<group>[\w\-/]+)(@_global_\.(?P<package>[\w\-.]+))?")
RELATIVE = re.compile(r"[\w\-]+(/[\w\-]+)*")


class Unsupported(Exception):
    """A conf tree or choice outside the grammar reproduced here: Hydra composes it."""


@dataclass(frozen=True)
class Entry:
    """One line of a defaults list, its group resolved against the config that holds it."""

    kind: str  # "self", "config" (`- name`), "group" (`group: option`), "override"
    path: str  # "config": the config; "group"/"override": the group; "self": unused ("")
    option: str | None = None


def compose(root: Path, choices: list[str]) -> Any:
    """The job config Hydra composes from conf/ (`root`) and these `group=option` choices (the
    `hydra` node left out, struct mode on), or None where Hydra must decide."""
    try:
        return _compose(root, choices)
    except Exception:  # outside the grammar, or a file YAML or OmegaConf refuses: Hydra words it
        return None


def _compose(root: Path, choices: list[str]) -> Any:
    from omegaconf import OmegaConf, open_dict

    order = _merge_order(root, _choices(root, choices))
    cfg = OmegaConf.create()
    for path, package in order:
        data, _ = _read(root, path)
        # A new config from the file's data (OmegaConf copies it), the primary's `hydra` left out.
        loaded = OmegaConf.create({k: v for k, v in data.items() if path != "config" or k != HYDRA})
        if package:
            placed = OmegaConf.create()
            OmegaConf.update(placed, package, loaded, merge=False)
            loaded = placed
        cfg.merge_with(loaded)
    with open_dict(cfg):
        cfg.pop(HYDRA, None)
    OmegaConf.set_struct(cfg, True)
    return cfg


def _choices(root: Path, choices: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for choice in choices:
        group, _, option = choice.partition("=")
        if not option or not (root / group / f"{option}.yaml").is_file():
            raise Unsupported(choice)  # Hydra's message names what is missing
        out[group] = option
    return out


def _merge_order(root: Path, chosen: dict[str, str]) -> list[tuple[str, str]]:
    """(config path, package) of every config of the tree, in the order Hydra merges them."""
    overrides = dict(chosen)  # group → option; the command line's first: they win
    used: set[str] = set()
    reached: set[str] = set()
    order = _expand(root, "config", "", "", overrides, used, set(), reached)
    if set(overrides) - used:
        raise Unsupported("an override that no default uses")  # Hydra: "Could not override …"
    return order


def _expand(
    root: Path,
    path: str,
    group: str,
    package: str,
    overrides: dict[str, str],
    used: set[str],
    seen: set[str],
    reached: set[str],
) -> list[tuple[str, str]]:
    """The merge order below config `path`; `seen`: the configs above it, `reached`: the groups
    the tree has chosen an option of so far."""
    if path in seen:
        raise Unsupported(f"{path} includes itself")
    entries = _defaults(root, path, group)
    if not entries:
        return [(path, package)]
    if not any(e.kind == "self" for e in entries):
        raise Unsupported(f"{path}: a defaults list without _self_")
    for entry in entries:  # a config's overrides are registered before any of its entries is expanded
        if entry.kind == "override" and entry.path not in overrides:
            overrides[entry.path] = entry.option  # type: ignore[assignment]  # None: the group is left out
    parts: list[list[tuple[str, str]]] = []
    for entry in reversed(entries):  # Hydra visits them last to first
        if entry.kind == "self":
            parts.append([(path, package)])
        elif entry.kind == "config":
            parts.append(_expand(root, entry.path, group, package, overrides, used, seen | {path}, reached))
        elif entry.kind == "group":
            if entry.path in reached:
                raise Unsupported(f"{entry.path} chosen twice")  # Hydra: "Multiple values for …"
            reached.add(entry.path)
            option = entry.option
            if entry.path in overrides:
                option = overrides[entry.path]
                used.add(entry.path)
            if option is None:
                parts.append([])
                continue
            child_package = entry.path.replace("/", ".")
            child = f"{entry.path}/{option}"
            parts.append(_expand(root, child, entry.path, child_package, overrides, used, seen | {path}, reached))
    return [item for part in reversed(parts) for item in part]


def _defaults(root: Path, path: str, group: str) -> list[Entry]:
    """The defaults list of config `path` (in group `group`), Hydra's own entries left out."""
    _, raw = _read(root, path)
    overridden = False
    for item in raw:  # Hydra's rules for the list itself, Hydra's own entries included
        override = isinstance(item, dict) and any(str(k).startswith("override ") for k in item)
        if overridden and not override and item != SELF:
            raise Unsupported(f"{path}: an override before another entry")  # "Overrides must be at the end"
        overridden = overridden or override
    if raw.count(SELF) > 1:
        raise Unsupported(f"{path}: _self_ twice")
    entries = []
    for item in raw:
        entry = _entry(item, group)
        if entry is not None:
            entries.append(entry)
    return entries


def _entry(item: Any, group: str) -> Entry | None:
    if isinstance(item, str):
        if item == SELF:
            return Entry("self", "")
        if not re.fullmatch(r"[\w\-]+", item):
            raise Unsupported(item)
        return Entry("config", f"{group}/{item}" if group else item)
    if not isinstance(item, dict) or len(item) != 1:
        raise Unsupported(str(item))
    ((key, option),) = item.items()
    if option is not None and (not isinstance(option, str) or not re.fullmatch(r"[\w\-]+", option)):
        raise Unsupported(str(item))  # a list of options, an interpolation, `???`
    override = key.startswith("override ")
    name = key.removeprefix("override ").strip()
    target = _group_path(name, group)
    if target is None:
        return None  # Hydra's own groups (`override hydra/job_logging: …`)
    if override:
        return Entry("override", target, option)
    if name.startswith("/"):
        raise Unsupported(key)
    if target == "protocol" and option is None:
        return None  # `protocol: null`: no study unless one is chosen (the front door leaves those to Hydra)
    return Entry("group", target, option)


def _group_path(name: str, group: str) -> str | None:
    """The group an entry names, from the root; None for Hydra's own."""
    found = ABSOLUTE.fullmatch(name)
    if found:
        target = found.group("group")
        package = found.group("package")
        if package is not None and package != target.replace("/", "."):
            raise Unsupported(name)  # placed elsewhere than its own package
        if package is None and group and target.split("/")[0] != HYDRA:
            raise Unsupported(name)  # Hydra places it under the naming config's package (`user@participant.user`)
    elif RELATIVE.fullmatch(name):
        target = f"{group}/{name}" if group else name
    else:
        raise Unsupported(name)  # `optional`, `@package`, an interpolation
    return None if target.split("/")[0] == HYDRA else target


# Each file as read, keyed by its path, size and modification time (an edited file is read again).
_LOADED: dict[tuple[str, int, int], tuple[dict[str, Any], list[Any]]] = {}


def _read(root: Path, path: str) -> tuple[dict[str, Any], list[Any]]:
    """(the data without its defaults list, that list) of `<root>/<path>.yaml`, read as Hydra
    reads it (OmegaConf's YAML loader): not to be changed by the caller."""
    file = root / f"{path}.yaml"
    try:
        stat = file.stat()
        key = (str(file), stat.st_size, stat.st_mtime_ns)
        if key in _LOADED:
            return _LOADED[key]
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise Unsupported(str(exc)) from None
    if "@package" in text[:512]:
        raise Unsupported(f"{path}: a @package header")
    import yaml

    data = yaml.load(text, Loader=_loader())
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise Unsupported(f"{path}: not a mapping")
    raw = data.pop("defaults", [])
    if not isinstance(raw, list):
        raise Unsupported(f"{path}: defaults is not a list")
    _LOADED[key] = (data, raw)
    return data, raw


@functools.cache
def _loader() -> Any:
    """OmegaConf's YAML loader class (the one OmegaConf.load, and so Hydra, reads a file with)."""
    from omegaconf._utils import get_yaml_loader

    return get_yaml_loader()
