"""The front door's early check of values (exorun.app.precheck): it refuses exactly what the
composed config's validation refuses, with the same message, and never refuses a value the
shipped configs themselves hold."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import pytest
from omegaconf import OmegaConf

from exorun.app.config import COMPONENTS, compose_config, validate
from exorun.app.groups import conf_dir, groups
from exorun.app.precheck import refused_value
from exorun.app.ranges import FIXED
from exorun.errors import ConfigError

ROOT = conf_dir()

# (context, bad override): each refused by its own key's check alone.
BAD = [
    ([], "bandit.alpha=-1"),
    ([], "bandit.ridge=0"),
    ([], "session.trial_walk_s=-3"),
    ([], "session.calibration_s=1"),
    ([], "session.recalibrate=maybe"),
    ([], "track.laps=0"),
    ([], "seed=-1"),
    ([], "seed=x"),
    ([], "threads=0"),
    (["hardware=mock"], "hardware.safety.torque_limit_nm=500"),
    (["hardware=mock"], "hardware.loop.priority=120"),
    (["hardware=mock"], "hardware.loop.slice_us=50"),
    (["hardware=mock"], "hardware.rate_hz=5"),
    (["model=nlp"], "model.min_confidence=2"),
    (["framework=f4"], "framework.max_iterations=0"),
    (["asr=whisper"], "asr.beam_size=0"),
    ([], "framework.max_iterations=1000"),
    ([], "bandit.no_such_key=1"),
]


def full_path_message(overrides: list[str]) -> str:
    try:
        validate(compose_config(overrides))
    except ConfigError as exc:
        return str(exc)
    return ""


@pytest.mark.parametrize(("context", "bad"), BAD)
def test_it_refuses_what_the_composed_config_refuses_with_the_same_message(context: list[str], bad: str) -> None:
    early = refused_value([*context, bad], ROOT)
    assert early is not None, bad
    if bad == "bandit.no_such_key=1":  # Hydra's struct refuses an unknown key before validation does
        with pytest.raises(ConfigError, match="no_such_key"):
            compose_config([*context, bad])
        assert "is not a setting of BanditSettings" in early
        return
    assert early == full_path_message([*context, bad])


def _as_override(value: Any) -> str | None:
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str) and value and all(c.isalnum() or c in "_.-" for c in value):
        return value
    return None  # lists, sections, paths: the precheck leaves those to the composed config


def _cases() -> list[list[str]]:
    options = groups(ROOT)
    cases = [[], ["hardware=mock"]]
    cases += [[f"{group}={option}"] for group in COMPONENTS for option in options[group]]
    return cases


@pytest.mark.parametrize("context", _cases(), ids=lambda c: " ".join(c) or "defaults")
def test_it_never_refuses_the_values_the_shipped_configs_hold(context: list[str]) -> None:
    cfg = compose_config(context)
    keys = [k for k in FIXED if OmegaConf.select(cfg, k, default="__absent__") != "__absent__"]
    for section in COMPONENTS:
        keys += [f"{section}.{k}" for k in cfg[section] if k not in ("_target_", "kind")]
    checked = 0
    for key in keys:
        parent, _, leaf = key.rpartition(".")
        node = OmegaConf.select(cfg, parent) if parent else cfg
        if OmegaConf.is_missing(node, leaf):
            continue  # `???`: the person running it supplies the value
        value = _as_override(OmegaConf.select(cfg, key))
        if value is None:
            continue
        checked += 1
        assert refused_value([*context, f"{key}={value}"], ROOT) is None, f"{key}={value}"
    assert checked >= 10


@pytest.mark.parametrize(
    "argv",
    [
        ["protocol=pilot", "bandit.no_such_key=1"],  # a protocol chooses its sessions' options itself
        ["--config-dir", "/elsewhere", "bandit.alpha=-1"],  # another folder may change the group
        ["--cfg", "job", "bandit.alpha=-1"],  # printing the config is not running it
        ["hydra.searchpath=[file:///x]", "bandit.alpha=-1"],
        ["bandit.alpha=${oc.env:ALPHA}"],  # an interpolation: only the composed config knows it
        ["bandit.scale_arms=[1,2]"],  # a list
        ["bandit.alpha=-1,0.5"],  # a sweep: each job is checked when the sweep composes it
        ["hardware.can.bitrate=1_000_000"],  # Hydra's number grammar, not Python's
    ],
)
def test_what_it_cannot_judge_alone_is_left_to_the_composed_config(argv: list[str]) -> None:
    assert refused_value(argv, ROOT) is None


def test_the_front_door_answers_without_importing_hydra() -> None:
    code = (
        "import sys\n"
        "sys.argv = ['exorun', 'bandit.alpha=-1']\n"
        "from exorun.app import entry\n"
        "try:\n"
        "    entry.main()\n"
        "except SystemExit as exc:\n"
        "    print('exit', exc.code, sorted(m for m in ('hydra', 'torch', 'mlflow') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "exit 2 []" in out.stdout
    assert "`bandit.alpha` = -1 is out of range" in out.stderr
    assert "Traceback" not in out.stderr


def test_a_sweep_is_refused_early_too() -> None:
    assert "out of range" in (refused_value(["-m", "bandit.alpha=-1", "seed=0,1"], ROOT) or "")


def test_the_ranges_table_and_the_front_door_import_no_numpy_or_multiprocessing() -> None:
    # Both are on the path of every rejected command line; numpy alone is a fifth of its time.
    code = (
        "import sys\nimport exorun.app.entry, exorun.app.ranges\n"
        "print(sorted({'numpy', 'multiprocessing'} & set(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
