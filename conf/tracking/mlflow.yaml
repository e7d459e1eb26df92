# MLflow tracking. Local default: a SQLite file under outputs/ (relative to the launch dir).
# A team server: tracking.uri=http://host:5000
kind: mlflow
uri: sqlite:///outputs/mlflow.db
experiment: exorun
