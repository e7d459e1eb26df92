# Who answers: a simulated participant driven by `user` (preferences, perception, speech).
# Its words come from a compositional grammar with its own lexicon (exorun/sim/lexicon.yaml),
# written without looking at the interpreter; see docs/simulated_participant.md.
kind: simulated
# voice: null → the words reach the interpreter as text (asr=text); espeak → each utterance is
# synthesised with espeak-ng and goes through the real ASR (use with asr=whisper).
voice: null
# The voice (synthetic, espeak-ng): an accent or a list of them (one drawn per participant by seed;
# `espeak-ng --voices=en`), rate and pitch as a number or a [min, max] range drawn per utterance, room
# noise (pink) snr_db below the speech level (null: none), pad_s of it before and after the words.
# Every draw is keyed by (seed, accent, words): a resumed session hears the same audio. docs/speech.md
espeak:
  _target_: exorun.sim.voice.EspeakSettings
  voice: en-us          # e.g. [en-us, en-gb, en-gb-scotland, en-gb-x-rp, en-029, en-us-nyc]
  speed_wpm: 165        # e.g. [140, 190]
  pitch: 50             # e.g. [35, 65]
  snr_db: 30.0
  pad_s: 0.0
# Which part of the grammar's lexicon the person speaks from. heldout (the default): phrasings
# the interpreter was never developed or tuned on, so studies judge it on unseen language;
# dev: the part the interpreter's developers may look at; all: both.
speech_split: heldout
