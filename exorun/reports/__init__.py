"""Study summaries, tables, figures and the Markdown report, from records and summaries."""
