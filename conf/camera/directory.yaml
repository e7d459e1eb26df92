# Recorded frames replayed in name order: camera.path=/path/to/frames
# by_task: frames in <path>/<task>/ (level_ground_walking/, ramp_ascent/, …)
_target_: exorun.perception.camera.DirectorySettings
kind: directory
path: ???
by_task: true
