# A real participant, run by the operator at the console. Needs a stable data directory
# (store=lab) and an enrolled pseudonymous id (exorun-enroll P07):
#   exorun participant=human user.id=P07 store=lab
# It selects `user: human` (a profile holding only the id) itself.
defaults:
  - override /user@_global_.user: human
  - _self_
kind: human
tts: false              # speak the prompts to the participant with espeak-ng
questionnaire: true     # NASA-TLX after the session
