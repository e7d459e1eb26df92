"""The exoskeleton as the session sees it: the `Device` protocol and the real device
(motors, controller, IMU, rate, limits, clock)."""
