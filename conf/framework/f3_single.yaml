# Ablation: F3's bandit without the loop (single shot) — isolates the bandit from the loop.
defaults:
  - f3
  - _self_
name: f3_single
loop: false
max_iterations: 1
