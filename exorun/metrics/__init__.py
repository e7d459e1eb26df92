"""Pure metrics over records: per-lap and per-episode outcomes, bootstrap CIs, WER."""
