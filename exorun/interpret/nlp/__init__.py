"""`model=nlp`: an offline interpreter that reads the meaning of a request (docs/interpreter.md).

`interpreter` (the interpreter and its settings) ← `reading` (one reading of an utterance) ←
`meaning` (the cues of one clause) ← `text` (spaCy tokens, lemmas, clauses) and `numbers`
(amounts) ← `lexicon` (the concept seeds and the WordNet-derived table). Optional (`model.embedding`):
`fusion` pools an unsure reading with `head` (a logistic regression) over `embedding` (all-MiniLM-L6-v2)."""
