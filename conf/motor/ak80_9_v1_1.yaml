# AK80-9, firmware V1.1: the measured velocity range differs.
defaults:
  - ak80_9_v2_0
  - _self_
firmware: V1.1
v_range_rad_s: [-22.5, 22.5]
