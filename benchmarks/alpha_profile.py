"""Where the importance weights alpha put pi_1's mass, and how well they match the expert.

    python benchmarks/alpha_profile.py --env Hopper [--seeds 0 1 2] [--tempers 1 0.5 0.25]
        [--clip-rule renormalise|bounded]

alpha = D_w1 / (1 - D_w1) re-weights pi_1's evolving data towards the expert's
distribution (Eq. 8); D_w2's positives are pi_1's learner views weighted by it, so
what alpha favours is what every weighting method (IW, IW-Rand, IWRE) rewards. For
each protocol's pair of data (default: the task-solving expert and pi_1; paper:
the paper-strength expert and its pi_1) and seed, this pretrains D_w1 exactly as a
run does (``pretrained_d1``, the method defaults) and reports:

- the effective sample size of alpha (as a run logs it);
- the share of alpha's mass on pi_1's first 50 steps of each episode, against the
  share of samples there;
- how well the weighted pi_1 matches the demonstrations on the expert view: the
  mean over O_E features of |weighted pi_1 mean - demonstrations' mean| / pooled
  std (0: matched), for uniform weights (plain GAIL), alpha, and alpha tempered
  (``alpha ** t``, clipped and normalised alike), since a tempered weight is one
  way a run could spend less of its mass on a few samples;
- on the locomotion envs, pi_1's x velocity (a learner-view feature where the
  split has it) weighted by each, beside the expert's mean velocity from its card.

An offline diagnostic: nothing trains a policy. Writes
``benchmarks/results/alpha-profile-<env>.md`` (``-bounded`` before ``.md`` under
``--clip-rule bounded``) with the command, revision, machine and date.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

from hoil.algorithms.weighting import (
    CLIP_RULES,
    WeightingConfig,
    importance_weights,
    pretrained_d1,
)
from hoil.data.datasets import load_demonstrations, load_evolving
from hoil.envs import make_paired_env
from hoil.experiments.results.tables import table_head, table_row
from hoil.io import atomic_write_text
from hoil.splits import load_split
from hoil.versions import machine_line, versions
from hoil.zoo.shipped import read_card

PROTOCOLS = {"default": ("expert", "pi1"), "paper": ("paper", "paper-pi1")}
EARLY = 50
X_VELOCITY = {"Hopper": 5, "Walker2d": 8, "Swimmer": 3}
"""Index of the x velocity in the full observation (Gymnasium's v5 layouts)."""
FRAME_DT = {"Hopper": 0.008, "Walker2d": 0.008, "Swimmer": 0.04}


def mismatch(weights: np.ndarray, pi1: np.ndarray, demos: np.ndarray) -> float:
    """Mean over features of |weighted pi_1 mean - demonstrations' mean| / pooled std."""
    std = np.concatenate([pi1, demos]).std(0) + 1e-8
    weighted = (weights[:, None] * pi1).sum(0) / weights.sum()
    return float(np.mean(np.abs(weighted - demos.mean(0)) / std))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="Hopper")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--tempers", type=float, nargs="+", default=[1.0, 0.5, 0.25])
    parser.add_argument("--clip-rule", choices=CLIP_RULES, default=WeightingConfig.clip_rule,
                        help="weighting.clip_rule (default: the method default)")  # fmt: skip
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    started = time.strftime("%Y-%m-%d %H:%M")
    split = load_split(args.env)
    env = make_paired_env(split)
    action_space = env.action_space
    env.close()
    config = WeightingConfig(clip_rule=args.clip_rule)
    card = read_card(split.name)["policies"]
    vx_index = X_VELOCITY.get(split.family)
    learner_vx = (
        split.learner_indices.index(vx_index) if vx_index in split.learner_indices else None
    )
    first = ["protocol", "seed", "D_w1 held-out accuracy (expert / pi_1)", "ESS",
             "mass of the top 10%", f"mass on steps < {EARLY} (samples there)"]  # fmt: skip
    second = ["protocol", "seed", "O_E mismatch: uniform"]
    second += [f"alpha^{t:g}" for t in args.tempers] + ["action mismatch: uniform", "alpha"]
    if learner_vx is not None:
        second += ["pi_1 vx: uniform", "alpha", "expert vx (card)"]
    rows: tuple[list[list[str]], list[list[str]]] = ([], [])
    for protocol, (expert, pi1) in PROTOCOLS.items():
        if pi1 not in card:
            continue
        for seed in args.seeds:
            demos = load_demonstrations(split, 20, seed, expert)
            evolving = load_evolving(split, 20, seed, pi1)
            torch.manual_seed(seed)  # D_w1's initial weights, as a run seeds them
            d1, stats = pretrained_d1(demos, evolving, action_space, config,
                                      torch.Generator().manual_seed(seed))  # fmt: skip
            logits = d1.logits(d1.pi1.obs, d1.pi1.actions)
            alpha, ess = importance_weights(logits, config.clip, config.clip_rule)
            w = alpha.numpy()
            step_in_episode = np.concatenate(
                [np.arange(n) for n in np.diff(evolving.episode_starts)]
            )
            early = step_in_episode < EARLY
            top = np.sort(w)[::-1][: len(w) // 10]
            held = (f"{stats.get('d1/heldout_accuracy_expert', float('nan')):.3f} / "
                    f"{stats.get('d1/heldout_accuracy_pi1', float('nan')):.3f}")  # fmt: skip
            rows[0].append([protocol, str(seed), held, f"{ess:.2f}", f"{top.sum() / w.sum():.2f}",
                            f"{w[early].sum() / w.sum():.2f} ({early.mean():.2f})"])  # fmt: skip
            pi1_views = evolving.expert_observations.reshape(len(evolving), -1)
            demo_views = demos.observations.reshape(len(demos), -1)
            uniform = np.ones(len(w))
            row = [protocol, str(seed), f"{mismatch(uniform, pi1_views, demo_views):.3f}"]
            for t in args.tempers:
                tempered, _ = importance_weights(logits * t, config.clip, config.clip_rule)
                row.append(f"{mismatch(tempered.numpy(), pi1_views, demo_views):.3f}")
            pi1_actions = evolving.actions.reshape(len(evolving), -1).astype(np.float64)
            demo_actions = demos.actions.reshape(len(demos), -1).astype(np.float64)
            row += [f"{mismatch(uniform, pi1_actions, demo_actions):.3f}",
                    f"{mismatch(w, pi1_actions, demo_actions):.3f}"]  # fmt: skip
            if learner_vx is not None:
                vx = evolving.learner_observations[:, learner_vx]
                speed = card[expert]["forward_distance_mean"] / (
                    card[expert]["length_mean"] * FRAME_DT[split.family]
                )
                row += [f"{vx.mean():.2f}", f"{(w * vx).sum() / w.sum():.2f}", f"{speed:.2f}"]
            rows[1].append(row)
            print(" | ".join(rows[0][-1] + row[2:]), flush=True)

    def table(header: list[str], body: list[list[str]]) -> list[str]:
        return [*table_head(header), *(table_row(row) for row in body)]

    suffix = "" if config.clip_rule == WeightingConfig.clip_rule else f"-{config.clip_rule}"
    lines = [
        f"# alpha-profile-{split.name}{suffix}",
        "",
        f"- command: `python benchmarks/alpha_profile.py {' '.join(sys.argv[1:])}`",
        f"- revision: {versions().get('hoil_revision')}",
        f"- machine: {machine_line()}",
        f"- date: {started}",
        f"- D_w1: the method defaults ({config.pretrain_steps} steps at most, early stopping "
        f"{config.early_stopping}); alpha clipped at {config.clip:g} ({config.clip_rule})",
        "",
        "D_w1 and where alpha puts pi_1's mass:",
        "",
        *table(first, rows[0]),
        "",
        "How far the weighted pi_1 is from the demonstrations (mean |difference of means| /"
        " pooled std over the features; 0: matched), and pi_1's x velocity weighted alike:",
        "",
        *table(second, rows[1]),
    ]
    out = Path(__file__).parent / "results" / f"alpha-profile-{split.name}{suffix}.md"
    atomic_write_text(out, "\n".join(lines) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
