"""The `exorun` command's front door: answers what needs no composition — `--help`, an unknown
config choice, a value its own key's check refuses (exorun.app.precheck) — before Hydra, torch or
MLflow are imported; then a value refused against another key, on the config Hydra composed earlier
for the same group choices (exorun.app.composed); then hands over to exorun.app.cli.

Importing Hydra and the composition root costs a second or more on a small board; `exorun --help`
and a typo in `framework=f9` should not. Everything else (composition, validation, running) is
exorun.app.cli's, unchanged.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from exorun.app.composed import refused_config
from exorun.app.forkserver import early_preload
from exorun.app.forkserver import start as start_forkserver
from exorun.app.groups import conf_dir, groups, unknown_choice
from exorun.app.precheck import refused_value


def help_text(root: Path) -> str:
    """The header and footer of conf/config.yaml's `hydra.help`, and the groups with their options."""
    header, footer = _help_parts(root / "config.yaml")
    lines = [
        header.rstrip(),
        "",
        "== Configuration groups ==",
        "Compose your configuration from those groups (group=option)",
        "",
    ]
    lines += [f"{g}: {', '.join(o)}" for g, o in groups(root).items()]
    lines += [
        "",
        "== Config ==",
        "Override anything in the config (foo.bar=value); `exorun --cfg job` prints the composed config.",
        "",
        footer.rstrip(),
    ]
    return "\n".join(lines) + "\n"


def _help_parts(config: Path) -> tuple[str, str]:
    """hydra.help.header/footer, read as text (no YAML parser: this path imports nothing heavy)."""
    text = config.read_text(encoding="utf-8")
    return _block(text, "    header: |"), _block(text, "    footer: |")


def _block(text: str, marker: str) -> str:
    lines = text.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.rstrip() == marker)
    except StopIteration:
        return "exorun"
    out = []
    for line in lines[start + 1 :]:
        if line.strip() and not line.startswith(" " * 6):
            break
        out.append(line[6:])
    return "\n".join(out).strip("\n")


NON_FINITE = {
    "nan",
    "+nan",
    "-nan",
    "inf",
    "+inf",
    "-inf",
    "infinity",
    "+infinity",
    "-infinity",
    ".nan",
    ".inf",
    "-.inf",
}


def non_finite(argv: list[str]) -> str | None:
    """`key=nan` / `key=inf`: never a valid setting anywhere in exorun's config."""
    for arg in argv:
        key, sep, value = arg.partition("=")
        if sep and not arg.startswith("-") and value.strip().lower() in NON_FINITE:
            return f"`{key.lstrip('+~')}` = {value}: NaN and infinity are never valid settings; give a finite number."
    return None


def main() -> None:
    argv = sys.argv[1:]
    root = conf_dir()
    if argv in (["--help"], ["-h"]):
        sys.stdout.write(help_text(root))
        return
    problem = non_finite(argv)
    if problem is None and root.is_dir():
        problem = unknown_choice(argv, root) or refused_value(argv, root) or refused_config(argv, root)
    if problem is not None:
        sys.stderr.write(f"exorun: ConfigError: {problem}\n")
        sys.exit(2)
    # A pool sweep: its workers' fork server imports while the CLI does. It inherits this process's
    # umask, so first the one exorun.app.cli.main sets: participant data stays private (0600/0700).
    preload = early_preload(argv, root)
    if preload is not None:
        os.umask(0o077)
        start_forkserver(preload)
    from exorun.app.cli import main as full

    full()


if __name__ == "__main__":
    main()
