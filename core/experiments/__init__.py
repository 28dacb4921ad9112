"""The paper's Section V experiments: one simulated user's trial (:mod:`.trial`), running many and the
``tourpref experiment`` command (:mod:`.runner`), their summaries, tables, plot and CSV (:mod:`.report`), and
one trial replayed question by question (:mod:`.trace`)."""
