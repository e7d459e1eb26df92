# @package _global_
# The policy comparison (SYNTHETIC): F1, F2, F2 with the loop, F3 and its no-learning control,
# F4 and its no-learning control, on a cohort of 30 simulated participants over the five-task
# track × 3 laps, every framework on the same people with paired seeds. Run it on evaluation
# seeds 0–999 only (F4's and F3's defaults were chosen on tuning seeds 12000 and 7000):
#
#   exorun protocol=policies seed=0                      # one seed
#   python3 bench/policy_compare.py --seeds 0 1 2        # three seeds, the table, CIs and figures
#
# Participants are SIMULATED (synthetic profiles after thesis Fig 5.3).
defaults:
  - override /track: five_task

seed: 0
cohort: 30
track:
  laps: 3

study:
  name: policies
  participants: [p1, p2, p3]
  frameworks: [f1, f2, f2_loop, f3, random_mask, f4, f4_static]
  order: declared
  paired_seeds: true
  days: 1
  bootstrap_resamples: 1000
  population:
    profiles: [p1, p2, p3]
    scale_sd_pct: 3.0
    delay_sd_s: 0.03
    tilt_sd_deg: 2.0
    weight_cv: 0.15
