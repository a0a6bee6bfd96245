"""Sweeps: a grid of run configs (grid.py, presets.py), each cell an ordinary run folder
(cell.py), run on a local pool or Ray (backends.py), continued after a kill (sweep.py)."""
