"""The config reference stays true to the config."""

import re
from pathlib import Path

import pytest
from omegaconf import OmegaConf

DOC = (Path(__file__).resolve().parent.parent / "docs" / "config.md").read_text()
FREE_FORM = ("preferences", "task_lean_deg", "phrases")  # keyed by task or topic: documented as <task>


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
    for path in [*files, *repo.glob("tests/*.py"), *repo.glob("bench/*")]:
        text = path.read_text(encoding="utf-8", errors="replace")
        for word in outside:
            assert word not in text, f"{path.relative_to(repo)} refers to {word}"
