# A real participant: only a pseudonymous id. Calibration and history live in the store.
# participant=human selects it; pass the id: user.id=P07.
id: ???
kind: human
day: 1          # which day of a study (read only by a simulated participant; kept in config.yaml)
description: real participant
