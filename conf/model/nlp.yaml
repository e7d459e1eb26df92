# Offline language interpreter (docs/interpreter.md): spaCy tokens and lemmas, concept seeds widened
# by a WordNet-derived table, clause and negation scope, phrasal verbs, comparatives, amounts.
# No server, no download at run time. Context fields (task, grade, exertion, environment) as `rules`.
defaults:
  - rules          # the pitch thresholds of the context fields
  - _self_
_target_: exorun.interpret.nlp.interpreter.NlpSettings
kind: nlp
min_confidence: 0.4   # below this the reading is "none" and InterpreterOutput.clarify says what to ask
wordnet: true         # false: the hand-written seeds only (an ablation of the derived table)
