"""Gymnasium ids for the views of every built-in split.

For each split ``<Family>-v<N>`` three ids are registered:

- ``hoil/<Family>-ExpertView-v<N>``: observations in O_E (experts, demonstrations);
- ``hoil/<Family>-LearnerView-v<N>``: observations in O_L (evaluating a learner);
- ``hoil/<Family>-Paired-v<N>``: ``{"expert", "learner"}`` dicts (evolving data).

An index split's homogeneous form ``<Family>.full-v<N>`` (both views are the full
observation, see :func:`hoil.splits.registry.homogeneous_split`) has its three ids
too: ``hoil/Hopper.full-LearnerView-v5``. The single views report no info key of
the underlying env (:data:`hoil.envs.views.DEFAULT_INFO_KEYS`).

``import hoil.envs`` registers them; ``gymnasium.make("hoil.envs:hoil/Hopper-LearnerView-v5")``
works without the import. The learner's training env with the oracle is not a
gymnasium id: it is :func:`hoil.envs.make_two_view_vec_env`, because the oracle
lives in the training process.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from hoil.envs.views import View, make_view_env
from hoil.splits import IndexSplit, list_splits
from hoil.splits.registry import homogeneous_split

_VIEW_SUFFIX: dict[View, str] = {
    "expert": "ExpertView",
    "learner": "LearnerView",
    "paired": "Paired",
}


def view_env_id(split_name: str, view: View) -> str:
    """The registered id of one view, e.g. ``("Hopper-v5", "learner")`` ->
    ``"hoil/Hopper-LearnerView-v5"``."""
    family, _, version = split_name.rpartition("-v")
    return f"hoil/{family}-{_VIEW_SUFFIX[view]}-v{version}"


def make_registered_view(split: str, view: View, **kwargs: Any) -> gym.Env:
    """The entry point of the registered ids (named by string, so specs serialise)."""
    return make_view_env(split, view, **kwargs)


def registered_split_names() -> tuple[str, ...]:
    """The splits with view ids: every built-in split, then the ``.full`` form of
    every built-in index split (``Hopper.full-v5``)."""
    splits = list_splits()
    full = [homogeneous_split(s).name for s in splits if isinstance(s, IndexSplit)]
    return (*(s.name for s in splits), *full)


def register_envs() -> None:
    """Register the view ids of every split of :func:`registered_split_names` (idempotent)."""
    for name in registered_split_names():
        for view in _VIEW_SUFFIX:
            env_id = view_env_id(name, view)
            if env_id not in gym.registry:
                gym.register(
                    env_id,
                    entry_point="hoil.envs.registration:make_registered_view",
                    kwargs={"split": name, "view": view},
                    disable_env_checker=True,
                )
