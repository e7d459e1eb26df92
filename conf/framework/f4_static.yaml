# Control: F4's prior, reading of requests, sampling and pre-emption, with nothing ever learnt
# (no rating, no earlier request). Run it beside F4 on the same participants and seeds: what it
# gains across laps needs no learning.
defaults:
  - f4
  - _self_
name: f4_static
_target_: exorun.frameworks.f4.F4WithoutLearningSettings
