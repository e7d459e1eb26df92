# exorun: one session = participant × track × framework × interpreter × speech × hardware.
# A group that builds a component (framework, bandit, model, camera, asr, participant.espeak)
# names with `_target_` the settings class that checks its keys and builds it (exorun.settings).
defaults:
  - user: p1                # who: the id and, when simulated, the hidden profile (p1, p2, p3)
  - participant: simulated  # how they answer: the simulator, or `human` (selects user=human)
  - track: five_task
  - framework: f3
  - bandit: linucb
  - model: rules
  - camera: sim
  - asr: text
  - hardware: sim
  - motor: ak80_9_v2_0
  - store: run
  - tracking: mlflow
  - _self_
  # A study protocol (protocols/*.yaml) composes many sessions: `exorun protocol=pilot`.
  - protocol: null
  # Third-party libraries log to the run's cli.log only; the console is exorun's (and Hydra's).
  - override hydra/job_logging: exorun_console
  - override hydra/hydra_logging: exorun_console

seed: 0
# Threads of numpy's BLAS, OpenMP and torch in a session's process (exorun/app/threads.py): one, so
# that sweep and study workers do not oversubscribe a small machine's cores; null: the libraries' own.
threads: 1
# Path of an earlier run directory to resume (see README "Resuming a killed session").
resume: null
# With a protocol: run it on N simulated participants drawn from its population model.
cohort: null
# Set by a protocol file (protocols/*.yaml); null runs one session.
study: null

session:
  initial_scale_pct: 15.0
  initial_delay_s: 0.15
  imu_capture_s: 2.0
  task_walk_s: 2.0        # walking on a task before the participant decides to start an episode
  trial_walk_s: 3.0       # walking with new parameters before rating them
  calibration_s: 10.0
  recalibrate: false
  # Ask back instead of guessing (docs/clarification.md): an unclear request gets a short question
  # ("stronger or weaker?") before a policy step is spent on it. On by default: a question costs
  # the participant a few seconds, a guessed step costs a walk, a rating and a policy update learnt
  # from a misreading. It changes nothing where there is no doubt: `model=rules` never sets
  # `clarify` and reports full confidence, and typed text (`asr=text`) carries no ASR measures.
  clarify:
    enabled: true
    max_questions: 2            # per iteration; still unclear: no change, the episode goes on
    # The interpreter's confidence below this is asked about: model=nlp's own threshold for
    # withholding a reading (model.min_confidence), so the two agree out of the box.
    min_confidence: 0.4
    # faster-whisper's measures of an utterance it did hear (asr=whisper). Whisper's own defaults
    # for a doubtful decode; the ASR re-prompts first when no_speech_prob > asr.no_speech_threshold
    # AND avg_logprob < asr.min_avg_logprob, so these catch one doubtful measure at a time.
    min_avg_logprob: -1.0
    max_no_speech_prob: 0.6
    max_compression_ratio: 2.4  # above it the transcript repeats itself (a hallucination)
    tts: false                  # participant=human: also speak the question with espeak-ng (required then)

# What an optimising sweeper (`exorun -m hydra/sweeper=optuna ...`, docs/sweeps.md) is given as each
# job's result: one number of its summary. A basic sweep ignores it (each job keeps its summary.json).
objective:
  metric: lap_last.mean_terminal_likert  # <lap>.<metric>: lap_1 … lap_N, lap_last, (a study) all
  direction: maximize                    # what is better; the optimiser's hydra.sweeper.direction must agree
  condition: null                        # a study: whose numbers (one of its conditions, e.g. f3)

ui:
  progress: true

debug:
  # Fault injection (tests): SIGKILL the process after this many records. Cleared on resume.
  sigkill_after_records: null

hydra:
  run:
    dir: ${exorun.run_dir:${resume},outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}_${exorun.run_name:${oc.select:study.name,null},${oc.select:user.id,participant},${framework.name}}}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
    subdir: ${hydra.job.num}_${exorun.run_name:${oc.select:study.name,null},${oc.select:user.id,participant},${framework.name}}
  output_subdir: ${exorun.hydra_subdir:${resume}}
  job:
    chdir: false
    env_set:
      # MLflow, imported inside a job, would give its loggers a console handler of their own:
      # left alone, its lines reach the run's cli.log like every other library's.
      MLFLOW_CONFIGURE_LOGGING: "false"
  callbacks:
    # Creates the MLflow experiment before parallel jobs start; prints the sweep summary.
    exorun_sweep:
      _target_: exorun.app.sweep.SweepCallback
  help:
    app_name: exorun
    header: |
      exorun — config-driven experiment runner for user-intent-driven personalization of
      hip exoskeletons. Composes a session from config groups and runs it on simulated
      participants (default, offline) or, later, the device.

      Examples:
        exorun                                  # F3 session, simulated participant p1, offline
        exorun framework=f3 user=p3             # another participant
        exorun participant=human user.id=P07 store=lab  # a real participant at the console
        exorun resume=outputs/<date>/<run>      # finish a killed session
        exorun -m user=p1,p2,p3 seed='range(3)' # sweep
        exorun --cfg job                        # print the composed config
        exorun -sc install=bash                 # tab completion
    footer: |
      Config reference: docs/config.md · Record schema: docs/records.md
      Use --hydra-help for Hydra's own flags.
