# Feedback arrives as text (typed by the operator, or the simulated participant's words) — no ASR.
_target_: exorun.perception.asr.TextSpeechSettings
kind: text
keep_audio: false
max_reprompts: 3          # blank feedback is asked again this many times
