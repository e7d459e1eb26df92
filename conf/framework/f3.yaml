# F3 — contextual bandit + feedback loop (the thesis's contribution).
name: f3
_target_: exorun.frameworks.f3.F3Settings
kind: bandit
loop: true             # iterate while Likert < 5
max_iterations: 6      # system-side iteration cap per episode
learn_from: own        # own: learn from this framework's interactions only | all
