# Control: F3's arms, direction mask and loop, with bandits that never learn (a seeded uniform
# draw inside the mask). Run it beside F3 on the same participants and seeds: a lap-over-lap gain
# it shows too needs no learning.
defaults:
  - f3
  - _self_
name: random_mask
_target_: exorun.frameworks.f3.RandomInMaskSettings
