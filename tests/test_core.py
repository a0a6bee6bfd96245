"""The adversarial core: the rollout hook, rewards, discriminator training, determinism."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch
from gymnasium import spaces

from hoil.algorithms.adversarial import Adversarial
from hoil.algorithms.core import Method, PPOConfig, build_learner
from hoil.algorithms.discriminator import DiscriminatorConfig, DiscriminatorTrainer, Samples
from hoil.algorithms.nets import ObsActDiscriminator
from hoil.algorithms.ppo_l import PPOL
from hoil.algorithms.rollout import RolloutBatch
from hoil.data.containers import Demonstrations, EvolvingData
from hoil.errors import BudgetExceededError, HoilError, OptionError
from hoil.oracle import Budget
from hoil.testing import PointTargetEnv, counter_split, random_zoo_policy

SMALL_PPO = PPOConfig(n_envs=2, n_steps=64, batch_size=32, n_epochs=2)


def _counter_data() -> tuple[Demonstrations, EvolvingData]:
    n = 14
    t = np.arange(n, dtype=np.float64) % 7
    starts = np.array([0, 7, 14])
    demos = Demonstrations("Counter-v0", np.stack([t, 2000 + t], 1), np.ones(n, np.int64),
                           starts, np.zeros(2))  # fmt: skip
    evolving = EvolvingData("Counter-v0", np.stack([t, 2000 + t], 1),
                            np.stack([1000 + t, 3000 + t], 1), np.zeros(n, np.int64), starts,
                            np.zeros(2))  # fmt: skip
    return demos, evolving


class Recorder(Method):
    """Reveals every sample of each rollout and records what it saw."""

    name = "recorder"

    def __init__(self) -> None:
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []

    def on_rollout(self, batch: RolloutBatch) -> torch.Tensor:
        views = self.context.oracle.reveal(batch.keys)
        self.seen.append((batch.obs.numpy().copy(), views))
        return torch.full((len(batch.obs),), 0.5)


def test_hook_keys_name_the_observations_the_actions_were_taken_on() -> None:
    demos, evolving = _counter_data()
    method = Recorder()
    ppo = PPOConfig(n_envs=2, n_steps=16, batch_size=16, n_epochs=1, normalize_observations=False)
    model, _ = build_learner(counter_split(), method, demos, evolving, Budget(float("inf")), ppo, 0)
    model.learn(64)
    assert len(method.seen) == 2
    for learner_obs, expert_views in method.seen:
        # learner view [1000 + t, 3000 + t], expert view [t, 2000 + t] of the same step
        np.testing.assert_array_equal(learner_obs[:, 0] - 1000, expert_views[:, 0])
        np.testing.assert_array_equal(learner_obs[:, 1] - 1000, expert_views[:, 1])


def test_a_fixed_observation_scale_normalises_for_policy_and_methods_and_stays_fixed() -> None:
    """``ppo.observation_scale`` (Atari RAM: 1/255): what the hook, the policy and the
    context's normaliser see is the raw view times the scale, before and after
    training, pi_1's data do not seed it, and it pickles (checkpoints) still fixed."""
    import pickle

    demos, evolving = _counter_data()
    method = Recorder()
    ppo = PPOConfig(n_envs=2, n_steps=16, batch_size=16, n_epochs=1, observation_scale=1e-3)
    model, context = build_learner(
        counter_split(), method, demos, evolving, Budget(float("inf")), ppo, 0
    )
    model.learn(64)
    for learner_obs, expert_views in method.seen:  # learner view = expert view + 1000
        np.testing.assert_allclose(learner_obs, (expert_views + 1000) * 1e-3, rtol=1e-6)
    raw = np.array([[1003.0, 3005.0]])
    np.testing.assert_allclose(context.normalize_learner_obs(raw), raw * 1e-3)
    np.testing.assert_allclose(context.unnormalize_learner_obs(raw * 1e-3), raw)
    stats = pickle.loads(pickle.dumps(model.get_env().obs_rms))
    stats.update(np.full((5, 2), 7.0))
    np.testing.assert_array_equal(stats.mean, [0.0, 0.0])


def test_the_learners_activation_is_the_configured_one() -> None:
    """``ppo.activation``: ReLU (the zoo's Atari RAM recipe) or tanh in every hidden
    layer of the actor and the critic, none of the other."""
    demos, evolving = _counter_data()
    for name, kind, other in (("tanh", torch.nn.Tanh, torch.nn.ReLU),
                              ("relu", torch.nn.ReLU, torch.nn.Tanh)):  # fmt: skip
        ppo = PPOConfig(n_envs=2, n_steps=16, batch_size=16, n_epochs=1, activation=name)
        model, _ = build_learner(counter_split(), Recorder(), demos, evolving, Budget(0), ppo, 0)
        layers = list(model.policy.mlp_extractor.modules())
        assert sum(isinstance(m, kind) for m in layers) == 4  # 2 hidden layers x (pi, vf)
        assert not any(isinstance(m, other) for m in layers)


def test_ppo_updates_on_the_scaled_ram_it_acted_on() -> None:
    """Atari's RAM is uint8; scaled by 1/255 it must reach PPO's rollout buffer (and the
    hook's batch) as those floats, not cast back to the env's uint8 (0 or 1), for the
    true-reward learner and a learned-reward one alike."""
    n = 4
    starts = np.array([0, 2, 4])
    demos = Demonstrations("Qbert-v5", np.zeros((n, 4, 84, 84), np.uint8),
                           np.zeros(n, np.int64), starts, np.zeros(2))  # fmt: skip
    evolving = EvolvingData("Qbert-v5", demos.observations, np.zeros((n, 128), np.uint8),
                            np.zeros(n, np.int64), starts, np.zeros(2))  # fmt: skip
    ppo = PPOConfig(n_envs=2, n_steps=16, batch_size=16, n_epochs=1, observation_scale=1 / 255)
    for method in (PPOL(), Recorder()):
        model, _ = build_learner("Qbert", method, demos, evolving, Budget(float("inf")), ppo, 0)
        model.learn(32)
        stored = model.rollout_buffer.observations
        assert stored.dtype == np.float32 and np.all((stored >= 0) & (stored <= 1))
        assert np.any((stored > 0) & (stored < 1))  # RAM bytes other than 0 and 255
    for learner_obs, _views in method.seen:
        assert np.any((learner_obs > 0) & (learner_obs < 1))
        np.testing.assert_array_equal(np.round(learner_obs * 255) / 255, learner_obs)


def test_hook_sees_actions_clipped_as_the_env_received_them() -> None:
    """PPO stores its unclipped Gaussian samples; the demonstrations hold clipped
    actions, so the discriminators must see clipped ones too (else the range alone
    tells learner from expert), while PPO's own buffer keeps the samples."""
    from types import SimpleNamespace

    from hoil.algorithms.rollout import RelabelingRolloutBuffer

    seen: list[torch.Tensor] = []

    def hook(batch: RolloutBatch) -> torch.Tensor:
        seen.append(batch.actions)
        return torch.zeros(len(batch.actions))

    box = spaces.Box(-1.0, 1.0, (2,), np.float32)
    buffer = RelabelingRolloutBuffer(
        2, spaces.Box(-5, 5, (3,)), box, n_envs=1, hook=hook,
        keys_source=SimpleNamespace(acted_keys=np.zeros(1, np.int64), terminated=np.zeros(1, bool)),
    )  # fmt: skip
    sampled = np.array([[[3.0, -0.5]], [[-2.0, 0.25]]], np.float32)
    for action in sampled:
        buffer.add(np.zeros((1, 3)), action, np.zeros(1), np.zeros(1, bool),
                   torch.zeros(1), torch.zeros(1))  # fmt: skip
    buffer.compute_returns_and_advantage(torch.zeros(1), np.zeros(1, bool))
    np.testing.assert_array_equal(seen[0].numpy(), [[1.0, -0.5], [-1.0, 0.25]])
    np.testing.assert_array_equal(buffer.actions, sampled)


def test_hook_cannot_exceed_the_budget() -> None:
    demos, evolving = _counter_data()
    ppo = PPOConfig(n_envs=2, n_steps=16, batch_size=16, n_epochs=1)
    model, _ = build_learner(counter_split(), Recorder(), demos, evolving, Budget(0.5), ppo, 0)
    with pytest.raises(BudgetExceededError):
        model.learn(32)  # revealing all 32 samples needs 32 queries; 16 are released


@pytest.mark.parametrize(
    ("schedule", "expected"), [("constant", [1.0, 1.0]), ("linear", [0.75, 0.5])]
)
def test_a_linear_learning_rate_decays_over_the_run_not_over_each_segment(
    schedule: str, expected: list[float]
) -> None:
    """A run trains one ``learn`` call a segment; the linear rate's progress is the
    run's (``schedule_steps``): after one rollout of four it is 3/4 of the start,
    after two 1/2. SB3's own progress (each call's) would reach 0 at every call's end."""
    demos, evolving = _counter_data()
    ppo = PPOConfig(n_envs=2, n_steps=16, batch_size=16, n_epochs=1,
                    learning_rate=1e-3, learning_rate_schedule=schedule)  # fmt: skip
    model, _ = build_learner(counter_split(), PPOL(), demos, evolving, Budget(0), ppo, 0,
                             schedule_steps=4 * 32)  # fmt: skip
    rates = []
    for _ in range(2):
        model.learn(32, reset_num_timesteps=False)
        rates.append(model.policy.optimizer.param_groups[0]["lr"] / 1e-3)
    np.testing.assert_allclose(rates, expected)


def test_discriminator_learns_a_separable_problem_and_weights_count() -> None:
    g = torch.Generator().manual_seed(0)
    box = spaces.Box(-1, 1, (1,))
    trainer = DiscriminatorTrainer(ObsActDiscriminator(2, box, (32, 32)),
                                   DiscriminatorConfig(epochs=20, batch_size=64), g)  # fmt: skip
    pos = Samples(torch.randn(512, 2, generator=g) + 2, torch.zeros(512, 1), torch.ones(512))
    neg = Samples(torch.randn(512, 2, generator=g) - 2, torch.zeros(512, 1), torch.ones(512))
    first = trainer.fit(pos, neg)
    later = trainer.fit(pos, neg)
    assert later["loss"] < first["loss"]
    assert later["accuracy_expert_side"] > 0.95 and later["accuracy_learner_side"] > 0.95
    # Positives of weight 0 teach nothing: what they hold does not change the result.
    results = []
    for shift in (2.0, -5.0):
        torch.manual_seed(1)
        net = ObsActDiscriminator(2, box, (32, 32))
        blind = DiscriminatorTrainer(net, DiscriminatorConfig(epochs=2, batch_size=64),
                                     torch.Generator().manual_seed(2))  # fmt: skip
        zero = Samples(pos.obs + shift, pos.actions, torch.zeros(512))
        blind.fit(zero, neg)
        results.append(torch.cat([p.detach().flatten() for p in net.parameters()]))
    torch.testing.assert_close(results[0], results[1])


def _separable(config: DiscriminatorConfig) -> tuple[DiscriminatorTrainer, Samples, Samples]:
    g = torch.Generator().manual_seed(0)
    torch.manual_seed(0)
    trainer = DiscriminatorTrainer(ObsActDiscriminator(2, spaces.Box(-1, 1, (1,)), (32, 32)),
                                   config, g)  # fmt: skip
    pos = Samples(torch.randn(512, 2, generator=g) + 2, torch.zeros(512, 1), torch.ones(512))
    neg = Samples(torch.randn(512, 2, generator=g) - 2, torch.zeros(512, 1), torch.ones(512))
    return trainer, pos, neg


def test_a_gradient_penalty_keeps_the_discriminator_smooth_and_still_right() -> None:
    """Between the two sides the penalised logit's gradient stays below norm 1 (it
    is pushed towards 1 from wherever it would be); without it the boundary is
    steeper. Both still separate the sides."""
    steepest = {}
    for penalty in (0.0, 10.0):
        trainer, pos, neg = _separable(DiscriminatorConfig(epochs=30, batch_size=64,
                                                           gradient_penalty=penalty))  # fmt: skip
        stats = trainer.fit(pos, neg)
        assert stats["accuracy_expert_side"] > 0.95 and stats["accuracy_learner_side"] > 0.95
        mix = torch.rand((512, 1), generator=torch.Generator().manual_seed(5))
        between = (mix * pos.obs + (1 - mix) * neg.obs).requires_grad_(True)
        logits = trainer.net(between, torch.zeros(512, 1))
        steepest[penalty] = float(torch.autograd.grad(logits.sum(), between)[0].norm(dim=1).max())
    assert steepest[10.0] < 1.0 < steepest[0.0]


def test_input_noise_keeps_a_separable_discriminator_from_saturating() -> None:
    """Two sides 4 std apart: without noise D goes to 0 and 1 on them; with instance
    noise of std 3 they overlap in training and D stays away from the ends, still on
    the right side of 0.5 for most samples."""
    confidence = {}
    for noise in (0.0, 3.0):
        config = DiscriminatorConfig(epochs=100, batch_size=64, learning_rate=1e-3,
                                     input_noise=noise)  # fmt: skip
        trainer, pos, neg = _separable(config)
        trainer.fit(pos, neg)
        d_pos, d_neg = trainer.prob(pos.obs, pos.actions), trainer.prob(neg.obs, neg.actions)
        assert (d_pos > 0.5).float().mean() > 0.9 and (d_neg < 0.5).float().mean() > 0.9
        confidence[noise] = float(torch.cat([d_pos, 1 - d_neg]).median())
    assert confidence[3.0] < 0.9 < 0.99 < confidence[0.0]  # measured: 0.878 and 0.999


def test_standardized_inputs_give_a_penalised_discriminator_its_signal_at_byte_scale() -> None:
    """RAM / 255: two sides 4 std apart, but only 4/255 apart in input units. Under a
    gradient penalty of 10 the logit barely moves across that distance; standardised
    by the positives' statistics (set at the first update, kept in the state_dict)
    the same penalised D separates them."""
    gaps = {}
    for standardize in (False, True):
        config = DiscriminatorConfig(
            epochs=30,
            batch_size=64,
            gradient_penalty=10.0,
            learning_rate=1e-3,
            standardize_inputs=standardize,
        )
        trainer, pos, neg = _separable(config)
        pos = Samples(pos.obs / 255, pos.actions, pos.weights)
        neg = Samples(neg.obs / 255, neg.actions, neg.weights)
        trainer.fit(pos, neg)
        gaps[standardize] = float(trainer.logits(pos.obs, pos.actions).mean()
                                  - trainer.logits(neg.obs, neg.actions).mean())  # fmt: skip
    assert gaps[True] > 2.0 > 0.1 > abs(gaps[False])  # measured: 2.70 and -0.002
    net = trainer.net
    z = net.standardize(pos.obs)
    torch.testing.assert_close(z.mean(0), torch.zeros(2), atol=1e-4, rtol=0)
    torch.testing.assert_close(z.std(0, correction=0), torch.ones(2), atol=1e-3, rtol=0)
    far = net.standardize(torch.tensor([[1.0, -1.0]]))  # some 250 std away: clipped
    assert far.tolist() == [[net.STANDARDIZED_CLIP, -net.STANDARDIZED_CLIP]]
    fresh = DiscriminatorTrainer(ObsActDiscriminator(2, spaces.Box(-1, 1, (1,)), (32, 32)),
                                 trainer.config, torch.Generator())  # fmt: skip
    fresh.net.load_state_dict(net.state_dict())  # a resumed run: statistics and all
    torch.testing.assert_close(fresh.logits(neg.obs, neg.actions),
                               trainer.logits(neg.obs, neg.actions))  # fmt: skip
    plain, _, _ = _separable(DiscriminatorConfig())
    assert "obs_mean" not in plain.net.state_dict()  # off: the checkpoints of before load
    with pytest.raises(OptionError, match="flat views"):
        DiscriminatorTrainer(
            ObsActDiscriminator((4, 84, 84), spaces.Discrete(3)),
            DiscriminatorConfig(standardize_inputs=True),
            torch.Generator(),
        )


def test_steps_per_update_and_the_learning_rate_decay() -> None:
    trainer, pos, neg = _separable(DiscriminatorConfig(steps_per_update=3,
                                                       learning_rate_decay=0.5))  # fmt: skip
    trainer.fit(pos, neg)
    trainer.fit(pos, neg)
    state = trainer.optimizer.state_dict()["state"]
    assert {int(v["step"]) for v in state.values()} == {6}  # 3 minibatches per update
    assert trainer.optimizer.param_groups[0]["lr"] == pytest.approx(3e-4 * 0.25)


def _hopper_run(
    method: Method, seed: int, tmp_path, budget: Budget | None = None
) -> tuple[object, dict]:
    from hoil.data.datasets import load_demonstrations, load_evolving

    policy = tmp_path / "p.npz"
    random_zoo_policy("Hopper-v5", "state", seed=1).save(policy)
    demos = load_demonstrations("Hopper", 2, policy=str(policy), cache=tmp_path)
    evolving = load_evolving("Hopper", 2, policy=str(policy), cache=tmp_path)
    budget = budget or Budget(0)
    model, context = build_learner("Hopper", method, demos, evolving, budget, SMALL_PPO, seed)
    model.learn(512)
    return model, context


def test_gail_and_ppo_l_run_and_repeat_exactly(tmp_path) -> None:
    runs = []
    for _ in range(2):
        method = Adversarial(name="gail")
        model, context = _hopper_run(method, 3, tmp_path)
        params = torch.cat([p.detach().flatten() for p in model.policy.parameters()])
        runs.append((params, method.metrics(), context.oracle.metrics()))
    torch.testing.assert_close(runs[0][0], runs[1][0], rtol=0, atol=0)
    assert runs[0][1] == runs[1][1] and "disc/loss" in runs[0][1]
    assert runs[0][2]["oracle/queries_used"] == 0 and runs[0][2]["oracle/steps"] == 512
    model, _ = _hopper_run(PPOL(), 3, tmp_path)
    assert model.num_timesteps == 512


def test_importance_weights_mean_one_clipped_with_ess() -> None:
    from hoil.algorithms.weighting import importance_weights

    w, ess = importance_weights(torch.log(torch.tensor([1.0, 1.0, 1.0, 1.0])), clip=10)
    torch.testing.assert_close(w, torch.ones(4))
    assert ess == pytest.approx(1.0)
    w, ess = importance_weights(torch.log(torch.tensor([1.0, 1.0, 1.0, 97.0])), clip=2.0)
    # mean-1: [0.04, 0.04, 0.04, 3.88] -> clip at 2 -> renormalise to mean 1
    expected = torch.tensor([0.04, 0.04, 0.04, 2.0]) / torch.tensor([0.04, 0.04, 0.04, 2.0]).mean()
    torch.testing.assert_close(w, expected)
    assert ess == pytest.approx(float(w.sum() ** 2 / (w**2).sum()) / 4)


def test_bounded_importance_weights_have_mean_one_and_none_above_the_clip() -> None:
    from hoil.algorithms.weighting import importance_weights

    # mean-1 [0.04, 0.04, 0.04, 3.88]: renormalise ends at 1.92 > clip 1.5; bounded
    # scales the three small ones until the mean is 1 with the large one at the clip
    logits = torch.log(torch.tensor([1.0, 1.0, 1.0, 97.0]))
    once, _ = importance_weights(logits, clip=1.5)
    assert float(once.max()) > 1.5
    w, ess = importance_weights(logits, clip=1.5, rule="bounded")
    torch.testing.assert_close(w, torch.tensor([5 / 6, 5 / 6, 5 / 6, 1.5]))
    assert ess == pytest.approx(float(w.sum() ** 2 / (w**2).sum()) / 4)
    g = torch.Generator().manual_seed(3)
    for spread in (0.5, 4.0, 15.0):  # Swimmer's D_w1 logits span about 15
        logits = torch.randn(5_000, generator=g) * spread
        w, ess = importance_weights(logits, clip=10.0, rule="bounded")
        assert float(w.max()) <= 10.0 and float(w.mean()) == pytest.approx(1.0, abs=1e-5)
        assert ess >= 0.1 - 1e-6  # mean 1 under a cap of 10: at least a tenth of the samples
        order = torch.argsort(logits)  # the order of alpha is kept
        assert bool((w[order][1:] >= w[order][:-1] - 1e-6).all())
        once, _ = importance_weights(logits, clip=10.0)
        if spread == 0.5:  # the clip binds neither rule: the two agree
            assert float(once.max()) < 10.0
            torch.testing.assert_close(w, once)
        else:
            assert float(once.max()) > 10.0
    alpha = torch.exp(torch.tensor([0.0, 1.0, 2.0]))
    w, _ = importance_weights(torch.log(alpha), clip=math.inf, rule="bounded")
    torch.testing.assert_close(w, alpha / alpha.mean())  # no clip: alpha at mean 1


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"clip_rule": "soft"}, "clip_rule must be one of renormalise, bounded"),
        ({"clip_rule": "bounded", "clip": 0.5}, "needs clip >= 1"),
    ],
)
def test_a_bad_clip_rule_is_a_one_line_error(options, match) -> None:
    from hoil.algorithms.weighting import WeightingConfig

    with pytest.raises(OptionError, match=match):
        WeightingConfig(**options)


def test_random_queries_stay_within_the_budget_and_skip_revealed() -> None:
    from hoil.algorithms.queries import Candidates, random_queries

    g = torch.Generator().manual_seed(0)
    revealed = np.zeros(10, dtype=bool)
    revealed[:4] = True
    c = Candidates(np.arange(10), revealed, np.zeros(10))
    picks = random_queries(c, 3.7, g)
    assert len(picks) == 3 and not revealed[picks].any() and len(set(picks)) == 3
    assert len(random_queries(c, float("inf"), g)) == 6
    assert len(random_queries(c, 0.0, g)) == 0


@pytest.mark.parametrize("name", ["iw", "gail-rand", "iw-rand"])
def test_weighted_and_querying_methods_run_within_budget(name: str, tmp_path) -> None:
    from hoil.algorithms.registry import make_method

    method = make_method(name, {"weighting": {"pretrain_steps": 20}})
    _, context = _hopper_run(method, 0, tmp_path, budget=Budget(0.25))
    metrics = context.oracle.metrics()
    assert metrics["oracle/queries_used"] <= metrics["oracle/queries_allowed"] == 128
    if name == "iw":
        assert metrics["oracle/queries_used"] == 0
        assert 0 < method.metrics()["alpha/effective_sample_size"] <= 1
    else:
        assert metrics["oracle/queries_used"] > 0


def test_the_clip_rule_reaches_a_weighted_method(tmp_path) -> None:
    """``weighting.clip_rule`` is the alpha that IW's D_w2 positives carry: bounded keeps
    every weight at the clip or below, the shipped rule lifts the largest above it."""
    from hoil.algorithms.registry import make_method

    largest = {}
    for rule in ("renormalise", "bounded"):
        options = {"weighting": {"pretrain_steps": 20, "clip": 1.2, "clip_rule": rule}}
        method = make_method("iw", options)
        _hopper_run(method, 0, tmp_path)
        largest[rule] = method.metrics()["alpha/max"]
    assert largest["bounded"] <= 1.2 + 1e-6 < largest["renormalise"]


def test_method_options_are_checked() -> None:
    from hoil.algorithms.registry import make_method

    assert make_method("iw", {"update_every": 1}).config.update_every == 1
    with pytest.raises(HoilError, match=r"iw.weighting: unknown option 'stepz'"):
        make_method("iw", {"weighting": {"stepz": 1}})
    with pytest.raises(HoilError, match="unknown method 'gial'"):
        make_method("gial")
    with pytest.raises(HoilError, match="takes no options"):
        make_method("ppo-l", {"update_every": 1})
    assert make_method("iwre", {"queried_share": 0.5}).config.queried_share == 0.5
    for bad in (0, 1, 1.5, True, "half"):  # range, or type, refused by name
        with pytest.raises(HoilError, match=r"queried_share(: expected a| must be a) number"):
            make_method("iwre", {"queried_share": bad})


def _point_target_data(episodes: int) -> tuple[Demonstrations, EvolvingData]:
    from hoil.data.collect import collect
    from hoil.testing import point_target_expert, point_target_split

    split = point_target_split()
    recorded = collect(split, point_target_expert, "expert", ("expert",), episodes, seed=0)
    obs = np.concatenate([np.stack(e.views["expert"][:-1]) for e in recorded])
    actions = np.concatenate([np.stack(e.actions) for e in recorded])
    starts = np.arange(episodes + 1) * PointTargetEnv.length
    returns = np.array([sum(e.rewards) for e in recorded])
    demos = Demonstrations(split.name, obs, actions, starts, returns)
    return demos, EvolvingData(split.name, obs, obs, actions, starts, returns)


@pytest.mark.slow
def test_homogeneous_gail_learns_the_point_target_task() -> None:
    """GAIL with expert demonstrations as positives gets most of the way to the expert."""
    from hoil.algorithms.adversarial import PRESETS, Adversarial
    from hoil.testing import point_target_split
    from hoil.zoo.acting import evaluate, random_actor

    split = point_target_split()
    demos, evolving = _point_target_data(20)
    disc = DiscriminatorConfig(epochs=10)
    config = replace(PRESETS["gail-homogeneous"], update_every=1, discriminator=disc)
    method = Adversarial(config, "gail-homogeneous")
    ppo = PPOConfig(n_envs=4, n_steps=128, batch_size=64, n_epochs=5)
    model, _context = build_learner(split, method, demos, evolving, Budget(0), ppo, seed=0)
    losses = []
    for _ in range(6):
        model.learn(4096, reset_num_timesteps=False)
        losses.append(method.metrics()["disc/loss"])
    venv = model.get_env()

    def act(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return model.policy.predict(venv.normalize_obs(obs), deterministic=True)[0]

    learned = evaluate(act, split, "learner", 20, seed=100).mean()
    random = evaluate(random_actor(split, "learner"), split, "learner", 20, seed=100).mean()
    expert = demos.returns.mean()
    score = (learned - random) / (expert - random)
    assert score > 0.8, (learned, random, expert)
    assert losses[-1] < losses[0] - 0.05  # the discriminator's loss came down
