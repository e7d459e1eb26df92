"""Everything simulated: the world, the participant, the gait, the renderer, the simulated camera,
devices and motors. The system under test never imports this package; only the composition
root (`exorun.app.factory`) wires it in, by config."""
