"""exorun's Python API, from a fresh interpreter as a notebook would use it."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.slow

SCRIPT = textwrap.dedent(
    """
    import json, sys
    import exorun
    light = not any(m in sys.modules for m in ("hydra", "torch", "mlflow", "pandas"))
    run = exorun.run_session(["tracking=none", "track.laps=1", "user=p2"], run_dir="run")
    data = exorun.load_run("run")
    study = exorun.run_study("two_day_drift", ["cohort=2", "tracking=none", "track.laps=1"], study_dir="study")
    sd = exorun.load_study("study")
    try:
        exorun.run_session(["session.trial_walk_s=nan", "tracking=none"], run_dir="bad")
        refused = None
    except exorun.errors.ConfigError as exc:
        refused = str(exc)
    print("RESULT " + json.dumps({
        "light": light,
        "all": exorun.__all__,
        "laps": list(run.summary["laps"]),
        "records": len(data.records),
        "participants": sorted(data.records.participant.unique().tolist()),
        "columns": sorted(c for c in data.records.columns if c.startswith("params_after.")),
        "conditions": study.summary["protocol"]["conditions"],
        "study_records": len(sd.records),
        "frameworks": sorted(sd.records.framework.unique().tolist()),
        "schedule": len(sd.schedule),
        "answers": len(sd.questionnaires),
        "refused": refused,
    }))
    """
)


def test_the_python_api_runs_and_loads_sessions_and_studies(tmp_path):
    proc = subprocess.run([sys.executable, "-c", SCRIPT], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(next(line for line in proc.stdout.splitlines() if line.startswith("RESULT "))[7:])
    assert out["light"], "import exorun loaded a heavy module"
    assert {"run_session", "run_study", "load_run", "load_study"} <= set(out["all"])
    assert out["laps"] == ["lap_1"] and out["records"] > 0 and out["participants"] == ["p2"]
    assert out["columns"] == ["params_after.delay_s", "params_after.scale_pct"]
    assert out["conditions"] == ["f1", "f3"] and out["frameworks"] == ["f1", "f3"]
    assert out["study_records"] > 0 and out["schedule"] == 18 and out["answers"] == 8
    assert out["refused"] and "session.trial_walk_s" in out["refused"]
    assert not (tmp_path / "bad").exists()
