# One image for every capture: camera.path=/path/to/frame.jpg
_target_: exorun.perception.camera.ImageFileSettings
kind: file
path: ???
