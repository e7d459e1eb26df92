"""The config groups of conf/ and their options, read from the folder itself (no Hydra): what the
front door (exorun.app.entry) and the sweep's up-front check (exorun.app.sweep_check) judge a
command line's `group=option` against."""

from __future__ import annotations

from pathlib import Path

# Groups a command line chooses among (`group=option`), and nested ones (`hardware/imu`).
SKIP = {"hydra", "__pycache__"}


def conf_dir() -> Path:
    """conf/ of a source checkout, or the wheel's exorun/conf (as exorun.app.config decides)."""
    here = Path(__file__).resolve().parents[1]
    packaged = here / "conf"
    return packaged if (packaged / "config.yaml").is_file() else here.parent / "conf"


def groups(root: Path) -> dict[str, list[str]]:
    """group → its options (files `<option>.yaml`, hidden ones `_…` left out)."""
    out: dict[str, list[str]] = {}
    for d in sorted(p for p in root.rglob("*") if p.is_dir() and not SKIP & set(p.relative_to(root).parts)):
        options = sorted(f.stem for f in d.glob("*.yaml") if not f.stem.startswith("_"))
        if options:
            out[d.relative_to(root).as_posix()] = options
    return out


def unknown_choice(argv: list[str], root: Path) -> str | None:
    """One paragraph for `group=option` naming an option the group does not have, else None.
    Only plain overrides of a known group are judged; anything else is left to Hydra."""
    if any(a.lstrip("+~").startswith("hydra.searchpath") for a in argv):
        return None  # another config folder may add options: Hydra, which reads it, decides
    known = groups(root)
    for arg in argv:
        if arg.startswith("-") or "=" not in arg:
            continue
        key, _, value = arg.partition("=")
        group = key.lstrip("+~")
        if group not in known or not value or value.startswith(("${", "/")) or "," in value or "(" in value:
            continue
        if value in ("null", "None", "~") or value.endswith((".yaml", ".yml")) or "/" in value:
            continue  # `protocol=null`, `protocol=path.yaml`: the full path of checks decides
        if value not in known[group]:
            return (
                f"`{group}={value}`: {group}/ has no option {value!r}; choose one of: {', '.join(known[group])} "
                "(`exorun --help` lists every group)."
            )
    return None
