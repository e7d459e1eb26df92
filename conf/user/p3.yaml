# Simulated participant p3 — thesis Fig 5.3: preferences VARY WITH TASK DEMAND (more help on
# stair and ramp ascent). Like the thesis's user 3, p3 sometimes asks for the wrong delay
# direction. Hidden from the system under test; synthetic profile, not measured data.
id: p3
kind: simulated
day: 1                          # which day of a study this session is (the study sets it; simulator only)
description: varies with task demand
patience_iterations: 3          # gives up on an episode after this many tries (calibrated)
body:
  resting_tilt_deg: 1.5
  task_lean_deg:
    level_ground_walking: 0.0
    ramp_ascent: 6.0
    ramp_descent: -5.0
    stair_ascent: 9.0
    stair_descent: -6.0
  sway_deg: 1.8
  acc_noise_mps2: 0.3
preferences:
  level_ground_walking: {scale_pct: 6.0, delay_s: 0.12}
  ramp_ascent: {scale_pct: 20.0, delay_s: 0.10}
  ramp_descent: {scale_pct: 9.0, delay_s: 0.17}
  stair_ascent: {scale_pct: 27.0, delay_s: 0.07}
  stair_descent: {scale_pct: 11.0, delay_s: 0.15}
perception:                     # how this person feels and rates a setting (exorun.sim.rating)
  scale_weight_per_pct: 0.45   # Likert lost per % beyond the JND
  delay_weight_per_s: 14.0     # Likert lost per s beyond the JND: a tenth of its range costs 0.4 points, scale's 1.35
  scale_jnd_pct: 1.5            # scale errors under this go unnoticed
  delay_jnd_s: 0.02             # delay errors under this go unnoticed (calibrated)
  too_strong_factor: 1.3        # too strong is disliked more than too weak
  too_late_factor: 1.0          # too late vs too early
  contrast_gain: 0.1            # a setting is rated partly against the one walked before it
  noise_sd: 0.7                 # rater noise (Likert points)
  lapse_rate: 0.04              # ratings unrelated to the setting (uniform 1–7)
  fatigue_per_trial: 0.015      # comfort lost per trial walked in the session
  drift_scale_sd_pct: 1.5       # day-to-day variation of the preferred scale (per session)
  drift_delay_sd_s: 0.015       # day-to-day variation of the preferred delay (per session)
  # The drift scenario (synthetic; off here): from day `shift_day` on (0 = never) every task's
  # stable preference moves by the shift, before the day's jitter; within a session the
  # preferred scale moves by the per-trial shift with every trial walked (clipped to 0–30 %, 0–0.3 s).
  shift_day: 0
  shift_scale_pct: 0.0
  shift_delay_s: 0.0
  fatigue_shift_scale_pct_per_trial: 0.0
speech:                         # how they turn it into words (exorun.sim.intent, exorun.sim.speech)
  scale_salience: 0.25         # per point of felt loss, scale comes to mind this much as timing (calibrated: scale errors cost more points, so < 1 gives the thesis's mix)
  perceive_sd: 0.4              # noise on each felt loss when deciding what to say
  p_both: 0.5                  # name both when both are felt the same way
  p_vague: 0.04                 # "it just feels off"
  p_misattribution: 0.08        # blame the parameter that is not the problem (thesis user 3)
  p_wrong_delay_direction: 0.3 # ask for later when earlier is wanted, or the reverse
  small_loss: 1.0               # felt loss under this: "a bit"
  large_loss: 2.5               # felt loss over this: "a lot"
  p_filler: 0.25                # um, uh, okay so
  p_hedge: 0.2                  # I think, maybe
  p_disfluency: 0.1             # it's, it's too early
  p_negation: 0.25              # it's not strong enough
  p_comparison: 0.3             # better than before, but ...
  p_task_mention: 0.2           # on these stairs ...
  p_number: 0.08                # like five percent more
