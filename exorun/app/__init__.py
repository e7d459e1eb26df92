"""The application layer: the CLIs, config validation, the composition root, the study runner,
the sweep callback and the console UI. Nothing below imports it."""
