"""MLflow runs that compare: a study's summary on its parent run, one column per lap, MLflow's
standard tags, the overrides as an artifact, params a person compares, and the VLM servers'
token counts and timings in the record (docs/tracking.md)."""

import json
from pathlib import Path

import httpx
import pytest

from exorun.interpret.base import InterpreterInput
from exorun.interpret.clients import OllamaChat, OpenAICompatChat, RetryPolicy
from exorun.interpret.guarded import VlmInterpreter
from exorun.interpret.rules import RulesInterpreter
from exorun.tracking.mlflow_tracker import (
    comparable_params,
    flatten,
    lap_metrics,
    overridden_keys,
    study_metrics,
)
from exorun.types import Params

STANDARD_TAGS = ("mlflow.source.git.commit", "mlflow.user", "mlflow.source.name", "mlflow.runName")
MAX_PARAMS = 80  # a default session had 134 before params were trimmed; it has 65


@pytest.mark.slow
def test_a_study_logs_runs_that_compare(cli, tmp_path):
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/m.db"
    cli(
        "protocol=pilot_flat",
        "study.frameworks=[f3]",
        "study.participants=[p1,p2]",
        "track.laps=1",
        f"tracking.uri={uri}",
        timeout=300,
    )
    client = MlflowClient(tracking_uri=uri)
    runs = client.search_runs([client.get_experiment_by_name("exorun").experiment_id])
    (parent,) = [r for r in runs if r.data.tags.get("kind") == "study"]
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id]
    assert len(children) == 2 and len(runs) == 3
    (study_dir,) = tmp_path.glob("outputs/*/*_study_pilot_flat")
    summary = json.loads((study_dir / "summary.json").read_text())

    # the parent's metrics, read back through the client: the summary, one value each
    metrics = client.get_run(parent.info.run_id).data.metrics
    lap_1 = summary["frameworks"]["f3"]["lap_1"]
    assert metrics["f3.lap_1.one_shot_rate"] == pytest.approx(lap_1["one_shot_rate"])
    assert metrics["f3.lap_1.one_shot_rate.ci95_low"] == pytest.approx(lap_1["ci95"]["one_shot_rate"][0])
    assert metrics["f3.lap_1.one_shot_rate.ci95_high"] == pytest.approx(lap_1["ci95"]["one_shot_rate"][1])
    assert "f3.all.mean_terminal_likert" in metrics
    assert lap_1["freeze_rate"] is None and "f3.lap_1.freeze_rate" not in metrics  # nulls left out
    assert metrics == study_metrics(summary)

    sessions = []
    for child in children:
        data = client.get_run(child.info.run_id).data
        run_dir = study_dir / "sessions" / data.tags["mlflow.runName"]
        lap = json.loads((run_dir / "summary.json").read_text())["laps"]["lap_1"]
        assert data.metrics["lap_1.one_shot_rate"] == pytest.approx(lap["one_shot_rate"])
        assert data.metrics["lap_one_shot_rate"] == data.metrics["lap_1.one_shot_rate"]  # the old key stays
        assert all(data.tags.get(t) for t in STANDARD_TAGS) and data.tags["mlflow.source.name"] == "exorun"
        assert data.tags["mlflow.source.git.commit"] == data.tags["git_commit"]
        assert len(data.params) <= MAX_PARAMS and "None" not in data.params.values()
        assert {"user.id", "framework.name", "seed", "track.laps", "bandit.alpha"} <= data.params.keys()
        assert not any(k.startswith(("user.perception.", "tracking.")) for k in data.params)
        sessions.append(data.tags["session_id"])
    assert len({*sessions, parent.data.tags["session_id"]}) == 3

    artifacts = {a.path for a in client.list_artifacts(parent.info.run_id, ".hydra")}
    assert artifacts == {".hydra/overrides.yaml"}
    assert all(parent.data.tags.get(t) for t in STANDARD_TAGS)
    assert "None" not in parent.data.params.values() and len(parent.data.params) <= MAX_PARAMS


def test_study_metrics_name_every_condition_lap_and_statistic():
    entry = {"difference": 0.25, "ci95": [0.1, 0.4], "participants": 3, "p_value": 0.25, "significant": False}
    summary = {
        "frameworks": {
            "f3·ollama": {"lap_2": {"one_shot_rate": 0.5, "freeze_rate": None, "ci95": {"one_shot_rate": [0.2, 0.7]}}}
        },
        "comparisons": {"f3_lap2_minus_lap1": {"one_shot_rate": entry}},
        "protocol": {"comparisons": {"f3_minus_f1": {"lap_1": {"one_shot_rate": entry, "regret": {"ci95": None}}}}},
    }
    assert study_metrics(summary) == {
        "f3_ollama.lap_2.one_shot_rate": 0.5,
        "f3_ollama.lap_2.one_shot_rate.ci95_low": 0.2,
        "f3_ollama.lap_2.one_shot_rate.ci95_high": 0.7,
        "cmp.f3_lap2_minus_lap1.one_shot_rate": 0.25,
        "cmp.f3_lap2_minus_lap1.one_shot_rate.ci95_low": 0.1,
        "cmp.f3_lap2_minus_lap1.one_shot_rate.ci95_high": 0.4,
        "cmp.f3_lap2_minus_lap1.one_shot_rate.p_value": 0.25,
        "cmp.f3_minus_f1.lap_1.one_shot_rate": 0.25,
        "cmp.f3_minus_f1.lap_1.one_shot_rate.ci95_low": 0.1,
        "cmp.f3_minus_f1.lap_1.one_shot_rate.ci95_high": 0.4,
        "cmp.f3_minus_f1.lap_1.one_shot_rate.p_value": 0.25,
    }
    assert study_metrics({"laps": {"lap_1": {"one_shot_rate": 0.5}}}) == {}  # a session's summary: none


def test_lap_metrics_keep_the_old_key_and_add_one_per_lap():
    rows = lap_metrics(2, {"one_shot_rate": 0.5, "freeze_rate": None, "episodes": 5}, ts=7)
    assert sorted(rows) == sorted(
        [
            ("lap_one_shot_rate", 0.5, 7, 2),
            ("lap_2.one_shot_rate", 0.5, 7, 2),
            ("lap_episodes", 5.0, 7, 2),
            ("lap_2.episodes", 5.0, 7, 2),
        ]
    )


def test_params_keep_what_a_person_compares(tmp_path):
    cfg = {
        "seed": 0,
        "resume": None,
        "user": {"id": "p1", "perception": {"noise_sd": 0.7, "lapse_rate": 0.04}},
        "framework": {"name": "f3", "_target_": "exorun.frameworks.f3.F3Settings"},
        "track": {"laps": 2, "tasks": [{"name": "ramp_ascent", "environment": "indoor"}]},
        "bandit": {"scale_range_pct": [0.0, 30.0]},
        "asr": {"initial_prompt": "more or less help, stronger, weaker, push, " * 3},
        "tracking": {"uri": "sqlite:///x.db"},
    }
    assert len(flatten(cfg)) == 12
    assert comparable_params(cfg) == {
        "seed": "0",
        "user.id": "p1",
        "framework.name": "f3",
        "track.laps": "2",
        "bandit.scale_range_pct": "[0.0, 30.0]",
    }
    # a key the overrides set stays, even in the hidden profile; a group choice names no param
    hydra = tmp_path / "run" / ".hydra"
    hydra.mkdir(parents=True)
    (hydra / "overrides.yaml").write_text("- user=p2\n- +user.perception.noise_sd=0.9\n- tracking.uri=sqlite:///y.db\n")
    keys = overridden_keys(tmp_path / "run")
    assert keys == {"user", "user.perception.noise_sd", "tracking.uri"}
    assert comparable_params(cfg, keys)["user.perception.noise_sd"] == "0.7"
    assert "tracking.uri" not in comparable_params(cfg, keys)  # where a run is recorded is never a param
    # a study's session takes the study's overrides
    session = tmp_path / "run" / "sessions" / "00_p1_f3"
    session.mkdir(parents=True)
    assert overridden_keys(session) == keys and overridden_keys(tmp_path) == frozenset()


# -- the VLM servers' token counts and timings ------------------------------------------------

FAST = RetryPolicy(retries=0, backoff_s=0.01, backoff_max_s=0.01, deadline_s=5)
READING = {
    "parameters_to_change": "none",
    "direction": "none",
    "locomotion_task": "unknown",
    "terrain_grade": "none",
    "exertion_demand": "low",
    "environment": "indoor",
}


def _request() -> InterpreterInput:
    return InterpreterInput("I need more help", 6.0, None, Params(10.0, 0.1), ask_values=False, key="k")


def _openai(*replies: dict) -> VlmInterpreter:
    """An OpenAI-compatible server answering `replies` in turn (httpx.MockTransport: no socket)."""
    queue = list(replies)
    # json.dumps, not httpx's encoder, so a reply may carry a NaN as a noisy server's would
    transport = httpx.MockTransport(lambda request: httpx.Response(200, content=json.dumps(queue.pop(0)).encode()))
    client = OpenAICompatChat("http://127.0.0.1:1/v1", "m", timeout_s=1, retry=FAST, transport=transport)
    return VlmInterpreter(client, RulesInterpreter())


def _completion(content: str, **extra: object) -> dict:
    return {"choices": [{"index": 0, "message": {"role": "assistant", "content": content}}], **extra}


def test_openai_usage_and_llama_cpp_timings_reach_the_record():
    timings = {"prompt_n": 90, "prompt_ms": 120.0, "predicted_n": 30, "predicted_ms": 450.0}
    usage = {"prompt_tokens": 100, "completion_tokens": 32, "total_tokens": 132}
    out = _openai(_completion(json.dumps(READING), usage=usage, timings=timings)).interpret(_request())
    assert out.meta["tokens"] == {"prompt": 100, "completion": 32}  # `usage` first
    assert out.meta["server_s"] == pytest.approx({"prompt_eval_s": 0.12, "eval_s": 0.45})
    # llama.cpp without `usage`: its timings' counts; a re-ask adds to the first ask's
    out = _openai(
        _completion("{not json", timings=timings), _completion(json.dumps(READING), timings=timings)
    ).interpret(_request())
    assert out.meta["attempts"] == 2 and out.meta["tokens"] == {"prompt": 180, "completion": 60}
    assert out.meta["server_s"] == pytest.approx({"prompt_eval_s": 0.24, "eval_s": 0.9})


def test_a_server_that_reports_nothing_or_noise_records_nothing():
    out = _openai(_completion(json.dumps(READING))).interpret(_request())  # vLLM without usage, say
    assert out.meta["tokens"] == {} and out.meta["server_s"] == {}
    noise = {"prompt_tokens": -1, "completion_tokens": "many"}
    out = _openai(
        _completion(json.dumps(READING), usage=noise, timings={"prompt_ms": float("nan"), "predicted_ms": True})
    ).interpret(_request())
    assert out.meta["tokens"] == {} and out.meta["server_s"] == {}


def test_ollama_token_counts_are_recorded_too():
    body = {
        "message": {"role": "assistant", "content": json.dumps(READING)},
        "prompt_eval_count": 80,
        "eval_count": 40,
        "eval_duration": 2_000_000_000,
    }
    transport = httpx.MockTransport(lambda request: httpx.Response(200, json=body))
    client = OllamaChat("http://127.0.0.1:1", "m", timeout_s=1, retry=FAST, transport=transport)
    out = VlmInterpreter(client, RulesInterpreter()).interpret(_request())
    assert out.meta["tokens"] == {"prompt": 80, "completion": 40} and out.meta["server_s"] == {"eval_s": 2.0}


def test_the_docs_name_the_scheme():
    doc = (Path(__file__).resolve().parent.parent / "docs" / "tracking.md").read_text()
    for name in ("f3.lap_2.one_shot_rate", "cmp.f3_minus_f1.lap_1.one_shot_rate", "lap_1.one_shot_rate"):
        assert name in doc
    for tag in STANDARD_TAGS:
        assert tag in doc
