"""Observation splits: which part of the state the expert sees and which the learner sees."""

from hoil.splits.model import AtariSplit, IndexSplit, Split, SplitFile, read_split_file
from hoil.splits.registry import builtin_split_files, list_splits, load_split

__all__ = [
    "AtariSplit",
    "IndexSplit",
    "Split",
    "SplitFile",
    "builtin_split_files",
    "list_splits",
    "load_split",
    "read_split_file",
]
