# The simulator's camera: a synthetic egocentric frame of the current scene.
_target_: exorun.sim.camera_settings.SimCameraSettings
kind: sim
size: 160      # pixels per side
