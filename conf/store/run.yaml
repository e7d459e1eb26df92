# Participant data (calibration + history) inside the run directory: simulated runs stay
# isolated from each other (sweep jobs never share a history).
dir: null
