# A real participant, run by the operator at the console. Needs a stable data directory
# (store=lab) and an enrolled pseudonymous id (exorun-enroll P07).
kind: human
tts: false              # speak the prompts to the participant with espeak-ng
questionnaire: true     # NASA-TLX after the session
