"""Gymnasium wrappers that see one environment state through two views.

- :func:`make_paired_env` builds the *paired-view* env: its observation is the
  dict ``{"expert": o_E, "learner": o_L}`` of the very same step. It records
  evolving data (both views) and feeds :class:`~hoil.envs.TwoViewVecEnv`,
  which hides the expert half behind the oracle.
- :func:`make_view_env` builds a *single-view* env (``view="expert"`` for experts
  and demonstrations, ``view="learner"`` for evaluating a learner). It reports
  only the info keys of :data:`DEFAULT_INFO_KEYS`: the underlying env's own infos
  (MuJoCo's reward terms and positions, ALE's lives and frame counters) can carry
  features of the other view, or of neither.

Example::

    >>> env = make_paired_env("Hopper-v5")
    >>> obs, info = env.reset(seed=0)
    >>> obs["expert"].shape, obs["learner"].shape
    ((6,), (5,))
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, Literal, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hoil.errors import EnvVersionError, HoilError, SplitError
from hoil.splits import AtariSplit, IndexSplit, Split, load_split

View = Literal["expert", "learner", "paired"]
EXPERT, LEARNER, STATE = "expert", "learner", "state"

#: Info keys that reach the user of one view: the single-view envs and the
#: learner's :class:`~hoil.envs.TwoViewVecEnv` (one allow-list for both). None is
#: a key of the underlying env, so a view env's own infos are empty: these are
#: the bookkeeping keys that wrappers *around* it add (``"episode"``: SB3's
#: ``Monitor``, Gymnasium's ``RecordEpisodeStatistics``; ``"TimeLimit.truncated"``
#: and ``"terminal_observation"``: SB3's VecEnvs; TwoViewVecEnv rewrites the
#: latter to the learner view). Everything else is dropped, ALE's ``"lives"``
#: included (a game's lives counter is in its RAM, O_L, for a learner that wants it).
DEFAULT_INFO_KEYS = frozenset({"episode", "TimeLimit.truncated", "terminal_observation"})


def check_gymnasium_version() -> None:
    """hoil's splits address Gymnasium 1.x observation layouts."""
    major = int(gym.__version__.split(".")[0])
    if major != 1:
        raise EnvVersionError(f"hoil needs gymnasium 1.x, found {gym.__version__}")


class IndexPairedViews(gym.ObservationWrapper):
    """Split a flat observation ``(observation_size,)`` into O_E and O_L by index.

    ``include_state=True`` adds the full observation under ``"state"``: for the
    zoo's experts, which act on it while the data records their views. The
    learner's env (:class:`~hoil.envs.TwoViewVecEnv`) never asks for it.
    """

    def __init__(self, env: gym.Env, split: IndexSplit, include_state: bool = False) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Box) or space.shape != (split.observation_size,):
            raise SplitError(
                f"{split.origin}: {split.name}: split expects observation_size "
                f"{split.observation_size}, but {split.env_id} observes "
                f"{getattr(space, 'shape', space)}"
            )
        self._expert = np.asarray(split.expert_indices, dtype=np.intp)
        self._learner = np.asarray(split.learner_indices, dtype=np.intp)
        self._include_state = include_state
        views = {
            EXPERT: spaces.Box(
                space.low[self._expert], space.high[self._expert], dtype=space.dtype
            ),
            LEARNER: spaces.Box(
                space.low[self._learner], space.high[self._learner], dtype=space.dtype
            ),
        }
        self.observation_space = spaces.Dict({**views, STATE: space} if include_state else views)

    def observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        views = {EXPERT: observation[self._expert], LEARNER: observation[self._learner]}
        if self._include_state:
            views[STATE] = observation
        return views


class AtariPairedViews(gym.ObservationWrapper):
    """Stacked frames (O_E) and the RAM of the same step (O_L) from one ALE instance.

    The inner env is ``FrameStackObservation(AtariPreprocessing(...))``; the RAM
    is read from its ALE right after the step whose frames it returns, shape
    ``(128,)`` uint8.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._ale = env.unwrapped.ale  # type: ignore[attr-defined]
        self.observation_space = spaces.Dict(
            {
                EXPERT: env.observation_space,
                LEARNER: spaces.Box(0, 255, (AtariSplit.ram_size,), dtype=np.uint8),
            }
        )

    def observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        return {EXPERT: np.asarray(observation), LEARNER: self._ale.getRAM().copy()}


class SingleView(gym.ObservationWrapper):
    """Keep one view of a paired env (``"expert"`` or ``"learner"``), in the
    observations and in the infos.

    Infos keep only ``info_keys`` (in ``reset`` and ``step``), for either view: the
    expert view's id makes demonstrations, which must hold O_E only, in libraries
    that store infos with the trajectories.
    """

    def __init__(
        self, env: gym.Env, view: str, info_keys: Iterable[str] = DEFAULT_INFO_KEYS
    ) -> None:
        super().__init__(env)
        if view not in (EXPERT, LEARNER):
            raise HoilError(f"view must be 'expert' or 'learner', got {view!r}")
        self.view = view
        self.info_keys = frozenset(info_keys)
        self.observation_space = env.observation_space[view]  # type: ignore[index]

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return observation[self.view]

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = super().reset(**kwargs)
        return obs, self._clean(info)

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = super().step(action)
        return obs, reward, terminated, truncated, self._clean(info)

    def _clean(self, info: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in info.items() if k in self.info_keys}


def _make_atari_base(split: AtariSplit, **kwargs: Any) -> gym.Env:
    try:
        import ale_py
    except ImportError:
        raise HoilError(f"{split.name} needs ale-py: pip install 'hoil[atari]'") from None
    gym.register_envs(ale_py)
    env = gym.make(split.env_id, **split.ale_kwargs, **kwargs)
    env = gym.wrappers.AtariPreprocessing(
        env,
        noop_max=split.noop_max,
        frame_skip=split.frame_skip,
        screen_size=split.screen_size,
        terminal_on_life_loss=False,
        grayscale_obs=True,
        scale_obs=False,
    )
    return gym.wrappers.FrameStackObservation(env, split.frame_stack)


def make_paired_env(
    split: str | Split,
    env_id: str | None = None,
    include_state: bool = False,
    **kwargs: Any,
) -> gym.Env:
    """The env of ``split`` with observations ``{"expert": o_E, "learner": o_L}``.

    Args:
        split: a split, a split name (``"Hopper"``, ``"Hopper-v4"``) or a split file.
        env_id: optional; if given it must equal the split's env id (a split
            addresses one env version's observation layout).
        include_state: add the full observation as ``"state"`` (index splits
            only; for the data module's experts, never for a learner).
        kwargs: passed to ``gymnasium.make`` (e.g. ``render_mode``).
    """
    check_gymnasium_version()
    split = load_split(split)
    if env_id is not None and env_id != split.env_id:
        raise EnvVersionError(
            f"split {split.name} addresses {split.env_id}, not {env_id}; "
            "use the split of that env version"
        )
    try:
        if isinstance(split, AtariSplit):
            if include_state:
                raise HoilError(f"{split.name}: an Atari env has no 'state' view")
            return AtariPairedViews(_make_atari_base(split, **kwargs))
        return IndexPairedViews(gym.make(split.env_id, **kwargs), split, include_state)
    except (gym.error.Error, ImportError) as err:  # unknown id, version or module
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise EnvVersionError(
            f"{split.origin}: {split.name}: cannot make {split.env_id}: {message}"
        ) from None


def make_view_env(split: str | Split, view: View = "learner", **kwargs: Any) -> gym.Env:
    """One view of ``split``'s env: ``"expert"``, ``"learner"`` or ``"paired"`` (both).

    A single view reports only :data:`DEFAULT_INFO_KEYS` (see :class:`SingleView`);
    the paired env, which holds both views anyway, keeps the env's infos.
    """
    env = make_paired_env(split, **kwargs)
    return env if view == "paired" else SingleView(env, view)
