# A real participant: only a pseudonymous id. Calibration and history live in the store.
id: ???
kind: human
description: real participant
