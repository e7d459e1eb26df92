"""The config reference stays true to the config."""

import re
from pathlib import Path

import pytest
from omegaconf import OmegaConf

DOC = (Path(__file__).resolve().parent.parent / "docs" / "config.md").read_text()
FREE_FORM = ("preferences", "task_lean_deg")  # keyed by task: documented as <task>


def _leaves(node, prefix=""):
    for key in node:
        value = node._get_node(key)._value() if OmegaConf.is_missing(node, key) else node[key]
        name = f"{prefix}{key}"
        if OmegaConf.is_dict(value) and key not in FREE_FORM:
            yield from _leaves(value, name + ".")
        else:
            yield name


@pytest.mark.parametrize(
    "overrides",
    [
        (),
        ("tracking=mlflow",),
        ("hardware=mock",),
        ("model=ollama",),
        ("model=openai_compat",),
        ("framework=f2",),
        ("protocol=pilot",),
        ("protocol=drift",),
        ("camera=directory",),
        ("model=noisy_rules",),
        ("asr=whisper",),
        ("participant=human", "user=human", "store=lab"),
        ("store=shared",),
    ],
)
def test_every_config_key_is_documented(make_cfg, overrides):
    cfg = make_cfg(*overrides)
    documented = set(re.findall(r"`([a-z0-9_]+(?:\.[a-z0-9_]+)*)", DOC))
    documented |= {k for k in re.findall(r"`([a-z0-9_.]+)` / `", DOC)}
    missing = [k for k in _leaves(cfg) if k not in documented and not _covered(k, documented)]
    assert not missing, f"docs/config.md lacks: {missing}"


def _covered(key: str, documented: set[str]) -> bool:
    """`hardware.can.interface` / `.channel` style rows, and list-valued keys."""
    return any(key.startswith(d + ".") for d in documented if d.count(".") >= 1 and d in ("hardware.motors",))


def test_the_project_stands_alone():
    """Docs, code and reports cite the thesis by title, never a file outside the repository."""
    repo = Path(__file__).resolve().parent.parent
    # spelled in pieces so this test is not itself a pointer outside the repository
    outside = tuple(
        "".join(parts) for parts in (("../", "shared"), ("DESIGN", ".md"), ("thesis", ".txt"), ("STYLE", ".md"))
    )
    files = [*repo.glob("*.md"), *repo.glob("docs/*.md"), *repo.glob("protocols/*"), *repo.rglob("exorun/**/*.py")]
    for path in [*files, *repo.glob("tests/*.py"), *repo.rglob("bench/**/*")]:
        if not path.is_file() or path.suffix in (".png", ".npz", ".pdf"):  # folders and figures carry no words
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        for word in outside:
            assert word not in text, f"{path.relative_to(repo)} refers to {word}"


# Dotted names that are not Python paths: Hydra resolvers, the packaged config, a lock file's name.
NOT_MODULES = {"exorun.conf", "exorun.lock", "exorun.run_dir", "exorun.run_name", "exorun.hydra_subdir"}


def test_every_python_path_the_docs_name_exists():
    """README, docs, configs and docstrings name modules and classes by dotted path; each one
    must still import after a file moves (a stale path is the first thing a newcomer trips on)."""
    import importlib

    from exorun.app.config import MOVED

    repo = Path(__file__).resolve().parent.parent
    files = [*repo.glob("*.md"), *repo.glob("docs/*.md"), *repo.rglob("conf/**/*.yaml"), *repo.rglob("exorun/**/*.py")]
    stale = []
    for path in files:
        # not after a dot: `hydra_plugins.exorun.…` is the name Hydra's plugin table is given
        for name in set(re.findall(r"(?<![\w.])exorun(?:\.[A-Za-z_]\w*)+", path.read_text())):
            if name in NOT_MODULES or any(name.startswith(n + ".") for n in NOT_MODULES):
                continue
            if name in MOVED:  # the old path of a moved class, kept so earlier runs resume
                continue
            parts = name.split(".")
            for cut in range(len(parts), 0, -1):  # the longest importable prefix, then attributes
                try:
                    obj = importlib.import_module(".".join(parts[:cut]))
                except ImportError:
                    continue
                try:
                    for attr in parts[cut:]:
                        obj = getattr(obj, attr)
                except AttributeError:
                    stale.append(f"{path.relative_to(repo)}: {name}")
                break
            else:
                stale.append(f"{path.relative_to(repo)}: {name}")
    assert not stale, "names that no longer exist:\n" + "\n".join(sorted(stale))
