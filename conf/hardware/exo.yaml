# The real exoskeleton: MIT codec → socketcan → two AK80-9 motors → TCN biotorque controller →
# assistance law and safety, in real time (Jetson). Bring the bus up first:
#   sudo ip link set can0 up type can bitrate 1000000
# exorun refuses to start while the interface is down.
defaults:
  - _self_
  # The controller's 14 inputs per side come from the lab's IMU/encoder board: `hardware.imu`
  # (hardware/imu/lab.yaml) names a class implementing exorun.hardware.imu.ImuReader.
  - imu: lab
kind: exo
realtime: true
rate_hz: 200.0            # control loop
imu_rate_hz: ${.rate_hz}  # the pelvis IMU is sampled every tick
scale_max_pct: 30.0
delay_max_s: 0.3
mass_kg: 70.0             # the wearer's body mass (scales the biological moment)
can:
  interface: socketcan
  channel: can0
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
loop:                     # the control loop runs in its own process, the sole owner of the CAN bus
  process: true           # false: in the session's process (mock only; for profiling and debugging)
  # Real-time settings of the loop process, taken when the kernel allows them and reported in
  # summary.json (device.process.realtime) either way; only real time uses them.
  priority: 80            # SCHED_FIFO priority 1–99 (0: the ordinary scheduler)
  nice: -10               # the ordinary scheduler's weight (-20…19): its CPU share when FIFO is off or refused
  slice_us: 100           # the ordinary scheduler's time slice (Linux ≥ 6.12; 100–100000, 0: the kernel's): wakes the loop first
  cpu: null               # pin the loop process to this CPU (null: any)
  lock_memory: true       # mlockall: no page faults in the tick path
  gc_freeze: true         # collect once, freeze and disable the garbage collector in the loop
  session_timeout_s: 2.0  # real time: the loop fades to zero and disables the motors when the session is silent this long
  loop_timeout_s: 0.5     # the session stops when the loop has published nothing for this long
  warn_missed_rate: 0.001 # live warning when more than this share of deadlines is missed (real time)
controller:
  weights: null           # null: the packaged SYNTHETIC demo weights
  lowpass_hz: 6.0
