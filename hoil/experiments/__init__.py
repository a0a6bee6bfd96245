"""Experiments: one run (run/: config -> run folder, resumable); sweeps of runs (sweeps/);
their results read back into tables, figures and a report (results/)."""
