# A real participant: only a pseudonymous id. Calibration and history live in the store.
# participant=human selects it; pass the id: user.id=P07.
id: ???
kind: human
description: real participant
