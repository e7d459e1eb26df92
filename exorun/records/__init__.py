"""The source of truth on disk: the typed interaction record, its schema and checks,
crash-safe JSON Lines, locks and the participant store."""
