"""exorun.app.defaults_tree composes conf/ exactly as Hydra does (same keys, same order, same
values, same interpolations left unresolved), for every option of every group, the choices that
reach each other through an `override`, and a sample of whole command lines; and it hands back
(None) what it does not reproduce instead of guessing."""

from __future__ import annotations

import json
import random
import shutil
from pathlib import Path

import pytest
from omegaconf import OmegaConf
from omegaconf.errors import ConfigAttributeError

from exorun.app import defaults_tree
from exorun.app.config import compose_config
from exorun.app.groups import conf_dir, groups
from exorun.errors import ConfigError

ROOT = conf_dir()
GROUPS = {g: o for g, o in groups(ROOT).items() if g != "protocol"}  # a protocol composes a study


def _text(cfg) -> str:
    """Keys in order, values and their types, interpolations as written."""
    return json.dumps(OmegaConf.to_container(cfg, resolve=False))


def _hydra(choices: list[str]) -> str | None:
    try:
        return _text(compose_config(choices))
    except ConfigError:
        return None


def _same_as_hydra(choices: list[str]) -> None:
    mine = defaults_tree.compose(ROOT, choices)
    expected = _hydra(choices)
    if expected is None:
        assert mine is None, f"Hydra refuses {choices}; the composer must leave it to Hydra"
        return
    assert mine is not None, f"{choices}: composed by Hydra, but left to it here"
    assert _text(mine) == expected
    assert OmegaConf.is_struct(mine)  # as Hydra returns it: an unknown key is refused
    with pytest.raises(ConfigAttributeError):
        mine.not_a_key = 1


SINGLE = [[]] + [[f"{g}={o}"] for g, options in GROUPS.items() for o in options]


@pytest.mark.parametrize("choices", SINGLE, ids=lambda c: " ".join(c) or "defaults")
def test_every_option_of_every_group_composes_as_hydra_composes_it(choices: list[str]) -> None:
    _same_as_hydra(choices)


# participant=human overrides `user`; hardware=mock overrides `hardware/imu`: with and against them.
REACHING = [
    ["participant=human"],
    ["participant=human", "user=p2"],
    ["participant=human", "user=human"],
    ["participant=simulated", "user=human"],
    ["hardware=mock", "hardware/imu=lab"],
    ["hardware=exo", "hardware/imu=lab"],
    ["hardware=sim", "hardware/imu=lab"],  # no imu in the sim's tree: Hydra refuses, so must this
    ["framework=f2_loop", "model=nlp", "motor=ak80_9_manual"],  # configs building on another
]


@pytest.mark.parametrize("choices", REACHING, ids=" ".join)
def test_choices_that_reach_each_other_compose_as_hydra_composes_them(choices: list[str]) -> None:
    _same_as_hydra(choices)


def test_a_sample_of_whole_command_lines_composes_as_hydra_composes_them() -> None:
    rng = random.Random(18)
    for _ in range(25):
        choices = [f"{g}={rng.choice(o)}" for g, o in GROUPS.items() if "/" not in g and rng.random() < 0.7]
        _same_as_hydra(choices)


def test_an_option_that_does_not_exist_is_left_to_hydra() -> None:
    assert defaults_tree.compose(ROOT, ["model=gpt9"]) is None
    assert defaults_tree.compose(ROOT, ["model="]) is None


def _tree(tmp_path: Path) -> Path:
    root = tmp_path / "conf"
    shutil.copytree(ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    return root


@pytest.mark.parametrize(
    "file, text",
    [
        ("model/rules.yaml", "# @package _global_\nkind: rules\n"),  # a package header
        ("framework/f2_loop.yaml", "defaults:\n  - f2\nname: f2_loop\n"),  # no _self_
        ("framework/f2_loop.yaml", "defaults:\n  - optional f2\n  - _self_\n"),
        ("hardware/exo.yaml", "defaults:\n  - _self_\n  - imu: [lab]\n"),  # an options list
        ("hardware/exo.yaml", "defaults:\n  - _self_\n  - imu: ${oc.env:IMU}\n"),
        ("participant/human.yaml", "defaults:\n  - override /user@somewhere: human\n  - _self_\n"),
        ("config.yaml", "- a list\n"),
        ("model/rules.yaml", "kind: [rules\n"),  # not YAML
        ("model/rules.yaml", "kind: rules\nkind: again\n"),  # a key twice (OmegaConf's loader refuses it)
        # Hydra places an absolute group named without a package under the naming config's package
        # (`user@participant.user`), and refuses this override.
        ("participant/human.yaml", "defaults:\n  - override /user: human\n  - _self_\nkind: human\n"),
        ("framework/f2_loop.yaml", "defaults:\n  - _self_\n  - f2\n  - _self_\n"),  # _self_ twice
        ("hardware/mock.yaml", "defaults:\n  - override imu: null\n  - exo\n  - _self_\n"),  # override first
        ("hardware/exo.yaml", "defaults:\n  - _self_\n  - imu: lab\n  - imu: lab\n"),  # a group twice
    ],
)
def test_what_it_does_not_reproduce_is_left_to_hydra(tmp_path: Path, file: str, text: str) -> None:
    root = _tree(tmp_path)
    (root / file).write_text(text, encoding="utf-8")
    choices = {"model": "model=rules", "framework": "framework=f2_loop", "participant": "participant=human"}
    choice = choices.get(file.split("/")[0], f"hardware={Path(file).stem if 'mock' in file else 'exo'}")
    assert defaults_tree.compose(root, [choice]) is None


def test_an_override_no_default_uses_is_left_to_hydra(tmp_path: Path) -> None:
    root = _tree(tmp_path)
    text = (root / "participant/human.yaml").read_text(encoding="utf-8")
    (root / "participant/human.yaml").write_text(text.replace("/user@_global_.user", "/camera_rig"), encoding="utf-8")
    assert defaults_tree.compose(root, ["participant=human"]) is None


def test_an_edited_file_is_read_again(tmp_path: Path) -> None:
    root = _tree(tmp_path)
    assert defaults_tree.compose(root, ["hardware=exo"]).hardware.safety.watchdog_s == 0.05
    path = root / "hardware" / "exo.yaml"
    path.write_text(path.read_text(encoding="utf-8").replace("watchdog_s: 0.05", "watchdog_s: 0.06 "), encoding="utf-8")
    assert defaults_tree.compose(root, ["hardware=exo"]).hardware.safety.watchdog_s == 0.06
