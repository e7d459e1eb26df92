# A stable participant data directory: history and calibration carry over across sessions.
# Use this for real participants, or to study learning across simulated sessions.
dir: outputs/participants
