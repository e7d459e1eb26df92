# F4 — a Bayesian model of each person's preferred setting per task, the feedback loop and
# pre-emptive settings at each task's start (exorun's own policy; docs/policies.md).
# The prior was fitted, and temperature, vague, guards.per_episode and guards.per_session were chosen, on TUNING
# participants only (cohort seed 12000: scripts/fit_f4_prior.py, scripts/tune_f4.py), never on the
# participants or seeds that evaluate it. The rater, statement and other guard values are round
# assumptions set by hand before any run (docs/policies.md).
name: f4
_target_: exorun.frameworks.f4.F4Settings
kind: preference
loop: true               # iterate while Likert < 5
max_iterations: 6        # the same cap as F3
learn_from: own
temperature: 0.3         # exploration: tempered Thompson sampling (1 = Thompson, towards 0 = most probable)
vague: sample            # a request with no direction: sampled as any other (sample) or the belief's best guess (best)
preempt: true            # at each task's start, apply the task's most promising setting
grid_points: 61          # candidate ideals per parameter: 0.5 % and 5 ms apart
prior:                   # the population prior a new participant starts from: fitted by
                         # scripts/fit_f4_prior.py on F3's logs of the TUNING cohort (seed 12000, 24 people)
  scale_pct: {level_ground_walking: 9.7, ramp_ascent: 17.1, ramp_descent: 9.8, stair_ascent: 20.2, stair_descent: 12.5}
  delay_s: {level_ground_walking: 0.142, ramp_ascent: 0.140, ramp_descent: 0.145, stair_ascent: 0.136, stair_descent: 0.155}
  person_sd_pct: 5.7     # how far a person sits from the population, the same way in every task
  task_sd_pct: 3.9       # how far one task's ideal sits from the person's level
  person_sd_s: 0.068
  task_sd_s: 0.050
rater:                   # how a rating falls with the distance from the ideal (an assumption)
  loss_per_pct: 0.4      # Likert points per % beyond the tolerance
  tolerance_pct: 1.5
  loss_per_s: 12.0       # Likert points per s beyond the tolerance
  tolerance_s: 0.02
  noise_sd: 1.0          # rater noise, Likert points
  lapse: 0.05            # ratings unrelated to the setting
statement:               # how a stated direction and amount relate to the ideal
  wrong_scale: 0.1       # share of scale requests pointing the wrong way (misattribution)
  wrong_delay: 0.2       # timing is harder to tell (thesis ch. 5–6)
  softness_pct: 2.0
  softness_s: 0.03
  amount_weight: 0.5     # how much the interpreter's step ("a bit", "a lot") counts
  amount_floor_pct: 3.0
  amount_floor_s: 0.04
guards:
  drop_likert: 2         # a requested change rated ≥ 2 below the setting before contradicts the request
  contradicted_weight: 0.2
  surprise_p: 0.02       # a rating the belief gave < 2 % makes later ratings weigh less
  per_session: 0.1       # evidence weight kept when a new session (day) begins (tuned on the drift protocol, seed 12000)
  per_episode: 1.0       # ... when a new episode begins (1: no forgetting within a session)
