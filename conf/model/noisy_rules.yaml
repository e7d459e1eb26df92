# The rules interpreter with the VLM failure modes the thesis observed, injected at these
# rates (seeded), to study their effect offline. Not a model: a fault injector.
defaults:
  - rules
  - _self_
_target_: exorun.interpret.noisy.NoisyRulesSettings
kind: noisy_rules
freeze_rate: 0.138      # F1/F2: names a change, proposes the current values (thesis: 13.8 %)
ignore_imu_rate: 0.2    # task read from the frame alone (ramps look level, stairs ±)
flip_rate: 0.1          # ascent/descent confused
