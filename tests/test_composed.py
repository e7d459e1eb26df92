"""The front door's check of a whole config (exorun.app.composed): the config it builds from the
cache is the one Hydra composes, it refuses what validation refuses with the same message, never
refuses a shipped config, and a cache that is corrupt, off or unwritable only costs speed."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from exorun.app import composed
from exorun.app.composed import CACHE_ENV, config_for, refused_config
from exorun.app.config import COMPONENTS, compose_config
from exorun.app.groups import conf_dir, groups
from tests.test_precheck import full_path_message

ROOT = conf_dir()


@pytest.fixture(autouse=True)
def _own_cache(monkeypatch, tmp_path_factory) -> None:
    """A cache of this module's own, whatever EXORUN_COMPOSE_CACHE says outside (`off` included)."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path_factory.getbasetemp() / "compose-cache"))


# Each refused only against another key (or a settings class's rule between its own fields).
CROSS = [
    ["hardware=mock", "hardware.safety.watchdog_s=0.005"],  # < two ticks at 200 Hz
    ["hardware=mock", "hardware.rate_hz=50", "hardware.safety.watchdog_s=0.03"],  # two ticks at 50 Hz: 0.04 s
    ["hardware=mock", "motor.t_range_nm=[-5.0,5.0]"],  # a list: left to Hydra (None), checked below
    ["hardware=mock", "hardware.controller.lowpass_hz=150"],  # above rate_hz / 2
    ["hardware=exo", "hardware.realtime=false"],
    ["hardware=mock", "hardware.motors.1.side=left"],
    ["hardware=mock", "hardware.motors.1.id=1"],
    ["participant=human", "user=p1"],
    ["user.kind=human"],
    ["participant.voice=espeak"],  # audio needs asr=whisper
    ["asr=whisper", "asr.source.kind=wav"],  # WavSourceSettings.check(): a path is required
]


def _plain(cfg) -> dict:
    return OmegaConf.to_container(cfg, resolve=False)


@pytest.mark.parametrize("argv", CROSS, ids=" ".join)
def test_it_refuses_what_validation_refuses_with_the_same_message(argv: list[str]) -> None:
    expected = full_path_message(argv)
    assert expected, f"{argv} should be refused by validation"
    early = refused_config(argv, ROOT)
    if any("[" in a for a in argv):
        assert early is None  # a list is Hydra's grammar: left to the full path
        return
    assert early == expected
    assert refused_config(argv, ROOT) == expected  # again, from the cache


def _contexts() -> list[list[str]]:
    options = groups(ROOT)
    cases = [["seed=3"], ["hardware=mock", "hardware.rate_hz=500"], ["participant=human", "user.id=P07"]]
    for group in [*COMPONENTS, "hardware", "motor", "user", "track", "tracking", "store"]:
        cases += [[f"{group}={option}", "seed=1"] for option in options[group]]
    return cases


@pytest.mark.parametrize("argv", _contexts(), ids=" ".join)
def test_the_config_it_builds_is_the_one_hydra_composes(argv: list[str]) -> None:
    built = config_for(argv, ROOT)
    assert built is not None
    assert _plain(built) == _plain(compose_config(argv))
    again = config_for(argv, ROOT)  # from the cache this time
    assert _plain(again) == _plain(compose_config(argv))
    if "hardware.rate_hz=500" in argv:  # an interpolation follows the value set on the cached config
        assert again.hardware.imu_rate_hz == 500


@pytest.mark.parametrize("argv", _contexts(), ids=" ".join)
def test_it_refuses_exactly_what_validation_refuses(argv: list[str]) -> None:
    # Most of these are valid; a few are refused by validation itself (hardware=exo needs the
    # lab's CAN bus up): then with the very same message.
    assert refused_config(argv, ROOT) == (full_path_message(argv) or None)


@pytest.mark.parametrize(
    "argv",
    [
        [],  # the defaults
        ["protocol=pilot", "hardware.safety.watchdog_s=0.005"],  # a protocol composes its sessions itself
        ["resume=outputs/x", "seed=1"],
        ["-m", "seed=0,1"],
        ["--cfg", "job", "user.kind=human"],
        ["+extra=1"],
        ["~tracking"],
        ["hydra.searchpath=[file:///x]", "user.kind=human"],
        ["seed=1", "seed=2"],  # Hydra's own error
        ["session.no_such_key=1"],  # Hydra's "Could not override": its message, not ours
        ["session=5"],  # a whole section replaced: the full path words it
        ["session.trial_walk_s=${oc.env:WALK}"],
        ["track.tasks.x=1"],  # a word where a list wants an index: Hydra's "Error merging override"
        ["hardware=mock", "hardware.motors[1].id=1"],  # not Hydra's key grammar (OmegaConf would read it)
        ["hardware=mock", "hydra.run.dir=/tmp/x", "hardware.safety.watchdog_s=0.005"],  # output checks first
        ["hydra.job.chdir=true", "user.kind=human"],  # exorun's own refusal of the key comes first
        ["user=null", "seed=1"],  # a required group left empty: the CLI's own message
        ["participant=human", "user=human", "store=lab", "user.id=01e3"],  # Hydra reads `01e3` as a string
    ],
    ids=lambda a: " ".join(a) or "defaults",
)
def test_what_it_cannot_reproduce_is_left_to_the_full_path(argv: list[str]) -> None:
    assert config_for(argv, ROOT) is None


def test_an_unwritable_launch_folder_is_said_first_as_on_the_full_path(monkeypatch, tmp_path: Path) -> None:
    # The full path checks where the run will go before Hydra composes: so does the early check.
    locked = tmp_path / "ro"
    locked.mkdir()
    monkeypatch.chdir(locked)
    locked.chmod(0o500)
    try:
        message = refused_config(["hardware=mock", "hardware.safety.watchdog_s=0.005"], ROOT) or ""
    finally:
        locked.chmod(0o700)
    if os.geteuid() == 0:  # root writes anywhere: the watchdog is what is refused
        assert "watchdog_s" in message
    else:
        assert message.startswith("cannot write into")


def test_a_corrupt_entry_is_composed_again(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    argv = ["hardware=mock", "hardware.safety.watchdog_s=0.005"]
    expected = refused_config(argv, ROOT)
    (entry,) = tmp_path.glob("*.json")
    entry.write_text('{"session": {"trial_walk', encoding="utf-8")  # cut off mid-write
    assert refused_config(argv, ROOT) == expected
    assert entry.read_text(encoding="utf-8").endswith("}")  # rewritten whole
    entry.write_text("[1, 2]", encoding="utf-8")  # valid JSON, not a config
    assert refused_config(argv, ROOT) == expected


def test_off_and_unwritable_caches_only_cost_speed(monkeypatch, tmp_path: Path) -> None:
    argv = ["participant=human", "user=p1"]
    expected = full_path_message(argv)
    monkeypatch.setenv(CACHE_ENV, "off")
    assert refused_config(argv, ROOT) == expected  # off: composed afresh (exorun.app.defaults_tree)
    blocked = tmp_path / "file"
    blocked.write_text("not a folder", encoding="utf-8")
    monkeypatch.setenv(CACHE_ENV, str(blocked / "cache"))  # cannot be created
    assert refused_config(argv, ROOT) == expected


def test_an_edited_conf_tree_is_composed_anew(tmp_path: Path) -> None:
    root = tmp_path / "conf"
    shutil.copytree(ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    before = composed.conf_digest(root)
    path = root / "hardware" / "exo.yaml"
    path.write_text(path.read_text(encoding="utf-8").replace("watchdog_s: 0.05", "watchdog_s: 0.06"), encoding="utf-8")
    assert composed.conf_digest(root) != before


@pytest.mark.slow
def test_the_front_door_refuses_a_cross_key_value_without_hydra(tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "sys.argv = ['exorun', 'hardware=mock', 'hardware.safety.watchdog_s=0.005']\n"
        "from exorun.app import entry\n"
        "try:\n"
        "    entry.main()\n"
        "except SystemExit as exc:\n"
        "    print('exit', exc.code, sorted(m for m in ('hydra', 'torch', 'mlflow') if m in sys.modules))\n"
    )
    env = {**os.environ, CACHE_ENV: str(tmp_path)}
    runs = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
        for _ in range(2)
    ]
    # The first composes the group choices (exorun.app.defaults_tree), the second reads them back:
    # neither imports Hydra.
    assert all("exit 2 []" in run.stdout for run in runs), [run.stdout for run in runs]
    for run in runs:
        assert "`hardware.safety.watchdog_s` = 0.005 is out of range" in run.stderr
        assert "Traceback" not in run.stderr
    assert len(list(tmp_path.glob("*.json"))) == 1


@pytest.mark.slow
@pytest.mark.parametrize(
    "argv",
    [["hardware=mock", "hardware.safety.watchdog_s=0.005"], ["participant=human", "user=p1"]],
    ids=" ".join,
)
def test_the_front_door_says_what_the_full_cli_says(argv: list[str], tmp_path: Path) -> None:
    env = {**os.environ, CACHE_ENV: str(tmp_path / "cache"), "COLUMNS": "400"}
    run = lambda module: subprocess.run(  # noqa: E731
        [sys.executable, "-m", module, *argv], capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path
    )
    run("exorun.app.entry")  # fills the cache
    early, full = run("exorun.app.entry"), run("exorun.app.cli")
    assert early.returncode == full.returncode == 2
    said = [" ".join(p.stderr.split()) for p in (early, full)]
    assert said[0] == said[1] and said[0].startswith("exorun: ConfigError:")
    assert not (tmp_path / "outputs").exists()  # neither left a directory behind


def test_the_cache_stays_bounded_and_drops_what_a_killed_writer_left(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(composed, "MAX_ENTRIES", 3)
    for i in range(5):
        (tmp_path / f"old{i}.json").write_text("{}", encoding="utf-8")
        os.utime(tmp_path / f"old{i}.json", (1000 + i, 1000 + i))
    stale, fresh = tmp_path / ".tmp-stale.json", tmp_path / ".tmp-fresh.json"
    stale.write_text("{", encoding="utf-8")
    fresh.write_text("{", encoding="utf-8")  # another process writing it right now
    os.utime(stale, (1000, 1000))
    refused_config(["participant=human", "user=p1"], ROOT)  # a miss: composes and stores one entry
    kept = sorted(p.name for p in tmp_path.glob("*.json") if not p.name.startswith("."))
    assert len(kept) == 3 and "old4.json" in kept and "old3.json" in kept  # the newest old ones, and the new
    assert not stale.exists() and fresh.exists()
