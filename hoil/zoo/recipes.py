"""Training recipes of the zoo's experts: one SB3 configuration per env family.

Why PPO almost everywhere: on this project's reference machine (2 CPU cores) SB3's
SAC runs at about 65 env steps/s on Hopper, PPO with 8 sub-envs at about 2,300; PPO
with a few million steps reaches the experts the zoo needs in tens of minutes.
Humanoid is the exception: PPO's 1M-step expert (return 611) stays up 129 steps
and goes 0.5 m, so it does not walk, and standing still scores 0.70 of it. Its
recipe is SAC with rl-zoo3's MuJoCo settings (256x256 ReLU, batch 256, 10k random
warm-up steps, automatic entropy), which walks within 1M steps at the cost of
hours of CPU; the run checkpoints its replay buffer so that it resumes.
The starting points are the CleanRL / SB3 defaults for MuJoCo (64x64 tanh, GAE,
observation and reward normalisation, a linearly annealed learning rate) and the
PPO Atari settings (128 steps x 8 envs, 4 epochs, entropy 0.01), with RAM
scaled by 1/255 rather than normalised, a learning rate of 1e-3 and clip 0.2.

What an expert acts on (``acts_on``) is part of the recipe:

- ``"state"``: the env's full observation (MuJoCo). The expert is the data
  source; what HOIL records of it is its expert view O_E only.
- ``"learner"``: the learner view (Atari RAM). A CNN on pixels trains at about
  200 steps/s here, an MLP on RAM at thousands; the demonstrations are still
  recorded in the pixel view O_E.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Literal

from hoil.errors import HoilError

ActsOn = Literal["state", "learner", "expert"]
PRECISIONS = ("float32", "bfloat16")
"""The arithmetic of a CNN recipe's training (``hoil zoo train --precision``)."""
Algorithm = Literal["PPO", "SAC"]


@dataclass(frozen=True)
class Recipe:
    """How to train one family's expert (SB3 PPO, or SAC where PPO does not reach it)."""

    family: str
    """Split family, e.g. ``"Hopper"``; the env version is the split's."""
    total_steps: int
    """Env steps of the whole run."""
    variant: str = "default"
    """Which of the family's recipes (``hoil zoo train --recipe``): ``default``, or
    ``pixels`` for the Atari games (a CNN on the pixel view)."""
    acts_on: ActsOn = "state"
    """Which observation the expert's policy reads (see the module docstring)."""
    n_envs: int = 8
    """Sub-envs stepped together (DummyVecEnv): batches the policy's forward pass."""
    ppo: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of ``stable_baselines3.PPO`` (``learning_rate`` is the
    initial value of a linear decay to 0)."""
    algorithm: Algorithm = "PPO"
    sac: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of ``stable_baselines3.SAC`` (``algorithm="SAC"``; constant
    learning rate, one sub-env)."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden sizes of the actor and of the critic (separate networks)."""
    activation: Literal["tanh", "relu"] = "tanh"
    policy: Literal["mlp", "cnn"] = "mlp"
    """The actor's input layers: an MLP, or SB3's NatureCNN (``CnnPolicy``) on image
    observations, which then reach it scaled by ``obs_scale``, not by SB3."""
    log_std_init: float = 0.0
    normalize_reward: bool = True
    obs_scale: float | None = None
    """Multiply observations by this instead of normalising them (Atari RAM: 1/255).
    VecNormalize's running statistics blow up RAM bytes that rarely change, and
    PPO on Qbert's RAM then stays at random level (171 after 270k steps, against
    494 after 61k with 1/255 scaling, in this project's trials)."""
    checkpoint_every: int = 100_000
    """Env steps between checkpoints (each is evaluated and kept as a candidate
    for pi_1 and the paper-strength expert)."""
    dense_every: int = 20_000
    dense_until: int = 400_000
    """Checkpoints every ``dense_every`` steps until ``dense_until`` as well: the
    return climbs fastest early, and pi_1 (20-50% of the expert) lives there."""
    eval_episodes: int = 5
    """Episodes of the deterministic evaluation at each checkpoint."""
    deterministic: bool = True
    """Whether the shipped policies act greedily (MuJoCo) or sample (Atari, where
    a greedy policy can loop without acting)."""
    episodic_life: bool = False
    """Atari: a lost life ends the *training* episode (SB3's ``EpisodicLifeEnv``, as
    rl-zoo3's ``AtariWrapper``), so the value of dying is 0 rather than the rest of
    the game's; the game goes on from there, and evaluations and cards play whole
    games. The published PPO and DQN runs that leave Kangaroo's ground floor within
    10M steps all train this way."""
    climb_bonus: float = 0.0
    """Atari: a training-reward bonus per RAM row of height the player climbs above
    the highest it reached in its life (:class:`hoil.zoo.shaping.ClimbBonus`;
    Kangaroo only); 0 for none. Evaluations and cards score the game's own reward."""
    ladder_bonus: float = 0.0
    """With ``climb_bonus``: a bonus per unit of x the player comes closer to its
    floor's ladder than before in its life (first level only)."""

    def to_dict(self) -> dict[str, Any]:
        sac = self.algorithm == "SAC"
        # the variant and the policy only where they are not the defaults, so that the
        # configs of runs trained before they existed read the same
        other = {"variant": self.variant} if self.variant != "default" else {}
        other |= {"policy": self.policy} if self.policy != "mlp" else {}
        other |= {"episodic_life": True} if self.episodic_life else {}
        other |= {"climb_bonus": self.climb_bonus} if self.climb_bonus else {}
        other |= {"ladder_bonus": self.ladder_bonus} if self.ladder_bonus else {}
        return {
            "family": self.family,
            **other,
            "algorithm": self.algorithm,
            "total_steps": self.total_steps,
            "acts_on": self.acts_on,
            "n_envs": self.n_envs,
            **({"sac": dict(self.sac)} if sac else {"ppo": dict(self.ppo)}),
            "net_arch": list(self.net_arch),
            "activation": self.activation,
            "log_std_init": self.log_std_init,
            "normalize_observation": self.obs_scale is None,
            "observation_scale": self.obs_scale,
            "normalize_reward": self.normalize_reward,
            "learning_rate_schedule": "constant" if sac else "linear to 0",
            "checkpoint_every": self.checkpoint_every,
            "dense_checkpoints": {"every": self.dense_every, "until": self.dense_until},
            "eval_episodes": self.eval_episodes,
            "deterministic": self.deterministic,
        }


_MUJOCO_PPO: dict[str, Any] = {
    "n_steps": 256,  # x 8 envs = 2048 samples per update
    "batch_size": 64,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
}

_ATARI_RAM_PPO: dict[str, Any] = {
    "n_steps": 128,
    "batch_size": 256,
    "n_epochs": 4,
    "learning_rate": 1e-3,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.01,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
}

_MUJOCO_SAC: dict[str, Any] = {
    "learning_rate": 3e-4,
    "buffer_size": 1_000_000,
    "learning_starts": 10_000,
    "batch_size": 256,
    "tau": 0.005,
    "gamma": 0.99,
    "train_freq": 1,
    "gradient_steps": 1,
    "ent_coef": "auto",
}

RECIPES: dict[str, Recipe] = {
    recipe.family: recipe
    for recipe in (
        Recipe("Hopper", total_steps=1_500_000, ppo=_MUJOCO_PPO),
        Recipe("Walker2d", total_steps=1_500_000, ppo=_MUJOCO_PPO),
        # Swimmer's reward is a slow drift: a discount near 1 is what makes PPO
        # find the swimming gait (rl-zoo3 uses 0.9999 as well).
        Recipe("Swimmer", total_steps=1_000_000, ppo={**_MUJOCO_PPO, "gamma": 0.9999}),
        Recipe("Reacher", total_steps=1_000_000, ppo=_MUJOCO_PPO, checkpoint_every=50_000),
        Recipe(
            "Humanoid",
            total_steps=1_000_000,
            algorithm="SAC",
            sac=_MUJOCO_SAC,
            n_envs=1,
            net_arch=(256, 256),
            activation="relu",
            normalize_reward=False,
            obs_scale=1.0,  # rl-zoo3's SAC reads raw MuJoCo observations
        ),
        *(
            Recipe(
                game,
                total_steps=steps,
                acts_on="learner",
                obs_scale=1 / 255,
                ppo=_ATARI_RAM_PPO,
                activation="relu",
                net_arch=(256, 256),
                eval_episodes=3,
                deterministic=False,
            )
            # Kangaroo's return stays at random level until about 800k steps.
            for game, steps in (
                ("Qbert", 600_000),
                ("ChopperCommand", 600_000),
                ("Kangaroo", 1_500_000),
            )
        ),
    )
}


_ATARI_PIXEL_PPO: dict[str, Any] = {
    # rl-zoo3's PPO Atari settings (clip 0.1; its learning rate 2.5e-4, decayed linearly)
    **_ATARI_RAM_PPO,
    "learning_rate": 2.5e-4,
    "clip_range": 0.1,
}

_LARGE_BATCH_PPO: dict[str, Any] = {
    # Sample Factory's MuJoCo settings (sf_examples/mujoco/mujoco_params.py), whose
    # Humanoid-v4 models walk (5,400-7,300) after 10M steps: 64 envs x 64 steps, 2
    # epochs of 4 minibatches, a high learning rate decayed linearly
    "n_steps": 64,
    "batch_size": 1024,
    "n_epochs": 2,
    "learning_rate": 2.95e-3,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 1.3,
    "max_grad_norm": 3.5,
}

VARIANTS: dict[tuple[str, str], Recipe] = {
    ("Humanoid", "ppo-large-batch"): Recipe(
        "Humanoid",
        variant="ppo-large-batch",
        total_steps=10_000_000,
        n_envs=64,
        ppo=_LARGE_BATCH_PPO,
        checkpoint_every=500_000,
        dense_every=250_000,
        dense_until=2_000_000,
    ),
    **{
        (game, "episodic-life"): replace(RECIPES[game], variant="episodic-life", episodic_life=True)
        for game in ("Qbert", "ChopperCommand", "Kangaroo")
    },
    # Kangaroo's default, episodic-life and pixel runs stay on the ground floor (at most
    # 1,800 a game): this one pays for the way to each ladder (2 per unit of x, the
    # first ladder about 106 from the start) and for the climb (50 per row, a floor
    # about 7 rows; a monkey punched is 200), and ends the training episode with a life
    ("Kangaroo", "climb"): replace(
        RECIPES["Kangaroo"],
        variant="climb",
        total_steps=3_000_000,
        episodic_life=True,
        climb_bonus=50.0,
        ladder_bonus=2.0,
    ),
    **{
        (game, "pixels"): Recipe(
            game,
            variant="pixels",
            total_steps=2_000_000,
            acts_on="expert",
            policy="cnn",
            obs_scale=1 / 255,
            ppo=_ATARI_PIXEL_PPO,
            activation="relu",
            net_arch=(),  # NatureCNN's 512 features straight into the heads, as rl-zoo3
            eval_episodes=3,
            deterministic=False,
        )
        for game in ("Qbert", "ChopperCommand", "Kangaroo")
    },
}
"""The families' other recipes, by ``(family, variant)``. ``ppo-large-batch``
(Humanoid): PPO with 64 sub-envs and 2 epochs per 4,096-sample rollout, about 5
times fewer gradient passes per sample than the default recipe, for 10M steps: SAC
walks within 1M steps but at about 65 steps/s here its run outlasts a session,
and the default PPO recipe's 1M-step expert stands (129 steps, 0.5 m). ``episodic-life``: the RAM
recipe with a lost life ending the training episode (:attr:`Recipe.episodic_life`),
for Kangaroo, whose default RAM run stays on the ground floor (400-670 from 280k to
2.5M steps). ``pixels``: PPO with a CNN on the expert's pixel view (4 stacked grey
84x84 frames), for experts that RAM's MLP does not reach; their demonstrations are
recorded in the same view. ``climb`` (Kangaroo): the episodic-life RAM recipe with
:attr:`Recipe.climb_bonus`, for 3M steps. The pixel recipe trains at about 165
steps/s on one core here (Qbert: 100k steps, with its evaluations, in 10 minutes,
the other core busy), against thousands for RAM. Actor and critic share the
NatureCNN (SB3's default); the policy file keeps the actor's side."""


def recipe_for(family: str, variant: str = "default") -> Recipe:
    """The recipe of ``family`` (``"Hopper"``), or its ``variant``; one-line error for
    an unknown one."""
    if variant != "default":
        if (family, variant) not in VARIANTS:
            known = ", ".join(sorted(v for f, v in VARIANTS if f == family)) or "none"
            raise HoilError(f"no {variant!r} recipe for {family!r}; its variants: {known}")
        return VARIANTS[(family, variant)]
    try:
        return RECIPES[family]
    except KeyError:
        raise HoilError(
            f"no zoo recipe for {family!r}; known: {', '.join(sorted(RECIPES))}"
        ) from None
