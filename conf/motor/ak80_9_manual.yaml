# AK80-9 with the manual's ranges (velocity ±50 rad/s).
defaults:
  - ak80_9_v2_0
  - _self_
firmware: manual
v_range_rad_s: [-50.0, 50.0]
