# One image for every capture: camera.path=/path/to/frame.jpg
kind: file
path: ???
