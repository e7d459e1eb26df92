# The pilot's track (thesis ch. 4): five tasks, walked in this order, `laps` times.
name: five_task
laps: 2
tasks:
  - {name: level_ground_walking, environment: indoor}      # Wean & Scott Hall
  - {name: ramp_ascent, environment: indoor}               # Gates-Hillman spiral
  - {name: ramp_descent, environment: indoor}
  - {name: stair_ascent, environment: indoor}              # Scaife Hall stairs
  - {name: stair_descent, environment: indoor}
