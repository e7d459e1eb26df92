# ASR ablation (issue 14): which Whisper model and decoding options keep the participant's
# intent through espeak-ng's English accents and room noise. Run: python3 bench/asr_ablation.py
# (docs/speech.md). Cells: every arm × accent × SNR; each cell hears the same utterances.
name: asr_ablation
# Intent survival: the interpreter reads the words meant and the words heard the same way
# (parameter and direction). nlp is the interpreter a session would use; rules reads far fewer
# of the meant phrasings at all, and two "none" readings count as a survival.
intent_by: nlp
utterances:
  source: grammar            # exorun.sim.speech.corpus(split, n, seed)
  tune: {split: dev, n: 12, seed: 1}       # options are chosen on this split only (--tune)
  report: {split: heldout, n: 12, seed: 2} # and reported on this one, never tuned on
voice:                       # synthetic voices (espeak-ng), drawn per utterance, seeded
  seed: 0
  speed_wpm: [145, 185]
  pitch: [35, 65]
  pad_s: 0.3                 # room noise before and after the words, as an open microphone hears
accents: [en-us, en-gb, en-gb-scotland, en-gb-x-rp, en-029, en-us-nyc]
snr_db: [30, 20, 10]
# Decoding option sets (the fields of exorun.perception.asr.Decoding, plus cpu_threads).
options:
  defaults_before:           # the asr=whisper defaults before issue 14
    {cpu_threads: 0, beam_size: 1, vad_filter: false, without_timestamps: false, temperature_fallback: true}
  fast:                      # the fastest settings, no biasing
    {cpu_threads: 2, beam_size: 1, vad_filter: false, without_timestamps: true, temperature_fallback: false}
  fast_biased:               # fast + the assistance vocabulary as the initial prompt: conf/asr/whisper.yaml
    {cpu_threads: 2, beam_size: 1, vad_filter: false, without_timestamps: true, temperature_fallback: false,
     initial_prompt: "Feedback on a hip exoskeleton's assistance: more or less help, stronger, weaker, push, torque, timing, delay, earlier, later."}
  fast_vad:                  # the tuning runs' first "fast": with the VAD
    {cpu_threads: 2, beam_size: 1, vad_filter: true, without_timestamps: true, temperature_fallback: false}
  fast_beam5:                # fast, beam search of 5
    {cpu_threads: 2, beam_size: 5, vad_filter: true, without_timestamps: true, temperature_fallback: false}
  fast_hotwords:             # fast + the assistance vocabulary as hotwords
    {cpu_threads: 2, beam_size: 1, vad_filter: true, without_timestamps: true, temperature_fallback: false,
     hotwords: "assistance help stronger weaker push torque timing delay earlier later"}
  biased_beam5:
    {cpu_threads: 2, beam_size: 5, vad_filter: true, without_timestamps: true, temperature_fallback: false,
     initial_prompt: "Feedback on a hip exoskeleton's assistance: more or less help, stronger, weaker, push, torque, timing, delay, earlier, later."}
  short_biased:              # fast + a shorter prompt: fewer prompt tokens to attend to
    {cpu_threads: 2, beam_size: 1, vad_filter: true, without_timestamps: true, temperature_fallback: false,
     initial_prompt: "Exoskeleton assistance: stronger, weaker, push, torque, timing, delay, earlier, later."}
  biased_no_vad:             # fast_biased without the VAD
    {cpu_threads: 2, beam_size: 1, vad_filter: false, without_timestamps: true, temperature_fallback: false,
     initial_prompt: "Feedback on a hip exoskeleton's assistance: more or less help, stronger, weaker, push, torque, timing, delay, earlier, later."}
# Tuning arms: explored on the tune split only (--tune); the report arms below are run on heldout.
tune_arms:
  - {model: null, options: fast_vad}
  - {model: null, options: fast_biased}
  - {model: null, options: fast_beam5}
  - {model: null, options: fast_hotwords}
  - {model: null, options: biased_beam5}
  - {model: null, options: short_biased}
  - {model: null, options: biased_no_vad}
# Arms: a model (null: the offline tiny.en, `base`, or a local CTranslate2 directory) with an option set.
arms:
  - {model: null, options: defaults_before}
  - {model: null, options: fast}
  - {model: null, options: fast_biased}
  - {model: base, options: fast_biased}
targets: {survival_mean: 0.95, survival_min: 0.85, at_snr_db: 20, median_rtf: 0.2}
