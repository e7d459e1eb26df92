# F1 — single-shot interpreter (thesis baseline 1): the interpreter proposes absolute
# values once; the rating is recorded; no loop, no learning.
name: f1
_target_: exorun.frameworks.recommender.ValuesSettings
kind: values
exemplars: false
loop: false
max_iterations: 1
learn_from: own
