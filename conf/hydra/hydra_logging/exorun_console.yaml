# Python logging outside the jobs: while Hydra composes, launches and sweeps (a job's own is
# job_logging/exorun_console.yaml). Hydra's lines (which job runs which overrides; an optimiser's study
# and best value) stay on the console; a library's INFO lines at that stage (Alembic's "setup
# plugin …" as the optuna sweeper imports it) have no run log to go to and are dropped, while
# their warnings still show. Pick Hydra's own with hydra/hydra_logging=default.
version: 1
formatters:
  simple:
    format: "[%(asctime)s][HYDRA] %(message)s"
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    stream: ext://sys.stdout
root:
  level: WARNING
  handlers: [console]
loggers:
  hydra:
    level: INFO
  hydra_plugins:
    level: INFO
disable_existing_loggers: false
