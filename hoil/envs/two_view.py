"""The learner's env: observations in O_L, the expert view of each step held by the oracle.

:class:`TwoViewVecEnv` owns an SB3 VecEnv of paired-view envs (``DummyVecEnv``
or ``SubprocVecEnv``, whose sub-envs return ``{"expert", "learner"}`` dicts) and
splits every batch *in the main process*:

- the learner half is what ``reset``/``step`` return;
- the expert half goes into the :class:`~hoil.oracle.QueryOracle`, which gives
  each observation an opaque key; ``env.obs_keys`` holds the keys of the
  observations just returned, shape ``(n_envs,)``, and a finished episode's
  ``info["terminal_observation"]`` (learner view) comes with
  ``info["terminal_observation_key"]``;
- infos are reduced to an allow-list (episode statistics, truncation flags),
  because env-specific infos (reward terms, positions) can carry expert-view
  features.

Why split at the VecEnv level and not in a gymnasium wrapper: under ``SubprocVecEnv`` a
gymnasium wrapper runs in a worker process and could only reach the oracle,
which must be one object with one budget, through the same pipe that carries the
observations anyway. Splitting after the pipe keeps one oracle for all
sub-envs and one place where expert views are removed.

Example::

    >>> from hoil.oracle import Budget, QueryOracle
    >>> env = make_two_view_vec_env("Hopper", n_envs=2, oracle=QueryOracle(Budget(0.5)))
    >>> obs = env.reset()
    >>> obs.shape, env.obs_keys.tolist()
    ((2, 5), [0, 1])
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from hoil.envs.views import DEFAULT_INFO_KEYS, EXPERT, LEARNER, make_paired_env
from hoil.errors import HoilError
from hoil.oracle import OracleAccess, QueryOracle
from hoil.splits import Split, load_split

#: Sub-env attributes the learner may read with ``get_attr``: none holds an observation.
READABLE_ATTRIBUTES = frozenset({"render_mode", "spec", "metadata", "action_space"})


class TwoViewVecEnv(VecEnv):
    """A VecEnv in the learner view whose expert views only the oracle holds.

    It is a plain ``VecEnv``, not a ``VecEnvWrapper``, on purpose: a wrapper
    forwards attribute lookups (``env.buf_obs``, ``env.venv``, ``env.unwrapped``)
    to the paired VecEnv inside, whose buffers hold expert views. Here the paired
    VecEnv is private, ``get_attr`` reads only :data:`READABLE_ATTRIBUTES`, and
    ``env_method``, ``set_attr`` and rendering (pixels *are* the Atari expert
    view) are refused. SB3 wrappers (``VecNormalize``, ``VecMonitor``) stack on
    top as usual.

    Args:
        venv: a VecEnv whose observation space is ``Dict(expert=..., learner=...)``.
        oracle: receives every expert view and counts every env step.
        info_keys: info keys passed through to the learner (see module docstring).
        probe: makes one sub-env like those of ``venv``, in this process, so that
            :meth:`env_is_wrapped` can answer for a ``SubprocVecEnv`` (whose
            sub-envs it cannot inspect) without sending caller code to them.
    """

    def __init__(
        self,
        venv: VecEnv,
        oracle: QueryOracle,
        info_keys: Iterable[str] = DEFAULT_INFO_KEYS,
        probe: Callable[[], gym.Env] | None = None,
    ) -> None:
        space = venv.observation_space
        if not isinstance(space, spaces.Dict) or set(space.spaces) != {EXPERT, LEARNER}:
            raise HoilError(
                "TwoViewVecEnv needs sub-envs with {'expert', 'learner'} "
                f"dict observations, got {space}"
            )
        self._paired = venv
        self._oracle = oracle
        self._info_keys = frozenset(info_keys)
        self.expert_observation_space = space[EXPERT]
        super().__init__(venv.num_envs, space[LEARNER], venv.action_space)
        self.obs_keys = np.full(self.num_envs, -1, dtype=np.int64)
        self._probe = probe
        self._wrapper_chains: list[tuple[type, ...]] | None = None

    @property
    def oracle(self) -> OracleAccess:
        """The learner's access to the oracle: reveal under the budget, read the counts."""
        return self._oracle.access

    # ------------------------------------------------------------ stepping

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds for the sub-envs' next reset (``seed + i`` for sub-env ``i``)."""
        if seed is not None:
            try:
                seed = operator.index(seed)  # a plain int: no caller object reaches a sub-env
            except TypeError:
                raise HoilError(f"seed must be an integer or None, got {seed!r}") from None
        return self._paired.seed(seed)

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Reset options for the sub-envs: plain data only (see :func:`_plain_data`)."""
        self._paired.set_options(_plain_data(options, "reset options"))

    def reset(self) -> np.ndarray:
        obs = self._paired.reset()
        self.reset_infos = [self._clean(info) for info in self._paired.reset_infos]
        self.obs_keys = self._oracle._deposit(obs[EXPERT])
        return obs[LEARNER]

    def step_async(self, actions: np.ndarray) -> None:
        # A plain numeric array: an object array or an ndarray subclass would be
        # pickled into the sub-env processes with caller code attached.
        actions = np.asarray(actions)
        if actions.dtype.kind not in "biuf":
            try:
                actions = actions.astype(self.action_space.dtype)
            except (TypeError, ValueError):
                raise HoilError(f"actions must be numeric, got dtype {actions.dtype}") from None
        self._paired.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self._paired.step_wait()
        clean = []
        for info in infos:
            terminal = info.get("terminal_observation")
            info = self._clean(info)
            if terminal is not None:
                # The finished episode's last observation: deposited before the
                # reset observation that replaced it, so its key is the smaller.
                info["terminal_observation"] = terminal[LEARNER]
                info["terminal_observation_key"] = int(
                    self._oracle._deposit(terminal[EXPERT][None])[0]
                )
            clean.append(info)
        self.obs_keys = self._oracle._deposit(obs[EXPERT])
        self._oracle._record_steps(self.num_envs)
        self.reset_infos = [self._clean(info) for info in self._paired.reset_infos]
        return obs[LEARNER], rewards, dones, clean

    def _clean(self, info: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in info.items() if k in self._info_keys}

    def close(self) -> None:
        self._paired.close()

    # ------------------------------------------- what the learner may not reach

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name not in READABLE_ATTRIBUTES:
            raise HoilError(
                f"the learner's env does not expose sub-env attribute {attr_name!r} "
                f"(readable: {sorted(READABLE_ATTRIBUTES)}): sub-envs hold expert views"
            )
        return self._paired.get_attr(attr_name, indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise HoilError("the learner's env does not let sub-env attributes be set")

    def env_method(
        self, method_name: str, *args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        raise HoilError(
            f"the learner's env does not call sub-env methods ({method_name!r}): "
            "they can step the env behind the oracle's back or return expert views"
        )

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """Whether sub-envs are wrapped in ``wrapper_class``, answered in this process.

        The sub-envs are never shown ``wrapper_class``: an ``isinstance`` there
        would run the caller's ``__instancecheck__`` next to the live simulator.
        Each sub-env's wrapper classes are listed once (from the sub-envs of a
        ``DummyVecEnv``, or from a probe env built here) and the answer is
        whether ``wrapper_class`` is one of them or a base class of one, by
        identity along their MROs: no caller code runs.
        """
        if not isinstance(wrapper_class, type):
            raise HoilError(f"env_is_wrapped needs a class, got {wrapper_class!r}")
        chains = self._chains()
        return [
            any(base is wrapper_class for cls in chains[i] for base in cls.__mro__)
            for i in self._get_indices(indices)
        ]

    def _chains(self) -> list[tuple[type, ...]]:
        """The classes of each sub-env's layers, outermost first (computed once)."""
        if self._wrapper_chains is None:
            if isinstance(self._paired, DummyVecEnv):
                self._wrapper_chains = [_layer_classes(env) for env in self._paired.envs]
            elif self._probe is not None:
                probe = self._probe()
                try:
                    self._wrapper_chains = [_layer_classes(probe)] * self.num_envs
                finally:
                    probe.close()
            else:
                raise HoilError(
                    "env_is_wrapped: this learner's env was built without a probe env "
                    "(use make_two_view_vec_env)"
                )
        return self._wrapper_chains

    def get_images(self) -> list[np.ndarray | None]:
        raise HoilError("the learner's env does not render: frames are the expert's view")


def _layer_classes(env: gym.Env) -> tuple[type, ...]:
    """``type`` of every layer of a wrapped env, outermost first."""
    layers = [type(env)]
    while isinstance(env, gym.Wrapper):
        env = env.env
        layers.append(type(env))
    return tuple(layers)


_PLAIN_SCALARS = (str, int, float, bool, type(None))


def _plain_data(value: Any, what: str) -> Any:
    """``value`` if it is plain data (dicts with str keys, lists, str, numbers, None).

    Anything else is refused: whatever crosses into a ``SubprocVecEnv`` worker is
    unpickled there, and a caller's object could run code beside the simulator.
    """
    kind = type(value)
    if kind in _PLAIN_SCALARS:
        return value
    if kind is list or kind is tuple:
        return [_plain_data(item, what) for item in value]
    if kind is dict and all(type(key) is str for key in value):
        return {key: _plain_data(item, what) for key, item in value.items()}
    raise HoilError(f"{what} must be plain data (dict, list, str, number, None), got {kind}")


def paired_env_factory(
    split: str | Split, seed: int | None, rank: int, **kwargs: Any
) -> Callable[[], gym.Env]:
    """A picklable thunk for one paired-view sub-env (Monitor inside: true returns)."""
    split = load_split(split)

    def make() -> gym.Env:
        env = Monitor(make_paired_env(split, **kwargs))
        if seed is not None:  # the env itself is seeded by VecEnv.seed at the first reset
            env.action_space.seed(seed + rank)
        return env

    return make


def make_two_view_vec_env(
    split: str | Split,
    n_envs: int,
    oracle: QueryOracle,
    seed: int | None = 0,
    subprocess: bool = False,
    **kwargs: Any,
) -> TwoViewVecEnv:
    """``n_envs`` copies of ``split``'s env, learner view out, expert view to ``oracle``.

    Args:
        split: split, name or file.
        n_envs: number of parallel sub-envs.
        oracle: the run's query oracle.
        seed: sub-env ``i`` is seeded ``seed + i`` (``None``: unseeded).
        subprocess: ``SubprocVecEnv`` instead of ``DummyVecEnv``.
        kwargs: passed to ``gymnasium.make``.
    """
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise HoilError(f"n_envs must be a positive integer, got {n_envs!r}")
    split = load_split(split)
    thunks = [paired_env_factory(split, seed, rank, **kwargs) for rank in range(n_envs)]
    venv: VecEnv = SubprocVecEnv(thunks) if subprocess else DummyVecEnv(thunks)
    if seed is not None:
        venv.seed(seed)
    return TwoViewVecEnv(venv, oracle, probe=paired_env_factory(split, None, 0, **kwargs))
