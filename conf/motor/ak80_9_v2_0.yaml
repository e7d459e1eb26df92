# T-Motor/CubeMars AK80-9, firmware V2.0: MIT-mode ranges (the velocity range as measured).
model: AK80-9
firmware: V2.0
p_range_rad: [-12.5, 12.5]
v_range_rad_s: [-25.64, 25.64]   # measured (manual: ±50)
kp_range: [0.0, 500.0]
kd_range: [0.0, 5.0]
t_range_nm: [-18.0, 18.0]
temperature_offset_c: 40
max_temperature_c: 80.0          # above this the driver faults (firmware error 1 is later)
