# The full device path in simulation: MIT codec → python-can virtual bus → two simulated
# AK80-9 motors → TCN biotorque controller → assistance law and safety, in ACCELERATED
# simulated time (no sleeping), driven by the synthetic gait of the simulated participant.
# The real device's config (exo.yaml), with the simulated rig in place of socketcan and the
# lab's IMU board: the controller's inputs are the simulated wearer's gait.
defaults:
  - exo
  - override imu: null
  - _self_
kind: mock
realtime: false
mass_kg: 70.0             # the simulated wearer (scales the biological moment)
can:
  interface: virtual
  channel: null           # null: a private channel per session
