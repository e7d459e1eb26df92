# MLflow tracking. Local default: a SQLite file under outputs/ (relative to the launch dir).
# A team server: tracking.uri=http://host:5000 tracking.allow_remote=true
kind: mlflow
uri: sqlite:///outputs/mlflow.db
# A server off this machine (or a loopback one behind an environment proxy) receives the
# run's artifacts, interactions.jsonl with every transcript among them: opt in explicitly.
allow_remote: false
experiment: exorun
# auto: a single simulated session is logged after it ends by the store's sync worker, a detached
# `exorun-sync --worker` process (importing mlflow costs more than such a session computes, so
# one worker serves many sessions; docs/tracking.md); sweeps, studies and
# real participants are logged live by a worker thread. Force either with foreground|background.
mode: auto
