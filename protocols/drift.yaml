# @package _global_
# The drift scenario (SYNTHETIC): simulated participants whose preferences MOVE, to show
# whether a policy keeps up. Each participant comes back on 3 days and runs every framework
# each day over the five-task track × 2 laps, with one participant store across the days (the
# policy rebuilds from all earlier days' records; calibration is reused). From day 3 on, every
# task's stable preference is 8 % stronger and 0.05 s later (clipped to 0–30 %, 0–0.3 s), before
# the usual day-to-day jitter: a change point the system under test is not told about.
#
#   exorun protocol=drift cohort=30     # 30 participants drawn from the population model
#   exorun protocol=drift               # the three profiles p1–p3 themselves
#   exorun protocol=drift --dry-run     # the schedule: participant × day × framework
#
# The shift is set here for every participant (`user.perception.shift_*`, hidden from the
# system under test); the cohort draw keeps it. Seeds are paired (participant i gets seed + i on
# every day); the days differ by `user.day`, which keys the day-to-day draw and the simulated
# person's rating and speech noise. The summary numbers laps across days (day 3's lap 1 is study
# lap 5; summary.json's protocol.lap_map). Each learning policy is compared with its no-learning
# control on the same people. Participants are SIMULATED (synthetic profiles after thesis Fig 5.3).
seed: 0

user:
  perception:
    shift_day: 3            # the first day the shifted preference applies on (0 = never)
    shift_scale_pct: 8.0    # added to every task's preferred scale from that day on
    shift_delay_s: 0.05     # added to every task's preferred delay from that day on

study:
  name: drift
  participants: [p1, p2, p3]
  conditions: {framework: [f3, random_mask, f4, f4_static]}
  order: {framework: declared}
  seeds: paired
  blocks:
    day: {framework: $framework, track: five_task, laps: 2}
  sessions:
    - {day: 1, blocks: [{use: day}]}
    - {day: 2, blocks: [{use: day}]}
    - {day: 3, blocks: [{use: day}]}
  analysis:
    compare: framework
    by: [day, lap]
    controls: {f3: random_mask, f4: f4_static}
  bootstrap_resamples: 2000
  population:
    profiles: [p1, p2, p3]
    scale_sd_pct: 3.0
    delay_sd_s: 0.03
    tilt_sd_deg: 2.0
    weight_cv: 0.15
