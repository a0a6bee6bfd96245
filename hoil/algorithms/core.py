"""The adversarial imitation core: a method's hooks around an unmodified SB3 PPO.

A method (GAIL, IW, IWRE, ...) is a :class:`Method`: ``setup`` once with the
run's :class:`LearnerContext` (datasets, oracle, normaliser), then ``on_rollout``
for every rollout of the learner, which returns the learned reward of each
transition (see :mod:`hoil.algorithms.rollout` for how it reaches PPO).
:func:`build_learner` composes the learner's env, the normaliser, the hook and
PPO.

The learner's env stack, innermost first::

    paired sub-envs (Monitor: true returns for the logs)
    -> TwoViewVecEnv        O_L out, O_E into the oracle
    -> HiddenRewardVecEnv   reward 0 to PPO, keys of acted-on observations
    -> VecNormalize         observations normalised (policy and discriminators)
    -> PPO with RelabelingRolloutBuffer(hook = method.on_rollout)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.running_mean_std import RunningMeanStd
from torch import nn

from hoil.algorithms.rollout import HiddenRewardVecEnv, RelabelingRolloutBuffer, RolloutBatch
from hoil.data.containers import Demonstrations, EvolvingData
from hoil.envs import make_two_view_vec_env
from hoil.errors import HoilError
from hoil.oracle import Budget, OracleAccess, QueryOracle
from hoil.schedules import LinearSchedule
from hoil.splits import Split, load_split

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}
"""The learner's hidden-layer activations, by ``PPOConfig.activation``."""
LEARNING_RATE_SCHEDULES = ("constant", "linear")
"""``PPOConfig.learning_rate_schedule``'s values."""


@dataclass(frozen=True)
class PPOConfig:
    """PPO settings of the learner (SB3 names; defaults: the zoo's MuJoCo recipe)."""

    n_envs: int = 8
    n_steps: int = 256
    """Steps per sub-env per rollout (rollout size ``n_envs * n_steps``)."""
    batch_size: int = 64
    n_epochs: int = 10
    learning_rate: float = 3e-4
    learning_rate_schedule: str = "constant"
    """``constant``, or ``linear``: from ``learning_rate`` down to 0 at the run's last
    step (the zoo's recipes' schedule; the decay spans the whole run, across its
    segments and resumes)."""
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    """The hidden layers' activation: ``tanh`` (SB3's MuJoCo default) or ``relu``
    (the zoo's Atari RAM recipe)."""
    normalize_observations: bool = True
    """VecNormalize's running mean/std on O_L, for the policy and the discriminators."""
    normalizer_from_pi1: bool = True
    """Start VecNormalize's statistics from pi_1's learner view (the evolving data),
    before the method's setup, so that a warm start clones pi_1 under the statistics
    the policy then acts with (``False``: mean 0, variance 1 until the first steps).
    Methods with the true reward (PPO-L) never see pi_1's data and start from 0/1."""
    observation_scale: float | None = None
    """Normalise O_L by this fixed factor instead of running statistics (Atari RAM:
    1/255, the zoo's RAM recipe too). On RAM, statistics from pi_1's data give a
    byte that pi_1 rarely changes a variance near 0, so any other policy's value
    there lands at the +-10 clip: 85% of the Qbert expert's samples have such a byte
    under pi_1's statistics, and a discriminator separates on it. ``None``: running
    statistics (``normalizer_from_pi1`` then seeds them)."""

    def ppo_kwargs(self) -> dict[str, Any]:
        kwargs = asdict(self)
        for key in ("n_envs", "net_arch", "activation", "normalize_observations",
                    "normalizer_from_pi1", "observation_scale",
                    "learning_rate_schedule"):  # fmt: skip
            kwargs.pop(key)
        if self.learning_rate_schedule == "linear":
            kwargs["learning_rate"] = LinearSchedule(self.learning_rate)
        return kwargs


class FixedObservationScale(RunningMeanStd):
    """VecNormalize's observation statistics frozen at mean 0 and variance
    ``scale**-2 - epsilon``, so that its ``normalize_obs`` is ``obs * scale`` (clipped
    at +-10) and ``unnormalize_obs`` the inverse, for the policy and every
    discriminator alike; the running updates of training are ignored. It pickles
    with the normaliser (checkpoints, ``vecnormalize.pkl``) and stays fixed there."""

    def __init__(self, shape: tuple[int, ...], scale: float, epsilon: float) -> None:
        super().__init__(shape=shape)
        self.scale = scale
        self.mean = np.zeros(shape, np.float64)
        self.var = np.full(shape, scale**-2 - epsilon, np.float64)

    def update(self, arr: np.ndarray) -> None:
        del arr

    def update_from_moments(self, *args: Any) -> None:
        del args


@dataclass
class LearnerContext:
    """What a method may use. Note what is absent: no expert view of the learner's
    own samples, except through ``oracle.reveal``."""

    split: Split
    demonstrations: Demonstrations
    """The expert's (o_E, a): for methods that train D_w1."""
    evolving: EvolvingData
    """pi_1's paired (o_E, o_L, a)."""
    oracle: OracleAccess
    """Query access only: reveal under the budget, read the counts."""
    action_space: spaces.Space
    learner_obs_dim: int
    normalize_learner_obs: Any
    """``(n, *O_L) raw -> normalised`` with the policy's current statistics."""
    unnormalize_learner_obs: Any
    """The inverse (up to VecNormalize's clipping at +-10 standard deviations)."""
    generator: torch.Generator
    """The method's random source (seeded with the run)."""
    policy: Any = None
    """The learner's SB3 policy (for methods that train it directly: BC, LBC)."""
    gamma: float = 0.99
    """The learner's discount (the value of an absorbing state's reward for ever)."""
    log: dict[str, float] = field(default_factory=dict)
    reference: EvolvingData | None = None
    """Paired data of policies that imitate nobody (random, no-op), recorded with
    pi_1's (``data.reference``): D_w1's negatives beside pi_1's; ``None``: none."""


class Method(ABC):
    """An imitation method as hooks on the learner's rollouts."""

    name: ClassVar[str]
    uses_true_reward: ClassVar[bool] = False
    """PPO-L: the learner gets the env's reward and no hook runs."""
    offline: ClassVar[bool] = False
    """BC: no env steps; the run calls ``fit_policy(policy, context)`` once."""
    ppo_overrides: ClassVar[dict[str, Any]] = {}
    """PPO settings the method needs (LBC: learning rate 0, PPO only collects)."""
    unlimited_budget_only: ClassVar[bool] = False
    """LBC: reads the expert view of every sample, so it runs at budget ``inf`` only."""
    homogeneous_only: ClassVar[bool] = False
    """Needs a split whose two views are the same (``gail-homogeneous``): not a HOIL
    method, so the sweep presets leave it out."""

    def will_query(self, budget: Budget) -> bool:
        """Whether it ever asks the oracle under ``budget`` (those that never do take
        no budget: their runs are named without one)."""
        del budget
        return False

    def offers_hon_labels(self, budget: Budget) -> bool:
        """Whether, under ``budget``, it has the D_w1 (and g1) whose H/O/N labels the
        diagnostics read (``expert_view_verdict``, ``learner_view_labels``)."""
        del budget
        return False

    def setup(self, context: LearnerContext) -> None:
        """Once, before the first rollout (pretraining goes here)."""
        self.context = context

    @abstractmethod
    def on_rollout(self, batch: RolloutBatch) -> torch.Tensor:
        """The learned reward of every transition of ``batch``, shape ``(n,)``."""

    def metrics(self) -> dict[str, float]:
        """Namespaced numbers to log after each rollout (``disc/loss``, ...)."""
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned (stateless methods: nothing)."""
        del state


HOOK_PARAMS = ("rollout_buffer_class", "rollout_buffer_kwargs")
"""PPO's attributes that hold the method's hook (the method and the env it reads
keys from): never pickled into a saved model."""


class LearnerPPO(PPO):
    """SB3's PPO whose ``save`` leaves out the rollout hook, so that
    ``model.save(path)`` works on a hoil learner and writes a plain PPO zip that
    ``PPO.load`` reads without hoil's objects (the hook cannot be pickled)."""

    schedule_steps: int | None = None
    """The run's env steps, over which the schedules (the learning rate's) progress;
    ``None``: each ``learn`` call's, SB3's own. A hoil run trains in segments, one
    ``learn`` each, so SB3 alone would restart a linear decay every segment."""

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), *HOOK_PARAMS]

    def _update_current_progress_remaining(self, num_timesteps: int, total_timesteps: int) -> None:
        super()._update_current_progress_remaining(
            num_timesteps, self.schedule_steps or total_timesteps
        )


class _NoHook:
    def __call__(self, batch: RolloutBatch) -> torch.Tensor:
        return torch.zeros(len(batch.obs))


def build_learner(
    split: str | Split,
    method: Method,
    demonstrations: Demonstrations,
    evolving: EvolvingData,
    budget: Budget,
    ppo: PPOConfig,
    seed: int,
    device: str = "cpu",
    oracle: QueryOracle | None = None,
    schedule_steps: int | None = None,
    reference: EvolvingData | None = None,
) -> tuple[Any, LearnerContext]:
    """PPO over the two-view env with ``method``'s hook; returns ``(model, context)``.

    ``oracle`` is the run's oracle (a new one of ``budget`` if ``None``); the
    caller keeps it (for checkpoints), the method gets only ``oracle.access``.
    ``schedule_steps``: the run's env steps, the span of a ``linear`` learning rate
    (:attr:`LearnerPPO.schedule_steps`). ``reference``: see
    :attr:`LearnerContext.reference`.
    """
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import VecNormalize

    split = load_split(split)
    if demonstrations.split != split.name or evolving.split != split.name:
        raise HoilError(
            f"datasets of {demonstrations.split}/{evolving.split} cannot train on {split.name}"
        )
    if reference is not None and reference.split != split.name:
        raise HoilError(f"reference data of {reference.split} cannot train on {split.name}")
    if oracle is None:
        oracle = QueryOracle(budget)
    elif oracle.budget != budget:
        raise HoilError(f"the oracle's budget {oracle.budget} is not the run's {budget}")
    two_view = make_two_view_vec_env(split, ppo.n_envs, oracle, seed=seed)
    hidden = HiddenRewardVecEnv(two_view)
    norm_obs = ppo.normalize_observations
    if method.uses_true_reward:
        venv = VecNormalize(two_view, norm_obs=norm_obs, norm_reward=True, gamma=ppo.gamma)
    else:
        venv = VecNormalize(hidden, norm_obs=norm_obs, norm_reward=False, gamma=ppo.gamma)
    shape = venv.observation_space.shape
    if norm_obs and ppo.observation_scale is not None:
        venv.obs_rms = FixedObservationScale(shape, ppo.observation_scale, venv.epsilon)
    if norm_obs and not np.issubdtype(venv.observation_space.dtype, np.floating):
        # VecNormalize hands the policy float observations but keeps the env's space,
        # and SB3's rollout buffer stores observations in the space's dtype: Atari's
        # uint8 RAM, scaled to [0, 1], would be stored truncated to 0 or 1, and PPO
        # would update the policy on those instead of what it acted on.
        clip = float(venv.clip_obs)
        venv.observation_space = spaces.Box(-clip, clip, shape, np.float32)
    generator = torch.Generator().manual_seed(seed)
    context = LearnerContext(
        split=split,
        demonstrations=demonstrations,
        evolving=evolving,
        oracle=oracle.access,
        action_space=two_view.action_space,
        learner_obs_dim=int(np.prod(two_view.observation_space.shape)),
        normalize_learner_obs=venv.normalize_obs,
        unnormalize_learner_obs=venv.unnormalize_obs,
        generator=generator,
        gamma=ppo.gamma,
        reference=reference,
    )
    hook = _NoHook() if method.uses_true_reward else method.on_rollout
    model = LearnerPPO(
        "MlpPolicy",
        venv,
        seed=seed,
        device=device,
        policy_kwargs={
            "net_arch": {"pi": list(ppo.net_arch), "vf": list(ppo.net_arch)},
            "activation_fn": ACTIVATIONS[ppo.activation],
        },
        rollout_buffer_class=None if method.uses_true_reward else RelabelingRolloutBuffer,
        rollout_buffer_kwargs=None
        if method.uses_true_reward
        else {"hook": hook, "keys_source": hidden},
        **{**ppo.ppo_kwargs(), **method.ppo_overrides},
    )
    # a silent logger until a run sets its own: without one, every learn() makes SB3
    # configure its default, an empty folder in the temp dir (hundreds, over the tests)
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.schedule_steps = schedule_steps
    context.policy = model.policy
    seed_from_pi1 = ppo.normalizer_from_pi1 and ppo.observation_scale is None
    if norm_obs and seed_from_pi1 and not method.uses_true_reward:
        data = evolving.learner_observations.reshape(len(evolving), -1).astype(np.float64)
        venv.obs_rms.mean, venv.obs_rms.var = data.mean(0), data.var(0)
        venv.obs_rms.count = float(len(data))
    method.setup(context)
    return model, context
