# F2 — few-shot recommender (thesis baseline 2): the best-rated prior interaction of this
# participant for the task is shown to the interpreter as an exemplar; one correction.
name: f2
_target_: exorun.frameworks.recommender.ValuesSettings
kind: values
exemplars: true
loop: true
max_iterations: 2      # first proposal + one correction
learn_from: own
