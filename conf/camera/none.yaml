# No camera: the interpreter relies on the transcript and the IMU.
kind: none
