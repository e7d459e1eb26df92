# MLflow tracking. Local default: a SQLite file under outputs/ (relative to the launch dir).
# A team server: tracking.uri=http://host:5000
kind: mlflow
uri: sqlite:///outputs/mlflow.db
experiment: exorun
# auto: a single simulated session is logged after it ends by a detached `exorun-sync`
# process (importing mlflow costs more than such a session computes); sweeps, studies and
# real participants are logged live by a worker thread. Force either with foreground|background.
mode: auto
