"""The `exorun` front door: help and an unknown choice answered without composing anything."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("hydra", "omegaconf", "torch", "mlflow", "numpy", "rich")
PROBE = """
import json, sys
sys.argv = ["exorun", *{args!r}]
from exorun.app.entry import main
code = 0
try:
    main()
except SystemExit as exc:
    code = exc.code
sys.stdout.flush()
print("LOADED " + json.dumps(sorted({{m.split(".")[0] for m in sys.modules}} & set({heavy!r}))), file=sys.stderr)
print("CODE " + str(code), file=sys.stderr)
"""


def _probe(*args: str) -> tuple[str, str, list[str], int]:
    proc = subprocess.run(
        [sys.executable, "-c", PROBE.format(args=list(args), heavy=HEAVY)], capture_output=True, text=True, timeout=60
    )
    lines = proc.stderr.splitlines()
    loaded = json.loads(next(x for x in lines if x.startswith("LOADED "))[7:])
    code = int(next(x for x in lines if x.startswith("CODE "))[5:])
    return proc.stdout, "\n".join(x for x in lines if not x.startswith(("LOADED ", "CODE "))), loaded, code


def test_help_lists_every_group_without_loading_anything_heavy():
    out, _, loaded, code = _probe("--help")
    assert code == 0 and loaded == []
    assert "framework: f1, f2, f2_loop, f3, f3_single" in out and "resume=" in out and "--hydra-help" in out
    assert "protocol: " in out and "two_day_drift" in out and "hardware/imu: lab" in out


def test_an_unknown_choice_is_one_paragraph_before_hydra():
    _, err, loaded, code = _probe("framework=f9", "track.laps=1")
    assert code == 2 and loaded == []
    assert err.count("\n") == 0 and "`framework=f9`" in err and "f4_static" in err


def test_what_the_front_door_cannot_judge_goes_to_hydra():
    from exorun.app.entry import conf_dir, unknown_choice

    root = conf_dir()
    for args in (
        ["framework=f3"],
        ["protocol=studies/x.yaml"],
        ["protocol=null"],
        ["-m", "framework=f1,f3"],
        ["user=p7", "hydra.searchpath=[file:///lab/conf]"],  # another config folder may have p7
        ["seed=range(3)"],
    ):
        assert unknown_choice(args, root) is None, args
    assert unknown_choice(["+user=p9"], root) is not None


def test_a_non_finite_value_is_refused_before_hydra():
    _, err, loaded, code = _probe("session.trial_walk_s=nan")
    assert code == 2 and loaded == [] and "`session.trial_walk_s`" in err and "finite" in err
    from exorun.app.entry import non_finite

    assert non_finite(["bandit.alpha=-Inf"]) and non_finite(["seed=3", "user=p1"]) is None
