"""A first run of the HOIL machinery: a random learner in the two-view env, querying.

It exercises what every method builds on: the learner acts on O_L only, every
expert view goes to the oracle, and the learner buys some of them back under the
budget (here: uniformly at random among each rollout's observations, as
GAIL-Rand does). It prints and returns the oracle's audit counts.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hoil.envs import make_two_view_vec_env
from hoil.errors import HoilError
from hoil.oracle import Budget, QueryOracle
from hoil.splits import load_split


@dataclass(frozen=True)
class DemoConfig:
    """Settings of :func:`run_demo`."""

    split: str = "Hopper"
    """Split name or file."""
    steps: int = 2048
    """Learner env steps in total (over all sub-envs)."""
    n_envs: int = 2
    """Parallel sub-envs."""
    rollout_steps: int = 256
    """Steps per sub-env between two query rounds."""
    budget: Budget = field(default_factory=lambda: Budget(0.25))
    """The query budget."""
    seed: int = 0
    """Seed of the envs, the actions and the query choice."""


def run_demo(config: DemoConfig) -> dict[str, Any]:
    """Step a random learner and query at random; returns the summary (also the metrics)."""
    if config.steps < 1 or config.rollout_steps < 1:
        raise HoilError("steps and rollout_steps must be positive")
    split = load_split(config.split)
    oracle = QueryOracle(config.budget)
    env = make_two_view_vec_env(split, config.n_envs, oracle, seed=config.seed)
    rng = np.random.default_rng(config.seed)
    env.action_space.seed(config.seed)
    start = time.perf_counter()
    env.reset()
    steps, episodes, returns = 0, 0, []
    try:
        while steps < config.steps:
            # The rollout's samples: each observation an action was taken on (as in
            # SB3's rollout buffer), so no key appears in two rollouts.
            keys = []
            for _ in range(config.rollout_steps):
                keys.append(env.obs_keys)
                actions = np.stack([env.action_space.sample() for _ in range(env.num_envs)])
                _, _, _, infos = env.step(actions)
                steps += env.num_envs
                for info in infos:
                    if "episode" in info:
                        episodes += 1
                        returns.append(float(info["episode"]["r"]))
                if steps >= config.steps:
                    break
            rollout = np.concatenate(keys)
            affordable = int(min(oracle.remaining, rollout.size))
            oracle.reveal(rng.choice(rollout, size=affordable, replace=False))
    finally:
        env.close()
    summary = {
        "split": split.name,
        "env_id": split.env_id,
        "learner_view_shape": list(split.learner_shape),
        "expert_view_shape": list(split.expert_shape),
        "steps": steps,
        "episodes": episodes,
        "mean_episode_return": float(np.mean(returns)) if returns else None,
        "budget": config.budget.to_dict(),
        "wall_seconds": round(time.perf_counter() - start, 3),
        **oracle.metrics(),
    }
    return summary
