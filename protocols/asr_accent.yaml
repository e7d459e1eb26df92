# @package _global_
# The ASR × accent ablation (SYNTHETIC participants and voices): how much of F3's outcome does
# speech recognition cost, and does it depend on the accent? The thesis excluded two of five
# participants because transcription failed on their accents. Four conditions, a conditions
# table (PsychoPy style): typed text (no ASR, the reference), and espeak-ng speech in three
# accents through faster-whisper tiny.en (int8, CPU). Everything else is F3 with the rules
# interpreter on the five-task track, one lap per condition; the participant's store is shared,
# so the conditions are ordered by a balanced Latin square (4 orders; 4 participants = one square).
# Needs Debian's espeak-ng (apt-get install -y espeak-ng); no model is downloaded.
#
#   exorun protocol=asr_accent --dry-run
#   exorun protocol=asr_accent               # 4 simulated participants, 16 sessions (minutes on 2 cores)
seed: 0

study:
  name: asr_accent
  participants: {cohort: 4}
  conditions:
    - {asr: text, voice: "null", accent: en-us}
    - {asr: whisper, voice: espeak, accent: en-us}
    - {asr: whisper, voice: espeak, accent: en-gb-scotland}
    - {asr: whisper, voice: espeak, accent: en-029}
  order: {conditions: balanced_latin_square}
  seeds: paired
  sessions:
    - day: 1
      blocks:
        - calibrate: true
        - framework: f3
          track: five_task
          laps: 1
          asr: $asr
          overrides: [participant.voice=$voice, participant.espeak.voice=$accent]
  analysis:
    compare: [asr, accent]
    by: [lap]
    metrics: [one_shot_rate, mean_terminal_likert, iterations_to_satisfaction, regret]
  bootstrap_resamples: 1000
