"""Make, find and load HOIL's datasets: expert demonstrations and pi_1's evolving data.

Example (made on first use from the shipped zoo)::

    demos = load_demonstrations("Hopper")     # demos.observations: (n, 6), O_E only
    evolving = load_evolving("Hopper")        # both views of pi_1's steps

A dataset is identified by its :class:`DatasetSpec`, and named by its Minari id,
``hoil/<split>/<kind>-<policy>-seed<seed>-n<episodes>-v0`` (e.g.
``hoil/Hopper-v5/demos-expert-seed0-n20-v0``); its folder is that id under
:func:`~hoil.paths.datasets_dir`, a Minari root. A missing one
is generated on first use (deterministic in the seed); a found one is checked
against the spec (split definition, env, policy file) and its checksums before it
is read, and any mismatch is a one-line error rather than a silent wrong run.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from gymnasium import spaces

from hoil.data.collect import collect, stack_frames
from hoil.data.containers import Demonstrations, EvolvingData
from hoil.data.store import (
    MANIFEST,
    dataset_folder,
    read_episodes,
    read_manifest,
    verify_files,
    write_dataset,
)
from hoil.envs.views import EXPERT, LEARNER, make_paired_env
from hoil.errors import HoilError
from hoil.paths import datasets_dir
from hoil.splits import AtariSplit, Split, load_split
from hoil.versions import versions
from hoil.zoo.acting import Actor, no_op_actor, random_actor
from hoil.zoo.policy import ZooPolicy
from hoil.zoo.shipped import ROLES, reference_returns

Kind = Literal["demos", "evolving"]
NO_OP = "no-op"
"""The policy spec of the no-op policy: Atari's action 0, MuJoCo's zero action."""
REFERENCE_POLICIES = ("mixture:0", NO_OP)
"""The reference data's two policies, which imitate nobody: uniformly random actions
(``mixture:0``, the expert's action with probability 0) and the no-op action."""
REFERENCE_EPISODE_STEPS = 1_000
"""The reference episodes' cut: a no-op policy may idle for an Atari game's 4,500."""
DEFAULT_POLICY: dict[str, str] = {"demos": "expert", "evolving": "pi1"}
NAMESPACE = "hoil"
"""The Minari namespace of hoil's datasets; below it, one namespace per split."""
ATARI_MAX_EPISODE_STEPS = 4_500
"""Atari episodes are cut at 4,500 agent steps (5 minutes of play): a weak policy
can otherwise idle for the ALE's 27,000, and 20 such episodes of frames would be
gigabytes. MuJoCo episodes keep their env's own limit (1,000 steps; Reacher 50)."""


@dataclass(frozen=True)
class DatasetSpec:
    """What a dataset is; two specs that are equal name the same bytes."""

    split: str
    kind: Kind
    n_episodes: int = 20
    seed: int = 0
    policy: str = ""
    """``"expert"``, ``"paper"`` or ``"pi1"`` (a shipped zoo policy), ``"mixture:D"``
    (with probability D the expert's action, else a uniformly random one: the
    paper's Eq. 2; ``mixture:D:paper`` or ``mixture:D:FILE.npz`` mixes that expert),
    ``"no-op"`` (:data:`NO_OP`) or the path of a zoo policy file. Empty: the kind's
    default."""
    max_episode_steps: int | None = None
    """Truncate episodes here; ``None``: Atari 4,500, MuJoCo the env's limit."""
    sampled: bool = False
    """Sample the zoo policy's actions (its Gaussian or softmax, from the episode's
    generator) instead of its deterministic mean or argmax: stochastic data, whose
    episodes differ from one another beyond their start states."""

    def __post_init__(self) -> None:
        if not isinstance(self.sampled, bool):
            raise HoilError(f"sampled must be true or false, got {self.sampled!r}")
        if self.kind not in DEFAULT_POLICY:
            raise HoilError(f"dataset kind must be 'demos' or 'evolving', got {self.kind!r}")
        if self.n_episodes < 1:
            raise HoilError(f"a dataset needs at least 1 episode, got {self.n_episodes}")
        if self.seed < 0:
            raise HoilError(f"seed must be >= 0, got {self.seed}")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise HoilError(f"max_episode_steps must be >= 1, got {self.max_episode_steps}")
        if not self.policy:
            object.__setattr__(self, "policy", DEFAULT_POLICY[self.kind])

    def resolved_split(self) -> Split:
        return load_split(self.split)

    def episode_limit(self) -> int | None:
        if self.max_episode_steps is not None:
            return self.max_episode_steps
        return ATARI_MAX_EPISODE_STEPS if isinstance(self.resolved_split(), AtariSplit) else None

    def minari_id(self) -> str:
        """``hoil/<split>/<kind>-<policy>[-sampled]-seed<seed>-n<episodes>[-max<steps>]-v0``:
        Minari's ``namespace/name-vN``, one namespace per split, so the same data set
        of two envs gets two ids. Minari's ids allow no dots: the split's turn into
        dashes (``Hopper.full-v5`` -> ``Hopper-full-v5``, still unique, as a split
        name has no other dash), the name's into underscores (``mixture0_5``)."""
        tag = Path(self.policy).stem if self.policy.endswith(".npz") else self.policy
        tag = tag.replace(":", "")
        limit = f"-max{self.max_episode_steps}" if self.max_episode_steps else ""
        sampled = "-sampled" if self.sampled else ""
        name = f"{self.kind}-{tag}{sampled}-seed{self.seed}-n{self.n_episodes}{limit}"
        split = self.resolved_split().name.replace(".", "-")
        return f"{NAMESPACE}/{_id_safe(split)}/{_id_safe(name)}-v0"

    def folder(self, cache: Path | None = None) -> Path:
        """``<cache>/minari/<minari id>``: where Minari itself would keep the id."""
        return dataset_folder(datasets_dir(cache), self.minari_id())

    def references(self) -> tuple[float, float] | None:
        """``(random, expert)`` returns of the zoo card, Minari's reference scores: the
        expert this data's policy is or mixes (``paper`` for ``paper``, ``paper-pi1``
        and ``mixture:D:paper``; else the strong one). ``None`` without a card."""
        policy = self.policy
        if policy.startswith("mixture:"):
            policy = policy.split(":")[2] if policy.count(":") == 2 else "expert"
        expert = "paper" if policy in ("paper", "paper-pi1") else "expert"
        refs = reference_returns(self.resolved_split().name, expert)
        return (refs["random"], refs["expert"]) if refs else None


def _id_safe(text: str) -> str:
    """``text`` in the characters Minari's id parser accepts (letters, digits, ``_-``)."""
    return re.sub(r"[^-\w]", "_", text)


# ------------------------------------------------------------------ policies


def _zoo_policy(split: Split, role: str) -> tuple[ZooPolicy, Path]:
    from hoil.splits.registry import base_split_name
    from hoil.zoo.shipped import policy_path

    path = policy_path(base_split_name(split.name), role)  # Hopper.full-v5: Hopper-v5's
    return ZooPolicy.load(path), path


def _file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def evolving_policy(pi1: str, expert: str) -> str:
    """pi_1's dataset policy for a run whose demonstrations come from ``expert``: a
    ``mixture:D`` mixes that expert (``mixture:D:paper``), not always the strong one."""
    if pi1.startswith("mixture:") and pi1.count(":") == 1 and expert != "expert":
        return f"{pi1}:{expert}"
    return pi1


def load_zoo_policy(split: Split, policy: str) -> tuple[ZooPolicy, Path]:
    """``(policy, its file)`` of a shipped role (:data:`~hoil.zoo.shipped.ROLES`) or a
    ``.npz``."""
    if policy.endswith(".npz"):
        path = Path(policy)
        loaded = ZooPolicy.load(path)
    elif policy in ROLES:
        loaded, path = _zoo_policy(split, policy)
    else:
        raise HoilError(
            f"policy must be {', '.join(ROLES)}, mixture:D, {NO_OP} or a .npz file, got {policy!r}"
        )
    if loaded.header.env_id != split.env_id:
        raise HoilError(f"{path}: a policy for {loaded.header.env_id}, not {split.env_id}")
    return loaded, path


def resolve_policy(
    split: Split, policy: str, sampled: bool = False
) -> tuple[Actor, str, dict[str, Any]]:
    """``(actor, acts_on, identity)`` of a dataset's policy spec; ``sampled``: the zoo
    policy samples its actions (see :attr:`DatasetSpec.sampled`)."""
    if policy.startswith("mixture:"):
        _, _, rest = policy.partition(":")
        share, _, strong = rest.partition(":")  # mixture:D or mixture:D:EXPERT
        try:
            delta = float(share)
        except ValueError:
            delta = float("nan")
        if not 0.0 <= delta <= 1.0:
            raise HoilError(f"mixture:D needs 0 <= D <= 1, got {policy!r}")
        if strong == "pi1":
            raise HoilError(f"mixture:D:EXPERT mixes an expert, not pi1: {policy!r}")
        expert, path = load_zoo_policy(split, strong or "expert")
        weak = random_actor(split, expert.acts_on)

        greedy = None if not sampled else False

        def mixed(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
            strong, random = expert.act(obs, rng, deterministic=greedy), weak(obs, rng)
            pick = rng.random(len(obs)) < delta
            return np.where(pick.reshape(-1, *[1] * (strong.ndim - 1)), strong, random)

        identity = {
            "description": f"mixture: {strong or 'expert'} with probability {delta}, "
            "else uniform random",
            "sha256": _file_digest(path),
        }
        if sampled:
            identity["sampled"] = True
        return mixed, expert.acts_on, identity
    if policy == NO_OP:
        return no_op_actor(split), LEARNER, {"description": "no-op: action 0 or the zero action"}
    loaded, path = load_zoo_policy(split, policy)
    identity: dict[str, Any] = {
        "description": f"zoo policy {policy} ({loaded.header.acts_on}, step {loaded.header.step})",
        "sha256": _file_digest(path),
    }
    if not sampled:
        return loaded.act, loaded.acts_on, identity
    identity["sampled"] = True

    def sample(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return loaded.act(obs, rng, deterministic=False)

    return sample, loaded.acts_on, identity


# ------------------------------------------------------------------ making


def _stored_spaces(split: Split, kind: Kind) -> tuple[spaces.Space, spaces.Space]:
    env = make_paired_env(split)
    views = env.observation_space
    action_space = env.action_space
    env.close()
    expert = views[EXPERT]  # type: ignore[index]
    if isinstance(split, AtariSplit):  # one frame per step, see hoil.data.collect
        expert = spaces.Box(0, 255, expert.shape[1:], dtype=np.uint8)
    if kind == "demos":
        return expert, action_space
    return spaces.Dict({EXPERT: expert, LEARNER: views[LEARNER]}), action_space  # type: ignore[index]


def _identity(spec: DatasetSpec, policy_identity: dict[str, Any]) -> dict[str, Any]:
    split = spec.resolved_split()
    return {
        "split": split.name,
        "split_definition": split.to_dict(),
        "env_id": split.env_id,
        "kind": spec.kind,
        "n_episodes": spec.n_episodes,
        "seed": spec.seed,
        "max_episode_steps": spec.episode_limit(),
        "policy": {"spec": spec.policy, **policy_identity},
    }


def _registered_id(split: Split, view: str) -> str | None:
    """The hoil view id of a built-in split (``None`` for a user's split file)."""
    import gymnasium as gym

    from hoil.envs.registration import view_env_id

    env_id = view_env_id(split.name, view)  # type: ignore[arg-type]
    return env_id if env_id in gym.registry else None


def make_dataset(spec: DatasetSpec, cache: Path | None = None) -> Path:
    """Generate the dataset of ``spec`` (replacing any at its folder); returns the folder."""
    split = spec.resolved_split()
    actor, acts_on, policy_identity = resolve_policy(split, spec.policy, spec.sampled)
    record = (EXPERT,) if spec.kind == "demos" else (EXPERT, LEARNER)
    # Demonstrations and evolving data of one seed start from different states.
    seed = spec.seed * 1_000 + (0 if spec.kind == "demos" else 500)
    episodes = collect(split, actor, acts_on, record, spec.n_episodes, seed, spec.episode_limit())
    observation_space, action_space = _stored_spaces(split, spec.kind)
    returns = [float(np.sum(e.rewards)) for e in episodes]
    manifest = {
        **_identity(spec, policy_identity),
        "frame_stack": split.frame_stack if isinstance(split, AtariSplit) else None,
        "steps": int(sum(e.steps for e in episodes)),
        "returns": returns,
        "versions": versions(),
    }
    what = (
        "expert demonstrations (expert view O_E only)"
        if spec.kind == "demos"
        else ("evolving data of pi_1 (expert view O_E and learner view O_L of the same steps)")
    )
    return write_dataset(
        datasets_dir(cache),
        spec.minari_id(),
        episodes,
        observation_space,
        action_space,
        manifest,
        single_view=EXPERT if spec.kind == "demos" else None,
        description=f"hoil {split.name}: {what}; true rewards are for evaluation only",
        env_id=_registered_id(split, "expert" if spec.kind == "demos" else "paired"),
        references=spec.references(),
    )


# ------------------------------------------------------------------ loading


def _check_matches(folder: Path, manifest: dict[str, Any], expected: dict[str, Any]) -> None:
    for key, value in expected.items():
        found = manifest.get(key)
        if key == "policy":  # the description may be reworded; the bytes may not change
            value = {k: value.get(k) for k in ("spec", "sha256")}
            if isinstance(found, dict):
                found = {k: found.get(k) for k in ("spec", "sha256")}
        if json.dumps(found, sort_keys=True) != json.dumps(value, sort_keys=True):
            raise HoilError(
                f"{folder}: dataset does not match the request: {key} is "
                f"{json.dumps(found)[:80]}, expected {json.dumps(value)[:80]}; "
                "delete the folder (or pass --force) to regenerate it"
            )


def open_dataset(
    spec: DatasetSpec, cache: Path | None = None, generate: bool = True
) -> tuple[Path, dict[str, Any], list[Any]]:
    """Find (or make) and verify ``spec``'s dataset: ``(folder, manifest, episodes)``."""
    split = spec.resolved_split()
    folder = spec.folder(cache)
    if not folder.exists():
        if not generate:
            raise HoilError(f"{folder}: no such dataset; run: hoil data make {split.name}")
        make_dataset(spec, cache)
    manifest = read_manifest(folder)
    _, _, policy_identity = resolve_policy(split, spec.policy, spec.sampled)
    # The id too: Minari reads it from the folder's place, so a moved one would mislead.
    expected = {**_identity(spec, policy_identity), "minari_id": spec.minari_id()}
    _check_matches(folder, manifest, expected)
    verify_files(folder, manifest)
    episodes = read_episodes(folder)
    _check_summary(folder, manifest, episodes, spec)
    return folder, manifest, episodes


def dataset_source(manifest: dict[str, Any]) -> str:
    """``"<minari id>@<digest>"``: the dataset's id and the SHA-256 of its manifest's
    file checksums (a verified dataset's bytes). Two folders with one source hold the
    same data; a dataset regenerated on another machine (whose floating point can
    take an episode elsewhere) or with ``--force`` after a change gets another."""
    files = json.dumps(manifest["files"], sort_keys=True).encode()
    return f"{manifest['minari_id']}@{hashlib.sha256(files).hexdigest()}"


def _check_summary(
    folder: Path, manifest: dict[str, Any], episodes: list[Any], spec: DatasetSpec
) -> None:
    """The manifest's summary (returns, steps, policy description) against the data it
    vouches for: ``hoil data make`` prints it, so an edited one must not pass."""

    def corrupt(what: str) -> HoilError:
        return HoilError(
            f"{folder / MANIFEST}: corrupt manifest: {what}; "
            "delete the folder (or pass --force) to regenerate it"
        )

    if len(episodes) != spec.n_episodes:
        raise corrupt(f"the data holds {len(episodes)} episodes, not {spec.n_episodes}")
    returns = manifest.get("returns")
    if not (
        isinstance(returns, list)
        and all(isinstance(r, int | float) and not isinstance(r, bool) for r in returns)
    ):
        raise corrupt(f"returns must be a list of numbers, got {json.dumps(returns)[:60]}")
    actual = [float(np.sum(e.rewards)) for e in episodes]
    if len(returns) != len(actual) or not np.allclose(returns, actual, rtol=1e-6, atol=1e-6):
        raise corrupt(f"returns {json.dumps(returns)[:60]} are not the data's episode returns")
    steps = manifest.get("steps")
    if steps != sum(len(e.actions) for e in episodes) or isinstance(steps, bool):
        raise corrupt(f"steps {json.dumps(steps)[:30]} is not the data's number of steps")
    if not isinstance(manifest["policy"].get("description"), str):
        raise corrupt("the policy has no description")


def _flatten(episodes: list[Any], view: str | None) -> tuple[np.ndarray, np.ndarray]:
    """Observations an action was taken on (drop each episode's final one) and offsets."""
    obs = [(e.observations[view] if view else e.observations)[:-1] for e in episodes]
    starts = np.concatenate([[0], np.cumsum([len(o) for o in obs])]).astype(np.int64)
    return np.concatenate(obs), starts


def _expert_view(split: Split, frames: np.ndarray, starts: np.ndarray) -> np.ndarray:
    if isinstance(split, AtariSplit):
        return stack_frames(frames, starts, split.frame_stack)
    return frames


def load_demonstrations(
    split: str | Split,
    n_episodes: int = 20,
    seed: int = 0,
    policy: str = "expert",
    cache: Path | None = None,
    generate: bool = True,
    max_episode_steps: int | None = None,
    sampled: bool = False,
) -> Demonstrations:
    """The expert demonstrations under O_E (made on first use)."""
    split = load_split(split)
    spec = DatasetSpec(split.name, "demos", n_episodes, seed, policy, max_episode_steps, sampled)
    _, manifest, episodes = open_dataset(spec, cache, generate)
    frames, starts = _flatten(episodes, None)
    return Demonstrations(
        split=split.name,
        observations=_expert_view(split, frames, starts),
        actions=np.concatenate([e.actions for e in episodes]),
        episode_starts=starts,
        returns=np.array([float(np.sum(e.rewards)) for e in episodes]),
        terminated=np.array([bool(e.terminations[-1]) for e in episodes]),
        sources=(dataset_source(manifest),),
    )


def load_evolving(
    split: str | Split,
    n_episodes: int = 20,
    seed: int = 0,
    policy: str = "pi1",
    cache: Path | None = None,
    generate: bool = True,
    max_episode_steps: int | None = None,
    sampled: bool = False,
) -> EvolvingData:
    """pi_1's evolving data under both views (made on first use)."""
    split = load_split(split)
    spec = DatasetSpec(split.name, "evolving", n_episodes, seed, policy, max_episode_steps, sampled)
    _, manifest, episodes = open_dataset(spec, cache, generate)
    frames, starts = _flatten(episodes, EXPERT)
    learner, _ = _flatten(episodes, LEARNER)
    return EvolvingData(
        split=split.name,
        expert_observations=_expert_view(split, frames, starts),
        learner_observations=learner,
        actions=np.concatenate([e.actions for e in episodes]),
        episode_starts=starts,
        returns=np.array([float(np.sum(e.rewards)) for e in episodes]),
        terminated=np.array([bool(e.terminations[-1]) for e in episodes]),
        sources=(dataset_source(manifest),),
    )


def load_reference(
    split: str | Split,
    n_episodes: int,
    seed: int = 0,
    cache: Path | None = None,
    generate: bool = True,
) -> EvolvingData:
    """Reference data under both views: ``n_episodes`` of each of
    :data:`REFERENCE_POLICIES` (uniformly random actions, then the no-op action), cut
    at :data:`REFERENCE_EPISODE_STEPS` steps, made on first use like pi_1's.

    Recorded in the coexistence period beside pi_1's evolving data, they are D_w1's
    negatives beside pi_1's (``data.reference``): trained on the expert against pi_1
    alone, D_w1 and g1 labelled 99% of a no-op policy's ChopperCommand samples H
    (expert-like) and 35-43% of a random policy's, more than pi_1's own 17-29%
    (``benchmarks/results/labeller-calibration-ChopperCommand-v5.md``)."""
    split = load_split(split)
    parts = [
        load_evolving(split, n_episodes, seed, policy, cache, generate, REFERENCE_EPISODE_STEPS)
        for policy in REFERENCE_POLICIES
    ]
    return EvolvingData.concatenate(parts)
