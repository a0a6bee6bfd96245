"""Experiments: one run (config -> run folder, resumable); sweeps and presets build on it."""
