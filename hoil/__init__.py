"""hoil: Heterogeneously Observable Imitation Learning.

The expert is recorded in one observation space (the expert view, O_E) and the
learner acts in another (the learner view, O_L). See ``README.md`` and
``shared/design/method.md`` for the method and its sign conventions.

    import hoil

    run = hoil.train(env="Hopper", method="iwre", budget_ratio=0.25, steps=100_000)
    run.model.save("iwre-hopper")          # an SB3 PPO
    saved = hoil.load_saved_run(run.out)   # policy.zip with its normaliser
    print(hoil.evaluate_saved_run(saved)["eval/return_mean"])

The public names load on first use (``import hoil`` stays light: torch and the
envs are imported when a name that needs them is).
"""

from __future__ import annotations

import importlib
from typing import Any

from hoil.errors import HoilError

__version__ = "0.1.0"

_PUBLIC = {
    # running methods
    "train": "hoil.api",
    "Run": "hoil.experiments.run",
    "RunConfig": "hoil.experiments.run",
    "default_run_folder": "hoil.experiments.run",
    "METHODS": "hoil.algorithms.registry",
    "make_method": "hoil.algorithms.registry",
    "PPOConfig": "hoil.algorithms.core",
    "build_learner": "hoil.algorithms.core",
    # a finished run's policy
    "SavedRun": "hoil.experiments.evaluation",
    "load_saved_run": "hoil.experiments.evaluation",
    "evaluate_saved_run": "hoil.experiments.evaluation",
    "record_video": "hoil.experiments.evaluation",
    # splits and their envs
    "Split": "hoil.splits",
    "IndexSplit": "hoil.splits",
    "AtariSplit": "hoil.splits",
    "load_split": "hoil.splits",
    "make_paired_env": "hoil.envs.views",
    "make_two_view_vec_env": "hoil.envs",
    # the oracle and the data
    "Budget": "hoil.oracle",
    "QueryOracle": "hoil.oracle",
    "load_demonstrations": "hoil.data.datasets",
    "load_evolving": "hoil.data.datasets",
}
"""Each public name and the module it lives in."""

__all__ = ["HoilError", "__version__", *_PUBLIC]


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value  # the next access is a plain attribute
        return value
    raise AttributeError(f"module 'hoil' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
