"""TPIL and GAMA: gradient reversal, the map on paired data, queries within the budget."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium import spaces
from torch import nn

from hoil.algorithms.core import LearnerContext
from hoil.algorithms.gama import GAMA, GAMAConfig
from hoil.algorithms.nets import mlp, reverse_gradient
from hoil.data.containers import Demonstrations, EvolvingData
from hoil.experiments.run import Run
from hoil.testing import random_zoo_policy, tiny_run_config


def test_gradient_reversal_flips_the_encoders_domain_gradient() -> None:
    torch.manual_seed(0)
    encoder, domain = mlp([3, 8, 4]), mlp([4, 8, 1])
    x, labels = torch.randn(32, 3), (torch.rand(32) > 0.5).float()

    def grads(reverse: bool) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        encoder.zero_grad()
        domain.zero_grad()
        features = encoder(x)
        if reverse:
            features = reverse_gradient(features, 0.2)
        loss = nn.functional.binary_cross_entropy_with_logits(domain(features).squeeze(-1), labels)
        loss.backward()
        return ([p.grad.clone() for p in encoder.parameters()],
                [p.grad.clone() for p in domain.parameters()])  # fmt: skip

    plain_encoder, plain_domain = grads(reverse=False)
    reversed_encoder, reversed_domain = grads(reverse=True)
    for plain, flipped in zip(plain_encoder, reversed_encoder, strict=True):
        assert plain.abs().sum() > 0
        torch.testing.assert_close(flipped, -0.2 * plain)  # opposite sign, scaled
    for plain, same in zip(plain_domain, reversed_domain, strict=True):
        torch.testing.assert_close(same, plain)  # the classifier itself still descends


def _linear_problem(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    learner = rng.normal(size=(n, 3))
    weights = np.array([[1.0, -2.0, 0.5, 0.0], [0.3, 1.0, 0.0, -1.0], [0.0, 0.5, 2.0, 1.0]])
    return learner, learner @ weights, rng.uniform(-1, 1, size=(n, 1)).astype(np.float32)


@pytest.mark.slow
def test_gama_map_fits_paired_data_of_a_linear_problem() -> None:
    learner, expert, actions = _linear_problem(2000, seed=0)
    starts = np.array([0, 1000, 2000])
    demos = Demonstrations("Linear-v0", expert, actions, starts, np.zeros(2))
    evolving = EvolvingData("Linear-v0", expert, learner, actions, starts, np.zeros(2))
    context = LearnerContext(
        split=None, demonstrations=demos, evolving=evolving, oracle=None,
        action_space=spaces.Box(-1, 1, (1,)), learner_obs_dim=3,
        normalize_learner_obs=lambda x: x, unnormalize_learner_obs=lambda x: x,
        generator=torch.Generator().manual_seed(0),
    )  # fmt: skip
    method = GAMA(GAMAConfig(pretrain_steps=1500, adversarial_weight=0.0))
    method.setup(context)  # pretraining: the map on pi_1's pairs
    test_learner, test_expert, _ = _linear_problem(500, seed=1)
    with torch.no_grad():
        mapped = method.nets.map(torch.as_tensor(test_learner, dtype=torch.float32))
    target = method.scaler(test_expert)
    relative = float((mapped - target).pow(2).mean() / target.var(0).mean())
    assert relative < 0.02, relative


@pytest.mark.parametrize("method", ["tpil", "gama"])
def test_paired_methods_query_within_the_budget(
    method: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("HOIL_CACHE", str(tmp_path))
    policy = tmp_path / "policy.npz"
    random_zoo_policy("Hopper-v5", "state", seed=1, deterministic=True).save(policy)
    # a rule that always finds candidates: domain-confident may find none in so short
    # a run once pi_1's statistics normalise both domains alike
    options = {"pretrain_steps": 50, "strategy": "lowest-margin"}
    config = tiny_run_config(method, policy, steps=2048, budget_ratio=0.05, batch_size=128,
                             method_options=options)  # fmt: skip
    rows = Run(config, tmp_path / "run", log=lambda _: None).train()
    for row in rows:  # the budget is released with the steps, and never overdrawn
        allowed = int(row["step"] * 0.05)
        assert row["oracle/queries_used"] <= row["oracle/queries_allowed"] == allowed
    assert rows[-1]["oracle/queries_used"] > 0
