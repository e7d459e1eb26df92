# Python logging inside an exorun job (Hydra applies it as each job starts). The console belongs to
# exorun: a library's INFO lines (faster-whisper per utterance, httpx per request, MLflow and
# Alembic on a new store) written to stdout would tear the progress bar, so every logger but
# exorun's writes to the run's cli.log only. `exorun.*` loggers also reach the console, through
# whatever sys.stderr is when they log (inside the progress display: rich's redirect, which prints
# the line above the bar). Pick Hydra's own with hydra/job_logging=default.
version: 1
formatters:
  file:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
  console:
    format: '%(levelname)s: %(message)s'
handlers:
  console:
    class: exorun.app.ui.ConsoleLogHandler
    formatter: console
  file:
    class: logging.FileHandler
    formatter: file
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
root:
  level: INFO
  handlers: [file]
loggers:
  exorun:
    level: INFO
    handlers: [console]
  # Named so that handlers a library gave its loggers before this job (MLflow's, when a sweep opened
  # the store first) are dropped: their lines go to cli.log with the rest.
  mlflow:
    level: INFO
    propagate: true
  alembic:
    level: INFO
    propagate: true
  # SQLAlchemy logs every SQL statement at INFO.
  sqlalchemy:
    level: WARNING
disable_existing_loggers: false
