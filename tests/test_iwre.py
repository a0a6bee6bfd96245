"""IWRE: GAIL as its degenerate case, and a run that queries by the rejection rule."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy

from hoil.algorithms.adversarial import PRESETS, Adversarial, AdversarialConfig
from hoil.algorithms.bc import behaviour_clone
from hoil.algorithms.core import PPOConfig, build_learner
from hoil.algorithms.weighting import WeightingConfig
from hoil.data.datasets import load_demonstrations, load_evolving
from hoil.errors import HoilError, OptionError
from hoil.oracle import Budget
from hoil.testing import random_zoo_policy

PPO = PPOConfig(n_envs=2, n_steps=128, batch_size=64, n_epochs=2)


def _data(tmp_path: Path) -> tuple:
    expert, weak = tmp_path / "expert.npz", tmp_path / "weak.npz"
    random_zoo_policy("Hopper-v5", "state", seed=1).save(expert)
    random_zoo_policy("Hopper-v5", "state", seed=2).save(weak)
    demos = load_demonstrations("Hopper", 3, policy=str(expert), cache=tmp_path)
    evolving = load_evolving("Hopper", 3, policy=str(weak), cache=tmp_path)
    return demos, evolving


def _train(method, demos, evolving, budget: Budget) -> tuple:
    torch.manual_seed(0)
    model, context = build_learner("Hopper", method, demos, evolving, budget, PPO, seed=5)
    model.learn(1024)
    params = torch.cat([p.detach().flatten() for p in model.policy.parameters()])
    return params, method.metrics(), context.oracle.metrics()


@pytest.mark.slow
def test_iwre_without_weights_rejection_warm_start_or_budget_is_gail(tmp_path: Path) -> None:
    demos, evolving = _data(tmp_path)
    gail = _train(Adversarial(name="gail"), demos, evolving, Budget(0))
    off = AdversarialConfig(importance_weights=False, rejection=False, warm_start=False)
    iwre = _train(Adversarial(off), demos, evolving, Budget(0))
    torch.testing.assert_close(iwre[0], gail[0], rtol=0, atol=0)  # the same policy, exactly
    shared = set(gail[1]) & set(iwre[1])
    assert shared >= {"disc/loss", "disc/accuracy_expert_side", "disc/d_learner_mean"}
    assert {k: iwre[1][k] for k in shared} == {k: gail[1][k] for k in shared}
    assert iwre[2] == gail[2]
    # ... and any one of the parts switched on changes the numbers
    weights_on = AdversarialConfig(
        rejection=False, warm_start=False, weighting=WeightingConfig(pretrain_steps=100)
    )
    weighted = _train(Adversarial(weights_on), demos, evolving, Budget(0))
    assert not torch.equal(weighted[0], gail[0])


def test_iwre_queries_by_the_rejection_rule_within_budget(tmp_path: Path) -> None:
    demos, evolving = _data(tmp_path)
    config = AdversarialConfig(rejection_pretrain_steps=50, bc_steps=50, buffer_size=100)
    method = Adversarial(config)
    _, metrics, oracle = _train(method, demos, evolving, Budget(0.25))
    assert oracle["oracle/queries_used"] <= oracle["oracle/queries_allowed"] == 256
    assert {"g1/loss", "g2/coverage", "warm_start/bc_loss", "alpha/effective_sample_size"} <= set(
        metrics
    )
    shares = [metrics[f"pi1/share_{x}"] for x in "HON"]
    assert np.isclose(sum(shares), 1.0)
    assert oracle["oracle/queries_used"] > 0  # some samples passed D_w2 > .5 and g2 > .5
    # the last rollout's shares that the rule read: both thresholds at once is the rule's
    candidates = metrics["queries/candidates"]
    assert candidates <= min(metrics["queries/d2_above_half"], metrics["queries/g2_above_half"])
    assert (candidates > 0) == (metrics["queries/asked_this_rollout"] > 0)
    assert metrics["queries/held_H"] == len(method._queried) <= config.buffer_size


def test_the_fill_strategy_spends_every_query_released_and_the_paper_rule_fewer(
    tmp_path: Path,
) -> None:
    demos, evolving = _data(tmp_path)
    config = AdversarialConfig(rejection_pretrain_steps=50, bc_steps=50, buffer_size=100)
    used = {}
    for strategy in ("rejection-guided", "rejection-guided-fill"):
        method = Adversarial(replace(config, strategy=strategy))
        _, _, oracle = _train(method, demos, evolving, Budget(1.0))  # every sample released
        used[strategy] = oracle["oracle/queries_used"]
        assert oracle["oracle/queries_allowed"] == 1024
    assert used["rejection-guided-fill"] == 1024
    assert 0 < used["rejection-guided"] < 1024  # not every sample passes both thresholds


def test_the_selective_update_of_d_w2_runs_when_g2_does_and_moves_d_w2(tmp_path: Path) -> None:
    """``d2_selective_update``: Eq. 17's risk on the queried samples also trains D_w2,
    each time g2's buffer has refilled; off, D_w2 never sees that risk."""
    demos, evolving = _data(tmp_path)
    base = AdversarialConfig(rejection_pretrain_steps=50, bc_steps=50, buffer_size=50)
    runs = {}
    for on in (False, True):
        method = Adversarial(replace(base, d2_selective_update=on))
        _, metrics, oracle = _train(method, demos, evolving, Budget(0.25))
        assert oracle["oracle/queries_used"] >= 50  # g2's buffer filled at least once
        runs[on] = (torch.cat([p.detach().flatten() for p in method.d2.net.parameters()]),
                    metrics)  # fmt: skip
    assert "disc/selective_risk" not in runs[False][1]
    assert np.isfinite(runs[True][1]["disc/selective_risk"])
    assert not torch.equal(runs[True][0], runs[False][0])


def test_queried_share_sets_the_latent_demonstrations_weight_in_d_w2s_positives(
    tmp_path: Path,
) -> None:
    """``queried_share``: the queried positives carry that share of the positive weight
    together, each the same, pi_1's weights unchanged; ``None`` (the paper) weighs each 1."""
    demos, evolving = _data(tmp_path)
    config = replace(AdversarialConfig(), importance_weights=False, rejection=False,
                     warm_start=False, strategy="random")  # gail-rand  # fmt: skip
    method = Adversarial(replace(config, queried_share=0.4), name="gail-rand")
    _train(method, demos, evolving, Budget(1.0))
    n_pi1, n_queried = len(evolving), len(method._queried)
    assert n_queried > 0  # some revealed views passed D_w1 > 0.5
    for share in (0.4, None):  # the same queried samples, weighed by each setting
        method.config = replace(method.config, queried_share=share)
        weights = method.positives().weights
        assert len(weights) == n_pi1 + n_queried
        torch.testing.assert_close(weights[:n_pi1], torch.ones(n_pi1))
        queried = weights[n_pi1:]
        assert torch.all(queried == queried[0])
        if share is None:
            assert float(queried[0]) == 1.0
        else:
            assert abs(float(queried.sum() / weights.sum()) - share) < 1e-6


def test_rejection_guided_queries_without_rejection_models_are_refused_early(
    tmp_path: Path,
) -> None:
    import pytest

    from hoil.errors import HoilError

    demos, evolving = _data(tmp_path)
    method = Adversarial(AdversarialConfig(rejection=False, warm_start=False))
    with pytest.raises(HoilError, match="rejection-guided queries need the rejection models"):
        build_learner("Hopper", method, demos, evolving, Budget(0.25), PPO, seed=0)


def _d1_params(method: Adversarial) -> torch.Tensor:
    assert method.d1 is not None
    return torch.cat([p.detach().flatten() for p in method.d1.trainer.net.parameters()])


@pytest.mark.parametrize("preset", ["iwre", "gail-rand"])
def test_d1_online_updates_d_w1_and_relabels_the_held_queried_samples(
    tmp_path: Path, preset: str
) -> None:
    """``d1_online``: each time ``buffer_size`` new queried samples have arrived, D_w1
    (and g1) update on them, and D_w2's queried positives become the held samples that
    the updated labeller calls H; off (the paper), D_w1 stays as pretrained."""
    from hoil.algorithms.adversarial import PRESETS

    demos, evolving = _data(tmp_path)
    base = replace(PRESETS[preset], rejection_pretrain_steps=50, bc_steps=50, buffer_size=100)
    moved = {}
    for on in (False, True):
        method = Adversarial(replace(base, d1_online=on), name=preset)
        build = build_learner("Hopper", method, demos, evolving, Budget(1.0), PPO, seed=5)
        model, context = build
        before = _d1_params(method)
        model.learn(1024)
        metrics = method.metrics()
        assert context.oracle.metrics()["oracle/queries_used"] >= 100  # at least one update
        moved[on] = not torch.equal(_d1_params(method), before)
        if not on:
            assert method.online is None and not any(k.startswith("d1_online/") for k in metrics)
            continue
        online = method.online
        assert online is not None and metrics["d1_online/updates"] == online.updates >= 1
        assert len(online.revealed) == min(
            100, int(context.oracle.metrics()["oracle/queries_used"])
        )
        assert 0 <= metrics["d1_online/revealed_above_half"] <= 1
        assert ("g1_online/loss" in metrics) == (preset == "iwre")
        # right after an update, D_w2's queried positives are the held samples now H
        method._relearn_expert_view()
        held = online.relabelled()
        expert = held["labels"] == 1
        np.testing.assert_array_equal(method._queried.arrays()["obs"], held["obs"][expert])
        if preset == "iwre":
            np.testing.assert_array_equal(method._g2_buffer.arrays()["labels"], held["labels"])
    assert moved == {False: False, True: True}


def test_an_online_d_w1_update_learns_that_the_revealed_views_are_not_the_experts(
    tmp_path: Path,
) -> None:
    """Revealed views that differ from the demonstrations in one feature (far outside
    their range): one update on them as negatives leaves D_w1 calling few of them
    expert, however it called them before."""
    from gymnasium import spaces

    from hoil.algorithms.online_expert_view import OnlineExpertView
    from hoil.algorithms.rejection import Labeller
    from hoil.algorithms.weighting import pretrained_d1

    demos, evolving = _data(tmp_path)
    generator = torch.Generator().manual_seed(0)
    space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    d1, _ = pretrained_d1(demos, evolving, space, WeightingConfig(pretrain_steps=200), generator)
    n = len(demos)
    online = OnlineExpertView(Labeller(d1), capacity=n, g1_epochs=1, generator=generator)
    views = demos.observations.copy()
    views[:, 0] += 20 * demos.observations[:, 0].std()
    raw_obs = np.zeros((n, 5))
    half = n // 2
    assert not online.add(raw_obs[:half], demos.actions[:half], views[:half])
    assert online.add(raw_obs[half:], demos.actions[half:], views[half:])  # n new: due
    stats = online.update()
    assert online.new == 0 and stats["d1_online/updates"] == 1
    assert stats["d1_online/revealed_above_half"] < 0.2
    demo_share = float((d1.prob(demos.observations, demos.actions) > 0.5).float().mean())
    assert demo_share > 0.8  # the demonstrations themselves still expert


def test_d1_onlines_state_restores_d_w1_and_the_revealed_samples(tmp_path: Path) -> None:
    """A resumed run continues from the updated D_w1, not the pretrained one."""
    demos, evolving = _data(tmp_path)
    config = AdversarialConfig(rejection_pretrain_steps=50, bc_steps=50, buffer_size=100,
                               strategy="rejection-guided-fill", d1_online=True)  # fmt: skip
    method = Adversarial(config, name="iwre-fill")
    model, _ = build_learner("Hopper", method, demos, evolving, Budget(1.0), PPO, seed=5)
    model.learn(1024)
    assert method.online is not None and method.online.updates >= 1
    state = method.state_dict()
    fresh = Adversarial(config, name="iwre-fill")
    build_learner("Hopper", fresh, demos, evolving, Budget(1.0), PPO, seed=5)
    assert not torch.equal(_d1_params(fresh), _d1_params(method))  # pretrained only
    fresh.load_state_dict(state)
    assert fresh.online is not None
    torch.testing.assert_close(_d1_params(fresh), _d1_params(method), rtol=0, atol=0)
    assert fresh.online.updates == method.online.updates and fresh.online.new == method.online.new
    for name, values in method.online.revealed.arrays().items():
        np.testing.assert_array_equal(fresh.online.revealed.arrays()[name], values)
    views = method.online.revealed.arrays()
    assert method.labeller is not None and fresh.labeller is not None
    acts = torch.as_tensor(views["actions"])
    torch.testing.assert_close(
        fresh.labeller(views["views"], acts), method.labeller(views["views"], acts)
    )


def test_d1_online_without_a_query_strategy_is_refused() -> None:
    from hoil.errors import OptionError

    with pytest.raises(OptionError, match=r"d1_online .* needs a query strategy"):
        AdversarialConfig(strategy="none", d1_online=True)


def test_importance_weighted_queries_put_every_held_sample_in_d_w2s_positives(
    tmp_path: Path,
) -> None:
    """``queried_weights = "importance"``: every held queried sample is a D_w2 positive,
    weighed by exp(logit) of the updated D_w1 on its revealed view, mean 1 and in
    D_w1's order; ``queried_share`` sets their weight together."""
    demos, evolving = _data(tmp_path)
    config = replace(AdversarialConfig(), importance_weights=False, rejection=False,
                     warm_start=False, strategy="random", buffer_size=100, d1_online=True,
                     queried_weights="importance")  # gail-rand  # fmt: skip
    method = Adversarial(config, name="gail-rand")
    _train(method, demos, evolving, Budget(1.0))
    assert method.online is not None and method.online.updates >= 1
    n_pi1, held = len(evolving), method.online.revealed.arrays()
    weights = method.positives().weights
    assert len(weights) == n_pi1 + len(held["obs"]) == n_pi1 + 100
    queried = weights[n_pi1:]
    assert abs(float(queried.mean()) - 1) < 1e-5 and float(queried.std()) > 0
    assert method.d1 is not None
    logits = method.d1.logits(method.d1.prepare(held["views"]), torch.as_tensor(held["actions"]))
    order = torch.argsort(logits)
    assert torch.all(queried[order][1:] >= queried[order][:-1] - 1e-6)  # D_w1's order
    assert 0 < method.metrics()["queries/importance_ess"] <= 1
    method.config = replace(method.config, queried_share=0.3)
    weights = method.positives().weights
    assert abs(float(weights[n_pi1:].sum() / weights.sum()) - 0.3) < 1e-5


def test_importance_weighted_queries_need_the_online_d_w1() -> None:
    from hoil.errors import OptionError

    with pytest.raises(OptionError, match=r"queried_weights=importance .* needs d1_online"):
        AdversarialConfig(queried_weights="importance")
    with pytest.raises(OptionError, match="queried_weights must be one of"):
        AdversarialConfig(queried_weights="soft", d1_online=True)


def test_the_warm_start_keeps_the_initial_spread_only_when_asked(tmp_path: Path) -> None:
    """Both clones move pi_2's mean actions towards pi_1's; the default also fits the
    log std (shrinking it), ``warm_start_keeps_std`` leaves it at its initial value."""
    demos, evolving = _data(tmp_path)
    cheap = replace(PRESETS["gail"], bc_steps=300, d2_warm_start_steps=0)  # no D_w1 to fit
    obs = torch.as_tensor(evolving.learner_observations[:64], dtype=torch.float32)
    policies = {}
    for keep in (None, False, True):
        config = replace(cheap, warm_start=keep is not None, warm_start_keeps_std=bool(keep))
        torch.manual_seed(0)
        _, context = build_learner("Hopper", Adversarial(config, "gail"), demos, evolving,
                                   Budget(0), PPO, seed=5)  # fmt: skip
        policy = context.policy
        mean = policy.get_distribution(policy.obs_to_tensor(context.normalize_learner_obs(
            obs.numpy()))[0]).distribution.mean.detach()  # fmt: skip
        policies[keep] = (mean, policy.log_std.detach().clone())
    unwarmed_mean, initial_std = policies[None]
    assert torch.all(initial_std == 0.0)  # log_std_init
    assert torch.all(policies[False][1] < -0.05)  # max-likelihood shrinks the spread
    torch.testing.assert_close(policies[True][1], initial_std, rtol=0, atol=0)
    for keep in (False, True):
        assert not torch.allclose(policies[keep][0], unwarmed_mean, atol=1e-3)


def test_keeping_the_spread_is_refused_without_a_warm_start() -> None:
    with pytest.raises(OptionError, match="warm_start_keeps_std"):
        AdversarialConfig(warm_start=False, warm_start_keeps_std=True)


def test_keeping_the_spread_is_refused_for_a_policy_without_one() -> None:
    policy = ActorCriticPolicy(spaces.Box(-1, 1, (3,)), spaces.Discrete(4), lambda _: 1e-3)
    obs, actions = torch.zeros(8, 3), torch.zeros(8, dtype=torch.long)
    with pytest.raises(HoilError, match="Gaussian policy"):
        behaviour_clone(policy, obs, actions, torch.ones(8), 1, 4, 1e-3, torch.Generator(),
                        fit_log_std=False)  # fmt: skip
    behaviour_clone(policy, obs, actions, torch.ones(8), 1, 4, 1e-3, torch.Generator())
