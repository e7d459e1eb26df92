# The simulator's camera: a synthetic egocentric frame of the current scene.
kind: sim
size: 160      # pixels per side
