# @package _global_
# The thesis pilot in the FLAT form (before the protocol language; protocols/pilot.yaml is the
# same study written with sessions and blocks, plus its questionnaires). Kept because it is the
# flat form's reference: `study.frameworks`, `study.order: declared|counterbalanced`,
# `study.days`, `study.paired_seeds`, which the tests exercise and studies started with it resume
# under. Three participants, frameworks F1, F2, F3, each over the five-task track × 2 laps,
# calibration once per participant, fixed seed.
#
#   exorun protocol=pilot_flat              # the three pilot profiles p1–p3 (simulated)
#   exorun protocol=pilot_flat cohort=30    # 30 participants drawn from the population model
#
# Participants are SIMULATED (synthetic profiles after thesis Fig 5.3).
defaults:
  - override /track: five_task

seed: 0
track:
  laps: 2

study:
  name: pilot_flat
  participants: [p1, p2, p3]
  frameworks: [f1, f2, f3]
  # declared: every participant runs `frameworks` in the order listed (as in the pilot);
  # counterbalanced: a seeded Latin-square rotation, participant i starts at framework i.
  order: declared
  # Each participant's sessions share a seed, so frameworks meet the same random person
  # (common random numbers: a paired comparison). Participant i gets seed + i.
  paired_seeds: true
  # Days each participant comes back (1–30): every day runs every framework again, the store
  # shared across days; each session gets `user.day` = its day (see protocols/drift.yaml).
  days: 1
  bootstrap_resamples: 2000
  # Population model for cohort=N: participant k starts from profile k mod len(profiles)
  # and every hidden preference, the trunk tilt and the perception weights are jittered.
  population:
    profiles: [p1, p2, p3]
    scale_sd_pct: 3.0
    delay_sd_s: 0.03
    tilt_sd_deg: 2.0
    weight_cv: 0.15
