"""HOIL's datasets: expert demonstrations (O_E) and pi_1's evolving data (both views).

- :mod:`hoil.data.containers`: the typed, validated arrays a method trains on.
- :mod:`hoil.data.collect`: roll a policy out and record the views.
- :mod:`hoil.data.store`: Minari datasets on disk, compressed, with a manifest.
- :mod:`hoil.data.datasets`: make, find, verify and load them.
"""

from hoil.data.containers import Demonstrations, EvolvingData
from hoil.data.datasets import DatasetSpec, load_demonstrations, load_evolving, make_dataset

__all__ = [
    "DatasetSpec",
    "Demonstrations",
    "EvolvingData",
    "load_demonstrations",
    "load_evolving",
    "make_dataset",
]
