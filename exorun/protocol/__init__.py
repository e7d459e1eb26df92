"""The protocol language: a study declared in one YAML file (participants, sessions over days,
blocks, conditions and their order, questionnaires, seeds, analysis), validated before anything
runs and expanded into the schedule the study runner follows (docs/protocols.md)."""
