"""The session state machine (`session`), what one step of it does (`step`), the ports it
talks to (`ports`), its run directory (`runstore`) and the faults tests attach (`faults`)."""
