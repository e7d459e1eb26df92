# Simulated participant p1 — thesis Fig 5.3: settles at HIGH assistance with SHORT delay.
# Everything under `preferences`, `perception` and `speech` is hidden from exorun's system
# under test; only the simulator reads it. Synthetic profile, not measured data.
id: p1
kind: simulated
description: high assistance, short delay
patience_iterations: 6          # gives up on an episode after this many tries
body:
  resting_tilt_deg: 4.0         # resting trunk tilt: why calibration matters
  task_lean_deg:                # extra forward (+) / backward (−) lean per task
    level_ground_walking: 0.0
    ramp_ascent: 5.5
    ramp_descent: -4.5
    stair_ascent: 8.5
    stair_descent: -5.5
  sway_deg: 1.5
  acc_noise_mps2: 0.25
preferences:                    # hidden preferred (scale %, delay s) per task
  level_ground_walking: {scale_pct: 20.0, delay_s: 0.06}
  ramp_ascent: {scale_pct: 27.0, delay_s: 0.03}
  ramp_descent: {scale_pct: 14.0, delay_s: 0.08}
  stair_ascent: {scale_pct: 30.0, delay_s: 0.02}
  stair_descent: {scale_pct: 17.0, delay_s: 0.07}
perception:                     # Likert points lost per unit error; delay is harder to feel
  scale_weight_per_pct: 0.45    # 5 % off costs ~2 points
  delay_weight_per_s: 14.0      # 0.05 s off costs 0.7 points: delay is harder to feel
  noise_sd: 0.45
speech:
  scale_salience: 1.6           # scale errors are talked about more readily (pilot: 55 % vs 34 %)
  p_both: 0.25
  p_ambiguous: 0.03
  p_wrong_delay_direction: 0.12
