# Simulated participant p3 — thesis Fig 5.3: preferences VARY WITH TASK DEMAND (more help on
# stair and ramp ascent). Like the thesis's user 3, p3 sometimes asks for the wrong delay
# direction. Hidden from the system under test; synthetic profile, not measured data.
id: p3
kind: simulated
description: varies with task demand
patience_iterations: 6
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
perception:
  scale_weight_per_pct: 0.45    # 5 % off costs ~2 points
  delay_weight_per_s: 14.0      # 0.05 s off costs 0.7 points: delay is harder to feel
  noise_sd: 0.5
speech:
  scale_salience: 1.6
  p_both: 0.20
  p_ambiguous: 0.04
  p_wrong_delay_direction: 0.30
