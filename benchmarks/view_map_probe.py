"""Can pi_1's paired samples map the expert's views into the learner's view?

    python benchmarks/view_map_probe.py --env Swimmer [--episodes 10] [--windows 1 4 16]

Every adversarial learner here holds at pi_1's level on Swimmer because D_w2 learns
"expert" from pi_1's learner views (``results/ablation-swimmer-1M-d2-positives/``).
One way past pi_1's support would be D_w2 positives made from the demonstrations
themselves, carried into O_L by a map ``(o_E, a) -> o_L`` fitted on the pairs the
method has: pi_1's evolving data (both views of the same steps). Such a map is
only useful if it carries over from pi_1's states to the expert's. This probe
measures that before anything is built on it:

- ``episodes`` greedy episodes each of pi_1 and of the expert in a paired env of
  the harness (their true views, as the datasets record them);
- the map of ``AdversarialConfig.mapped_demonstrations``
  (:class:`hoil.algorithms.view_map.ViewMap`: an MLP, 2 x 256 tanh) fitted on 80%
  of pi_1's episodes, from a window of the last ``w`` expert views and actions to
  the learner view;
- R^2 per learner feature on pi_1's held-out episodes, and on the expert's
  episodes: beside it the R^2 of pi_1's mean as the prediction (what knowing
  nothing of the expert's states gives; below 0 where the expert's mean differs).

Greedy pi_1 on Swimmer repeats one periodic gait, so its held-out episodes are
nearly its training episodes: R^2 there says the map fits pi_1, not that it
generalises. Reacher's episodes are 50 steps, so it wants more of them.

An offline diagnostic: nothing trains a policy. Writes
``benchmarks/results/view-map-<env>.md`` with the command, revision, machine (threads
included) and date.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hoil.algorithms.view_map import ViewMap, ViewMapConfig, r_squared
from hoil.data.datasets import resolve_policy
from hoil.experiments.diagnostics import paired_rollout
from hoil.experiments.results.tables import table_head, table_row
from hoil.io import atomic_write_text
from hoil.splits import load_split
from hoil.versions import machine_line, versions


def episodes_of(split: Any, policy: str, episodes: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    """``episodes`` greedy episodes of the zoo ``policy``: ``(o_E (T, dE), o_L (T, dL),
    actions (T, dA))`` each, episode ``i`` reset with ``seed + i``."""
    act, acts_on, _ = resolve_policy(split, policy)
    out = []
    for i in range(episodes):
        expert, learner, actions, _ = paired_rollout(split, act, acts_on, 1, seed + i)
        out.append((expert.reshape(len(expert), -1), learner, actions.reshape(len(actions), -1)))
    return out


def end_to_end(episodes: list[tuple[np.ndarray, ...]]) -> tuple[np.ndarray, ...]:
    """The episodes end to end: ``(o_E, actions, episode offsets, o_L)``."""
    starts = np.cumsum([0, *(len(e[0]) for e in episodes)])
    expert, learner, actions = (np.concatenate([e[i] for e in episodes]) for i in range(3))
    return expert, actions, starts, learner


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", required=True, help="a MuJoCo split, e.g. Swimmer")
    parser.add_argument("--episodes", type=int, default=10, help="episodes of each policy")
    parser.add_argument("--windows", type=int, nargs="+", default=[1, 4, 16])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.episodes < 5 or min(args.windows) < 1:
        parser.error("--episodes must be at least 5 and every window at least 1")
    given = sys.argv[1:] if argv is None else argv
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    split = load_split(args.env)
    pi1 = episodes_of(split, "pi1", args.episodes, 1_000 + args.seed)
    expert = episodes_of(split, "expert", args.episodes, 2_000 + args.seed)
    train, held = pi1[: int(0.8 * len(pi1))], pi1[int(0.8 * len(pi1)) :]
    names = [split.feature_names[i] for i in split.learner_indices]
    header = ["map", "data", *names]
    rows = []
    train_data, tests = (
        end_to_end(train),
        {"pi_1 held out": end_to_end(held), "expert": end_to_end(expert)},
    )
    pi1_truth, expert_truth = train_data[3], tests["expert"][3]
    for window in args.windows:
        torch.manual_seed(args.seed)
        view_map = ViewMap(ViewMapConfig(window=window), torch.Generator().manual_seed(args.seed))
        view_map.fit(*train_data)
        for label, (*inputs, truth) in tests.items():
            scores = r_squared(view_map(*inputs), truth)
            rows.append([f"window {window}", label, *(f"{s:.2f}" for s in scores)])
            print(" | ".join(rows[-1]), flush=True)
    constant = np.broadcast_to(pi1_truth.mean(0), expert_truth.shape)
    rows.append(["pi_1's mean", "expert", *(f"{s:.2f}" for s in r_squared(constant, expert_truth))])
    spread = expert_truth.std(0) / (pi1_truth.std(0) + 1e-12)
    rows.append(["std expert / pi_1", "", *(f"{s:.2f}" for s in spread)])
    lines = [
        f"# view-map-{split.name}",
        "",
        f"- command: `python benchmarks/view_map_probe.py {' '.join(given)}`",
        f"- revision: {versions().get('hoil_revision')}",
        f"- machine: {machine_line()}",
        f"- date: {started}",
        f"- data: {args.episodes} greedy episodes each of pi_1 and the expert; the map fitted on"
        f" {len(train)} of pi_1's (`hoil.algorithms.view_map.ViewMap`, its defaults but the"
        " window)",
        "",
        "R^2 of the learner view predicted from the expert view (1: exact, 0: no better than"
        " the data's own mean, below 0: worse):",
        "",
        *table_head(header),
        *(table_row(row) for row in rows),
    ]
    out = Path(__file__).parent / "results" / f"view-map-{split.name}.md"
    atomic_write_text(out, "\n".join(lines) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
