"""Privileged diagnostics of IWRE: the H/O/N accuracy and percentage curves (supplement sec. 5).

For a batch of m learner samples, each seen through both views (x~ its expert
view, x- its learner view), the expert-view models label it
``L1 = three_way(D_w1(x~), g1(x~))`` and the learner-view models
``L2 = three_way(D_w2(x-), g2(x-))``. Then, for k in {H, O, N}::

    Accuracy_k   = #{L1 == k and L2 == k} / #{L1 == k}        (Eqs. 3-5)
    Percentage_k = #{L1 == k} / m                              (Eqs. 6-8)

They need the expert view of the learner's own samples, which the learner may
only buy from the oracle. So they are computed here, in the evaluation
harness, from a separate paired-view env the harness owns: nothing here is
charged to the oracle, read by the learner, or fed back into learning.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from hoil.algorithms.rejection import H, N, O
from hoil.envs.views import EXPERT, LEARNER, STATE, make_paired_env

REGIONS = (("H", H), ("O", O), ("N", N))


def hon_metrics(expert_labels: np.ndarray, learner_labels: np.ndarray) -> dict[str, float]:
    """Eqs. 3-8 from the two labelings of the same m samples (values +1/0/-1).

    An accuracy whose region is empty is ``nan`` (0 of 0).
    """
    m = len(expert_labels)
    out: dict[str, float] = {}
    for name, value in REGIONS:
        in_region = expert_labels == value
        n = int(in_region.sum())
        hits = int((in_region & (learner_labels == value)).sum())
        out[f"hon/accuracy_{name}"] = hits / n if n else float("nan")
        out[f"hon/percentage_{name}"] = n / m if m else float("nan")
    return out


def rollout_both_views(
    split: Any, act: Any, episodes: int, seed: int, max_steps: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll the learner's policy (``act`` on raw O_L) in a paired env the harness owns.

    Returns ``(expert views (m, *O_E), learner observations (m, *O_L), actions (m, *A))``.
    """
    return paired_rollout(split, act, LEARNER, episodes, seed, max_steps)[:3]


def paired_rollout(
    split: Any, act: Any, acts_on: str, episodes: int, seed: int, max_steps: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``episodes`` episodes of ``act`` (on the raw ``acts_on`` view) in a paired env the
    harness owns; episode ``i`` resets with ``seed + i``, ``max_steps`` caps each.

    Returns ``(expert views (m, *O_E), learner observations (m, *O_L), actions (m, *A),
    returns (episodes,))``, the returns under the env's true reward.
    """
    env = make_paired_env(split, include_state=acts_on == STATE)
    rng = np.random.default_rng(seed)
    expert, learner, actions, returns = [], [], [], []
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=seed + i)
            done, steps, total = False, 0, 0.0
            while not done:
                action = act(obs[acts_on][None], rng)[0]
                expert.append(obs[EXPERT])
                learner.append(obs[LEARNER])
                actions.append(np.asarray(action))
                obs, reward, terminated, truncated, _ = env.step(action)
                steps, total = steps + 1, total + float(reward)
                done = terminated or truncated or (max_steps is not None and steps >= max_steps)
            returns.append(total)
    finally:
        env.close()
    return np.stack(expert), np.stack(learner), np.stack(actions), np.asarray(returns)


def iwre_hon(method: Any, normalize: Any, views: tuple[np.ndarray, ...]) -> dict[str, float]:
    """The H/O/N metrics of an IWRE method on samples from :func:`rollout_both_views`."""
    expert, learner, actions = views
    acts = torch.as_tensor(actions)
    l1 = method.expert_view_verdict(expert, acts)[0].numpy()
    obs = torch.as_tensor(normalize(learner), dtype=torch.float32)
    l2 = method.learner_view_labels(obs, acts).numpy()
    return hon_metrics(l1, l2)


def off_support_expert_rates(
    method: Any, split: Any, seed: int, max_steps: int | None = None
) -> dict[str, float]:
    """D_w1's calibration away from its data: the share of samples it calls expert
    (D_w1 > 0.5) in rollouts of policies that imitate nobody: the zero (no-op)
    action and uniformly random actions, two episodes each from ``seed``. A
    calibrated D_w1 calls few of them expert; every such sample that the
    oracle reveals would otherwise become a positive of D_w2."""
    from hoil.zoo.acting import no_op_actor, random_actor

    zero, uniform = no_op_actor(split), random_actor(split, LEARNER)

    out = {}
    for name, act in (("zero_action", zero), ("random_action", uniform)):
        expert, _, actions = rollout_both_views(split, act, 2, seed, max_steps)
        d1 = method.expert_view_verdict(expert, torch.as_tensor(actions))[1]
        out[f"diag/d1_expert_rate_{name}"] = float((d1 > 0.5).float().mean())
    return out


def labeller_profile(
    method: Any, views: np.ndarray, actions: np.ndarray, chunk: int = 1024
) -> dict[str, float]:
    """How IWRE's labeller of queried samples (D_w1 and g1 on the expert view) sees one
    policy's samples: raw expert views ``(m, *O_E)`` and their actions ``(m, *A)``.

    Returns the mean of D_w1, the share it calls expert (D_w1 > 0.5) and the shares of
    the three-way labels H, O and N. A labeller that tells the expert from others
    gives the expert's samples a high H share and a random policy's a low one; the
    share it gives pi_1 is its training distribution's (alpha and the pi_1 labels)."""
    d1, labels = [], []
    for start in range(0, len(views), chunk):  # frames: bounded memory
        part, acts = views[start : start + chunk], torch.as_tensor(actions[start : start + chunk])
        verdict, probabilities = method.expert_view_verdict(part, acts)
        labels.append(verdict.numpy())
        d1.append(probabilities.numpy())
    d1, labels = np.concatenate(d1), np.concatenate(labels)
    out = {"d1_mean": float(d1.mean()), "d1_expert_share": float((d1 > 0.5).mean())}
    out.update({f"share_{name}": float((labels == value).mean()) for name, value in REGIONS})
    return out
