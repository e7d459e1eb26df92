"""A config refused only by a rule between keys, answered without Hydra: the front door sets the
command line's values on the config Hydra composed earlier for the same group choices and runs
exorun.app.config.validate on it.

exorun.app.precheck judges a key on its own (`bandit.alpha=-1`). What it cannot judge is a value
refused against another key: the watchdog's lower bound is two ticks of `hardware.rate_hz`, the
torque limit must fit `motor.t_range_nm`, `participant=human` needs a human `user`. Those need the
whole config, and composing it with Hydra costs a second or more on a small board. Hydra's
composition depends only on the conf tree and the group choices (`hardware=mock`), not on the
values set after it (`hardware.safety.watchdog_s=0.005`), so the composed config is kept per set
of group choices, in a cache keyed by every byte of the conf tree, Hydra's and OmegaConf's
versions and the source of exorun's own composer:

- a hit: the cached config, the command line's values set on it exactly as Hydra's override
  would set them, then the very validation the full path runs, in a fraction of a second;
- a miss: the group choices are composed once, as Hydra composes them but without importing it
  (exorun.app.defaults_tree; Hydra itself where that cannot reproduce the tree exactly), and the
  result is stored for next time.

Like the precheck this only ever refuses earlier, with the message the full path gives; it never
accepts. Whatever it cannot reproduce exactly (a flag, `+key`/`~key`, a `hydra.*` key, a value
that is not a plain scalar, a key the config does not have, a protocol or a resumed run, which
decide their sessions' config themselves) it leaves to the full path, which checks everything
again. Entries are small (a few kB); past MAX_ENTRIES the oldest are removed. A cache that cannot
be written (a read-only home, a full disk) or a corrupt entry read back only costs the speed-up.

`EXORUN_COMPOSE_CACHE` names the cache folder (default `~/.cache/exorun/compose`); `off` turns it
off: each check then composes afresh, and a tree only Hydra can compose is left to the full path
(composing it here with Hydra would only repeat the full path's composition).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import re
import tempfile
import time
from pathlib import Path
from typing import Any

from exorun.app import defaults_tree
from exorun.app.groups import groups
from exorun.app.outputs import NO_VALUE, check_writable
from exorun.app.precheck import UNKNOWN, plain_value
from exorun.errors import ConfigError

CACHE_ENV = "EXORUN_COMPOSE_CACHE"
# Kept entries (a few kB each): past this many, the least recently written go first.
MAX_ENTRIES = 256
STALE_TMP_S = 3600.0  # a temporary file this old was left by a writer that was killed mid-write
# Keys that make the CLI build the config another way: a protocol composes a study's sessions, a
# resumed run uses its own recorded config, `study` is a protocol file's.
OWN_CONFIG = ("protocol", "resume", "study")
_ABSENT = object()
# A key as Hydra's override grammar reads it (OverrideLexer: ID or INT, dot-separated).
KEY = re.compile(r"([A-Za-z_][\w\-]*|\d+)(\.([A-Za-z_][\w\-]*|\d+))*")


def refused_config(argv: list[str], root: Path) -> str | None:
    """The message validation gives the config this command line composes, else None (valid, or
    not judged here: the full path decides)."""
    cfg = config_for(argv, root)
    if cfg is None:
        return None
    from exorun.app.config import validate

    try:
        check_writable(Path.cwd() / "outputs")  # what the full path checks before Hydra, so first here too
        validate(cfg)
    except ConfigError as exc:
        return str(exc)
    except Exception:  # a wrong-shaped section: the full path words it (cli.run_session)
        return None
    return None


def config_for(argv: list[str], root: Path) -> Any:
    """The job config Hydra would compose from this command line, built from the cached
    composition of its group choices; None where that cannot be reproduced exactly."""
    plan = _plan(argv, root)
    if plan is None:
        return None
    choices, values = plan
    cfg = base_config(choices, root)
    if cfg is None:
        return None
    from omegaconf import OmegaConf
    from omegaconf.errors import MissingMandatoryValue

    for key, value in values:
        try:
            existing = OmegaConf.select(cfg, key, default=_ABSENT, throw_on_missing=True)
        except MissingMandatoryValue:
            existing = None  # `???`: the person running it supplies it (`user.id=P07`)
        except Exception:  # e.g. a word where a list wants an index (`track.tasks.x=1`): Hydra's message
            return None
        if existing is _ABSENT or OmegaConf.is_config(existing):
            return None  # Hydra's own message ("Could not override …"), or a whole section replaced
        try:
            OmegaConf.update(cfg, key, value, merge=False)
        except Exception:  # whatever OmegaConf refuses, Hydra words its own way
            return None
    return cfg


def _plan(argv: list[str], root: Path) -> tuple[list[str], list[tuple[str, Any]]] | None:
    """(the group choices, the values to set) of a plain command line, else None."""
    if not argv or any(a.startswith(("-", "+", "~")) or "=" not in a for a in argv):
        return None  # no overrides: the defaults; a flag or an added/deleted key: Hydra decides
    known = groups(root)
    choices: list[str] = []
    values: list[tuple[str, Any]] = []
    seen: set[str] = set()
    for arg in argv:
        key, _, raw = arg.partition("=")
        if key in seen or key.split(".")[0] in OWN_CONFIG:
            return None  # a key given twice: Hydra's error; a protocol or resume: its own config
        seen.add(key)
        if key.split(".")[0].split("/")[0] == "hydra":
            # Hydra's own settings: the output folder's checks, Hydra's own key checks and another
            # config folder (`hydra.searchpath`) all come before validation on the full path.
            return None
        if key in known:
            if raw in NO_VALUE:
                return None  # a required group left empty: the full path's own message
            choices.append(arg)
            continue
        if not KEY.fullmatch(key):
            return None  # not a key Hydra's override grammar reads (`motors[1].id`): its error
        value = plain_value(raw)
        if value is UNKNOWN:
            return None  # a list, a quote, an interpolation, a sweep: Hydra's grammar decides
        values.append((key, value))
    return sorted(choices), values


def base_config(choices: list[str], root: Path) -> Any:
    """The config Hydra composes for these group choices alone: from the cache, else composed and
    stored. None when it cannot be composed (the full path then gives Hydra's message)."""
    from omegaconf import DictConfig, OmegaConf

    path = _entry(choices, root)
    if path is not None and path.is_file():
        try:
            cfg = OmegaConf.create(json.loads(path.read_text(encoding="utf-8")))
        except Exception:  # a corrupt entry read back: compose it again
            cfg = None
        if isinstance(cfg, DictConfig):
            OmegaConf.set_struct(cfg, True)  # as Hydra returns it: an unknown key is refused
            return cfg
    cfg = defaults_tree.compose(root, choices)
    if cfg is None:  # outside the grammar exorun.app.defaults_tree reproduces: Hydra composes it
        if path is None:
            return None  # no cache: Hydra composing here would only repeat the full path's composition
        from exorun.app.config import compose_config

        try:
            cfg = compose_config(choices)
        except ConfigError:
            return None
    if path is not None:
        # JSON, not YAML: parsed in a tenth of the time. Unresolved: `${.rate_hz}` follows an override.
        container = OmegaConf.to_container(cfg, resolve=False)
        text = json.dumps(container)
        if json.loads(text) == container:  # JSON keeps it exactly (it would turn an int key into a string)
            _store(path, text)
    return cfg


def cache_dir() -> Path | None:
    """Where composed configs are kept; None when EXORUN_COMPOSE_CACHE=off."""
    value = os.environ.get(CACHE_ENV, "")
    if value.lower() == "off":
        return None
    return Path(value) if value else Path.home() / ".cache" / "exorun" / "compose"


def conf_digest(root: Path) -> str:
    """Every file of the conf tree (name and bytes), Hydra's and OmegaConf's versions and
    exorun.app.defaults_tree's source: what composition depends on."""
    versions = f"hydra-core {package_version('hydra')} omegaconf {package_version('omegaconf', 'version.py')}"
    h = hashlib.sha256(f"{versions}\n{root.resolve()}\n".encode())
    # And the composer's own code: an entry it composed is not kept past a change to it.
    h.update(hashlib.sha256(Path(defaults_tree.__file__).read_bytes()).digest())
    for path in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


def package_version(package: str, file: str = "__init__.py") -> str:
    """A package's `__version__`, read from its source: importing Hydra (or importlib.metadata) to
    ask would cost much of what the cache saves."""
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        return "absent"
    source = Path(spec.origin).with_name(file)
    try:
        found = re.search(r"^__version__\s*=\s*['\"]([^'\"]+)", source.read_text(encoding="utf-8"), re.M)
    except OSError:
        return "unknown"
    return found.group(1) if found else "unknown"


def _entry(choices: list[str], root: Path) -> Path | None:
    folder = cache_dir()
    if folder is None:
        return None
    key = hashlib.sha256(f"{conf_digest(root)}\n{' '.join(choices)}".encode()).hexdigest()[:32]
    return folder / f"{key}.json"


def _store(path: Path, text: str) -> None:
    """Written whole or not at all (a temporary file renamed over), so a reader never sees half."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _prune(path.parent)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as out:
                out.write(text)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        pass  # a read-only home or a full disk: only the next check's speed-up is lost


def _prune(folder: Path) -> None:
    """Bound the cache: the oldest entries beyond MAX_ENTRIES, and temporary files a killed writer
    left behind, are removed (another process may remove one at the same moment: that is fine)."""
    now = time.time()
    entries = []
    for item in folder.iterdir():
        try:
            mtime = item.stat().st_mtime
            if item.name.startswith(".tmp-"):
                if now - mtime > STALE_TMP_S:
                    item.unlink(missing_ok=True)
            elif item.suffix == ".json":
                entries.append((mtime, item))
        except OSError:
            continue
    for _, item in sorted(entries)[: max(0, len(entries) - MAX_ENTRIES + 1)]:
        item.unlink(missing_ok=True)
