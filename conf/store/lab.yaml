# Real participants: a stable local directory (never synced by exorun), one folder per id.
dir: data/participants
