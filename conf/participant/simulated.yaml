# Who answers: a simulated participant driven by `user` (preferences, perception, speech).
# Its words come from a compositional grammar with its own lexicon (exorun/sim/lexicon.yaml),
# written without looking at the interpreter; see docs/simulated_participant.md.
kind: simulated
# voice: null → the words reach the interpreter as text (asr=text); espeak → each utterance is
# synthesised with espeak-ng and goes through the real ASR (use with asr=whisper).
voice: null
espeak: {_target_: exorun.sim.voice.EspeakSettings, voice: en-us, speed_wpm: 165, pitch: 50, noise_dbfs: -45.0}
# Which part of the grammar's lexicon the person speaks from. heldout (the default): phrasings
# the interpreter was never developed or tuned on, so studies judge it on unseen language;
# dev: the part the interpreter's developers may look at; all: both.
speech_split: heldout
