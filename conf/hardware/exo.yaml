# The real exoskeleton on socketcan (Jetson). Bring the bus up first:
#   sudo ip link set can0 up type can bitrate 1000000
# exorun refuses to start while the interface is down.
defaults:
  - mock
  - _self_
kind: exo
realtime: true
can:
  interface: socketcan
  channel: can0
  log: can.blf
# The controller's 14 inputs per side come from the lab's IMU/encoder board: give a class
# implementing exorun.hardware.imu.ImuReader (exorun ships no ICM-20948 driver).
imu:
  _target_: null
