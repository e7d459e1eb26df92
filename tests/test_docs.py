"""The config reference stays true to the config."""

import re
from pathlib import Path

from omegaconf import OmegaConf

DOC = (Path(__file__).resolve().parent.parent / "docs" / "config.md").read_text()
FREE_FORM = ("preferences", "task_lean_deg", "phrases")  # keyed by task or topic: documented as <task>


def _leaves(node, prefix=""):
    for key, value in node.items():
        name = f"{prefix}{key}"
        if OmegaConf.is_dict(value) and key not in FREE_FORM:
            yield from _leaves(value, name + ".")
        else:
            yield name


def test_every_config_key_is_documented(make_cfg):
    cfg = make_cfg()
    cfg.tracking = make_cfg("tracking=mlflow").tracking
    documented = set(re.findall(r"`([a-z0-9_]+(?:\.[a-z0-9_]+)*)", DOC))
    missing = [k for k in _leaves(cfg) if k not in documented]
    assert not missing, f"docs/config.md lacks: {missing}"
