"""Protocols: named bundles of run settings, applied before the flags and ``--set``.

- ``default``: the task-solving experts of the zoo, pi_1 at 20-50% of them, and
  the survival-free reward (:mod:`hoil.algorithms.rewards`).
- ``paper``: the paper's setting: the paper-strength experts (supplement Table 1)
  as demonstrators, a pi_1 at 20-50% of *them* (the zoo's ``paper-pi1``, made by
  ``hoil zoo export-paper-pi1``), scores normalised by the paper-strength expert,
  and the paper's reward ``-log(1 - D)`` in [0, 1] for every method that learns one
  (on Atari, the zoo's experts and pi_1: the paper's DQN experts are not shipped).

Every protocol starts from the settings of the env's kind (:data:`KIND_SETTINGS`):
on Atari the learner's RAM is scaled by 1/255 instead of normalised by running
statistics (see ``PPOConfig.observation_scale``), as the zoo's RAM experts are,
D_w2 standardises that RAM by pi_1's statistics (``discriminator.standardize_inputs``,
for every method with a D_w2), and the evaluation samples the policy's actions, as
the zoo's Atari cards are measured (``EvaluationConfig.deterministic``); then from
those of its family (:data:`FAMILY_SETTINGS`): Swimmer's learner discounts with
0.9999, as its zoo expert was trained.
"""

from __future__ import annotations

import copy
from typing import Any

from hoil.config import merged
from hoil.errors import HoilError

PROTOCOLS: dict[str, dict[str, Any]] = {
    "default": {},
    "paper": {
        "data": {"expert": "paper", "pi1": "paper-pi1"},
        "method_options": {"reward": {"form": "paper"}},
    },
}


KIND_SETTINGS: dict[str, dict[str, Any]] = {
    "atari": {
        "ppo": {"observation_scale": 1 / 255},
        "evaluation": {"deterministic": False},
        # D_w2 on RAM / 255 under its gradient penalty of 10 had almost no gap between
        # pi_1 and a random policy (0.76 in logit; 3.93 standardised); over 512k steps
        # of ChopperCommand, standardised inputs took IWRE from 0.099 to 0.161 mean
        # normalised and GAIL-Rand from 0.053 to 0.075 (2 seeds, each ahead;
        # benchmarks/results/chopper-learned-reward-diagnosis.md)
        "method_options": {"discriminator": {"standardize_inputs": True}},
    },
}
"""Run settings by split kind, beneath every protocol's (for every method alike)."""

FAMILY_SETTINGS: dict[str, dict[str, Any]] = {
    # Swimmer's reward is a slow drift: PPO with the true reward on the learner view
    # averaged 0.31 normalised over its last 10 evaluations of 1M steps at 0.99 and
    # 0.56 at 0.9999, the zoo recipe's and rl-zoo3's discount; one seed of IWRE and
    # GAIL could not tell the two apart (benchmarks/results/swimmer-discount-1M.md)
    "Swimmer": {"ppo": {"gamma": 0.9999}},
}
"""Run settings by split family, over the kind's and beneath every protocol's (for
every method alike): where an env's own RL needs them."""


def protocol_settings(protocol: str, method: str, env: str = "Hopper") -> dict[str, Any]:
    """The run settings of ``protocol`` for ``method`` on ``env`` (nested, as ``--set``
    takes them); method options only where the method has them (BC and PPO-L learn no
    reward); on Atari, whose paper experts (DQN) are not shipped, the zoo's own experts."""
    from hoil.algorithms.registry import method_option_names
    from hoil.splits import AtariSplit, load_split

    if protocol not in PROTOCOLS:
        raise HoilError(f"unknown protocol {protocol!r}; known: {', '.join(PROTOCOLS)}")
    split = load_split(env)
    beneath = merged(KIND_SETTINGS.get(split.kind, {}), FAMILY_SETTINGS.get(split.family, {}))
    settings = copy.deepcopy(merged(beneath, PROTOCOLS[protocol]))
    if isinstance(split, AtariSplit):
        settings.pop("data", None)
    options = settings.pop("method_options", {})
    known = method_option_names(method)
    kept = {key: value for key, value in options.items() if key in known}
    if kept:
        settings["method_options"] = kept
    return settings
