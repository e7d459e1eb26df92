"""exorun.control: TCN biotorque estimator, assistance law, safety, control loop."""
