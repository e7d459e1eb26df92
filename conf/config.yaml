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

seed: 0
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
