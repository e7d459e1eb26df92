# The full device path in simulation: MIT codec → python-can virtual bus → two simulated
# AK80-9 motors → TCN biotorque controller → assistance law and safety, in ACCELERATED
# simulated time (no sleeping), driven by the synthetic gait of the simulated participant.
kind: mock
realtime: false
rate_hz: 200.0            # control loop
imu_rate_hz: ${.rate_hz}  # the pelvis IMU is sampled every tick
scale_max_pct: 30.0
delay_max_s: 0.3
mass_kg: 70.0             # the simulated wearer (scales the biological moment)
can:
  interface: virtual
  channel: null           # null: a private channel per session
  bitrate: 1000000
  reply_timeout_s: 0.005
  log: can.blf            # python-can logger format by suffix (.blf, .asc, .log = candump); null: off
motors:
  - {id: 1, side: left, sign: -1.0}
  - {id: 2, side: right, sign: 1.0}
safety:
  torque_limit_nm: 10.0   # hard cut-off (thesis: 10 N·m)
  watchdog_s: 0.05        # no motor reply or IMU sample for this long → zero torque, fault
  fade_s: 0.05            # torque fades to zero over this on stop, SIGINT or an exception
  ramp_s: 1.0             # parameter changes ramp over this
controller:
  weights: null           # null: the packaged SYNTHETIC demo weights
  lowpass_hz: 6.0
