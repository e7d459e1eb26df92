# Ablation: F2 with F3's full feedback loop — isolates the loop from the bandit.
defaults:
  - f2
  - _self_
name: f2_loop
max_iterations: 6
