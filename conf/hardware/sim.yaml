# Decision-level simulated exoskeleton: clamps parameters, reads the simulated pelvis IMU.
kind: sim
imu_rate_hz: 100.0
scale_max_pct: 30.0
delay_max_s: 0.3
