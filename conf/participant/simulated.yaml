# Who answers: a simulated participant driven by `user` (preferences, perception, speech).
# The phrase bank is shared by every simulated participant; "{amount}" is replaced by a
# small or large modifier depending on how far off the setting feels.
kind: simulated
# voice: null → the words reach the interpreter as text (asr=text); espeak → each utterance is
# synthesised with espeak-ng and goes through the real ASR (use with asr=whisper).
voice: null
espeak: {_target_: exorun.sim.voice.EspeakSettings, voice: en-us, speed_wpm: 165, pitch: 50, noise_dbfs: -45.0}
phrases:
  scale:
    increase:
      - "I need {amount} more help here"
      - "can you make it {amount} stronger"
      - "the assistance feels too weak"
      - "give me {amount} more push please"
      - "I'm working really hard, more support please"
      - "I barely feel anything, turn it up"
      - "not enough assistance on this part"
    decrease:
      - "that's {amount} too strong"
      - "it feels like it's overpowering me"
      - "tone it down {amount}"
      - "less assistance please"
      - "it's pushing me too much"
      - "can you make it {amount} gentler"
      - "way too much force, ease off"
  delay:
    increase:
      - "it kicks in too early"
      - "the push comes before I'm ready"
      - "can it come {amount} later"
      - "it's too soon in my step"
      - "wait {amount} longer before helping"
      - "the timing is too early for me"
    decrease:
      - "the help comes too late"
      - "it feels delayed"
      - "it lags behind my step"
      - "can it start {amount} sooner"
      - "the timing is late, I want it earlier"
      - "it's always behind me"
  both:
    increase:
      - "stronger please, and it comes too early"
      - "more help, and a bit later in the step"
    decrease:
      - "too strong and it comes too late"
      - "less assistance, and I'd like it earlier"
ambiguous:
  - "it just feels off"
  - "something's not quite right"
  - "hmm, it feels weird"
  - "can you make it feel more balanced"
small: ["a little", "a bit", "slightly"]
large: ["a lot", "much", "way"]
