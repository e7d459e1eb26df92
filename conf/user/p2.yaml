# Simulated participant p2 — thesis Fig 5.3: settles at LOW assistance with LONGER delay.
# Hidden from the system under test; synthetic profile, not measured data.
id: p2
kind: simulated
description: low assistance, longer delay
patience_iterations: 6
body:
  resting_tilt_deg: -2.0
  task_lean_deg:
    level_ground_walking: 0.0
    ramp_ascent: 4.5
    ramp_descent: -4.0
    stair_ascent: 7.5
    stair_descent: -5.0
  sway_deg: 1.2
  acc_noise_mps2: 0.25
preferences:
  level_ground_walking: {scale_pct: 6.0, delay_s: 0.22}
  ramp_ascent: {scale_pct: 12.0, delay_s: 0.18}
  ramp_descent: {scale_pct: 3.0, delay_s: 0.26}
  stair_ascent: {scale_pct: 14.0, delay_s: 0.16}
  stair_descent: {scale_pct: 5.0, delay_s: 0.25}
perception:
  scale_weight_per_pct: 0.45    # 5 % off costs ~2 points
  delay_weight_per_s: 14.0      # 0.05 s off costs 0.7 points: delay is harder to feel
  noise_sd: 0.45
speech:
  scale_salience: 1.5
  p_both: 0.20
  p_ambiguous: 0.03
  p_wrong_delay_direction: 0.12
