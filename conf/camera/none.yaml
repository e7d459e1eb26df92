# No camera: the interpreter relies on the transcript and the IMU.
_target_: exorun.perception.camera.NoCameraSettings
kind: none
