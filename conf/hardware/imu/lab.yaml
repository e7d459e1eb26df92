# The lab's IMU/encoder board: a class implementing exorun.hardware.imu.ImuReader (exorun ships
# no ICM-20948 driver), e.g. hardware.imu._target_=your.module.Reader.
_target_: null
