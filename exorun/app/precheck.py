"""A value its own key's check refuses, judged from the command line before Hydra composes
anything: `exorun bandit.alpha=-1` is answered in a fraction of a second instead of after a
full composition.

Two kinds of key are judged here, with the very check the composed config gets:
- a field of a component's settings class (`bandit.alpha`, `model.min_confidence`): the class
  that the chosen option's file names with `_target_` (the option from the command line, else
  conf/config.yaml's default), and the field's own check;
- a key of exorun.app.ranges's table (`session.trial_walk_s`, `hardware.safety.torque_limit_nm`).

This only ever refuses earlier; it never accepts. Whatever it cannot judge alone (an
interpolation, a list, a nested section, a rule between keys, a key a protocol or another config
folder could change) it leaves to the composed config's validation, which checks everything again.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
from pathlib import Path
from typing import Any

from exorun.errors import ConfigError

COMPONENTS = ("framework", "bandit", "model", "camera", "asr")  # exorun.app.config.COMPONENTS
# A flag other than these changes where the config comes from (`--config-dir`) or asks Hydra for
# something other than a run (`--cfg job`, `--info`): Hydra alone decides then.
RUN_FLAGS = ("-m", "--multirun")
_INT = re.compile(r"[+-]?\d+")
_FLOAT = re.compile(r"[+-]?(\d+\.\d*|\.\d+|\d+)([eE][+-]?\d+)?|[+-]?\d+\.?\d*[eE][+-]?\d+")
_PLAIN = re.compile(r"[A-Za-z0-9_.+\-]+")
_TARGET = re.compile(r"^_target_:\s*([A-Za-z_][\w.]*)\s*(#.*)?$", re.MULTILINE)
_DEFAULT = re.compile(r"^\s*-\s*(\w+):\s*(\w+)", re.MULTILINE)
_BASE = re.compile(r"^defaults:\s*\n\s*-\s*([\w-]+)\s*$", re.MULTILINE)


def refused_value(argv: list[str], root: Path) -> str | None:
    """The message of the first `key=value` whose own check refuses it, else None."""
    if any((a.startswith("-") and a not in RUN_FLAGS) or a.lstrip("+~").startswith("hydra.searchpath") for a in argv):
        return None
    pairs = [a.partition("=") for a in argv if not a.startswith(("-", "+", "~")) and "=" in a]
    choices = dict(config_defaults(root))
    choices.update({k: v for k, _, v in pairs})
    # A protocol or a resumed run decides its sessions' options itself: only context-free keys then.
    components = choices.get("protocol") in (None, "null") and choices.get("resume") in (None, "null")
    for key, _, raw in pairs:
        parsed = plain_value(raw)
        if parsed is UNKNOWN:
            continue
        try:
            _check(key, parsed, choices, root, components)
        except ConfigError as exc:
            return str(exc)
    return None


UNKNOWN = object()


def plain_value(raw: str) -> Any:
    """A plain scalar as Hydra's override grammar reads it; UNKNOWN for anything else (lists,
    quotes, interpolations, sweeps), which Hydra parses and the composed config judges."""
    if not _PLAIN.fullmatch(raw):
        return UNKNOWN
    low = raw.lower()
    if low in ("true", "false"):
        return low == "true"
    if low == "null":
        return None
    if ("_" in raw and raw.lstrip("+-")[:1].isdigit()) or re.match(r"[+-]?0\d", raw):
        return UNKNOWN  # `1_000`, `007`, `01e3`, `00.5`: Hydra's number grammar (a string), not Python's
    if _INT.fullmatch(raw):
        return int(raw)
    if _FLOAT.fullmatch(raw):
        return float(raw)
    return raw


def _check(key: str, value: Any, choices: dict[str, str], root: Path, components: bool) -> None:
    from exorun.app.ranges import FIXED

    if key in FIXED:
        FIXED[key](key, value)
        return
    section, _, name = key.partition(".")
    if not components or section not in COMPONENTS or not name or "." in name or name in ("kind", "_target_"):
        return
    cls = _settings_class(root / section, choices.get(section, ""))
    if cls is None:
        return
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    if name not in fields:
        raise ConfigError(
            f"`{cls.key(name)}` is not a setting of {cls.__qualname__}; its keys are: {', '.join(fields)}."
        )
    check = fields[name].metadata.get("check")
    if check is not None:
        check(cls.key(name), value)


def _settings_class(group: Path, option: str, depth: int = 0) -> Any:
    """The settings class an option's file names (or the base option it extends names)."""
    path = group / f"{option}.yaml"
    if not option or depth > 4 or not path.is_file():
        return None
    text = path.read_text(encoding="utf-8")
    target = _TARGET.search(text)
    if target is None:
        base = _BASE.search(text)
        return _settings_class(group, base.group(1), depth + 1) if base else None
    module, _, name = target.group(1).rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError):
        return None  # the composed config's check names a target that cannot be imported


def config_defaults(root: Path) -> list[tuple[str, str]]:
    """conf/config.yaml's `defaults:` group choices (`- framework: f3`), read as text."""
    config = root / "config.yaml"
    if not config.is_file():
        return []
    lines = config.read_text(encoding="utf-8").splitlines()
    try:
        start = lines.index("defaults:")
    except ValueError:
        return []
    out = []
    for line in lines[start + 1 :]:
        if line and not line.startswith((" ", "#")):
            break  # the next top-level key: the list has ended
        match = _DEFAULT.match(line)
        if match:
            out.append((match.group(1), match.group(2)))
    return out
