# Feedback arrives as text (typed, or the simulated participant's words) — no ASR.
kind: text
