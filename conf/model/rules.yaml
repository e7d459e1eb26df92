# Offline keyword + IMU + synthetic-frame interpreter (no model weights, no server).
_target_: exorun.interpret.rules.RulesSettings
kind: rules
slope_deg: 2.5      # |relative pelvis pitch| above this is not level ground
gentle_deg: 2.5
moderate_deg: 5.0
steep_deg: 8.0
