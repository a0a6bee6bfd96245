"""IWRE's labeller (D_w1 and g1 on the expert view) on policies it was not trained on.

    python benchmarks/labeller_calibration.py RUN_DIR [RUN_DIR ...] --episodes 3

D_w1 learns the expert's demonstrations against pi_1's evolving data only. During
training it labels the samples the oracle reveals, and every sample it calls H
becomes a positive of D_w2: the reward pi_2 climbs. So its verdict on samples that
neither the expert nor pi_1 made (the learner's, a random policy's) decides what
IWRE's queries teach. A run's metrics show only its own shares (``pi1/share_H``,
``queries/labelled_H``); this measures the labeller on the expert, pi_1, the
run's final learner, uniformly random actions and the no-op action, each rolled
out in a paired env that the harness owns (no oracle, no learning).

For each finished IWRE run folder (with its ``policy.zip``), the run's setup is
rebuilt from its ``config.json`` (D_w1 and g1 are fixed after setup and are not in
checkpoints; the same seed and thread count rebuild them, which the D_w1 accuracy
recorded in its first metrics row checks). Results go to
``benchmarks/results/labeller-calibration-<env>.md`` with the command, revision,
machine and date.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hoil.experiments.diagnostics import labeller_profile, paired_rollout

POLICIES = ("expert", "pi1", "learner", "random", "no-op")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="finished IWRE run folders")
    parser.add_argument("--episodes", type=int, default=3, help="episodes per policy")
    parser.add_argument("--max-steps", type=int, default=3000, help="cap on an episode")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (the runs')")
    parser.add_argument("--seed", type=int, default=4_000_000, help="the rollouts' seed")
    parser.add_argument(
        "--reference",
        type=int,
        nargs="+",
        default=None,
        help="rebuild D_w1 with these data.reference values (default: each run's own)",
    )
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    from hoil.versions import machine_line, revision

    code, load_before, started = revision(), os.getloadavg()[0], time.perf_counter()
    rows, env_ids = [], set()
    for folder in args.runs:
        env_id, run_rows = profile_run(
            folder, args.episodes, args.max_steps, args.seed, args.reference or [None]
        )
        env_ids.add(env_id)
        rows += run_rows
        print("\n".join(run_rows), flush=True)
    lines = [
        f"# IWRE's labeller (D_w1, g1) on five policies: {', '.join(sorted(env_ids))}",
        "",
        f"- command: `python benchmarks/labeller_calibration.py {' '.join(sys.argv[1:])}`",
        f"- revision: {code[:12]}{'+dirty' if code.endswith('+dirty') else ''}",
        f"- machine: {machine_line()}",
        f"- load average at the start / end: {load_before:.1f} / {os.getloadavg()[0]:.1f}",
        f"- date: {time.strftime('%Y-%m-%d %H:%M')}, {time.perf_counter() - started:.0f} s",
        f"- {args.episodes} episodes per policy (at most {args.max_steps:,} steps each), "
        f"reset seeds from {args.seed:,}; the learner and pi_1 act as in the runs' "
        "evaluations and datasets; normalised: random 0, the expert's card 1",
        "- reference N: D_w1 rebuilt with `data.reference = N` (N episodes each of a "
        "random and a no-op policy as negatives beside pi_1's; 0: the paper's D_w1)",
        "- D_w1 rebuilt: the accuracy of the rebuilt D_w1 on its own data against the "
        "run's recorded one (expert side / pi_1 side)",
        "- queried, H: the mean over the run's rollouts of `queries/labelled_H`, the share "
        "of the samples IWRE queried (the learner's highest D_w2 * g2) that D_w1 and g1 "
        "called H",
        "",
        "| run | policy | steps | return (normalised) | D_w1 mean | D_w1 > 0.5 | H | O | N |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: |",
        *rows,
        "",
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    name = "-".join(sorted(env_ids))
    path = args.out / f"labeller-calibration-{name}.md"
    path.write_text("\n".join(lines))
    print(f"written: {path}")


def profile_run(
    folder: Path, episodes: int, max_steps: int, seed: int, references: list[int | None]
) -> tuple[str, list[str]]:
    """The table rows of one run: its labeller on each of :data:`POLICIES`, once per
    entry of ``references`` (None: the run's own D_w1; N: D_w1 rebuilt under
    ``data.reference = N``). The policies are rolled out once and labelled by each."""
    from hoil.experiments.evaluation import load_saved_run
    from hoil.experiments.fidelity import normalised_return

    saved, recorded = load_saved_run(folder), _metrics(folder)
    rollouts: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
    rows: list[str] = []
    for reference in references:
        run, label, check_row = rebuilt_labeller(folder, saved, recorded, reference)
        if rollouts is None:  # the same episodes for every labeller
            rollouts = roll_out_policies(run, saved, episodes, seed, max_steps)
        rows.append(check_row)
        for name in POLICIES:
            views, actions, returns = rollouts[name]
            p = labeller_profile(run.method, views, actions)
            score = normalised_return(float(returns.mean()), run.references)
            shown = f"{returns.mean():.0f}" + ("" if score is None else f" ({score:.3f})")
            rows.append(
                f"| {label} | {name} | {len(views):,} | {shown} | {p['d1_mean']:.3f} "
                f"| {p['d1_expert_share']:.3f} | {p['share_H']:.3f} | {p['share_O']:.3f} "
                f"| {p['share_N']:.3f} |"
            )
        queried = [float(r["queries/labelled_H"]) for r in recorded if r.get("queries/labelled_H")]
        if queried and run.config.data.reference == saved.config.data.reference:  # its own D_w1
            rows.append(f"| {label} | queried (training) | | | | | {np.mean(queried):.3f} | | |")
    return run.split.name, rows


def rebuilt_labeller(
    folder: Path, saved: Any, recorded: list[dict[str, str]], reference: int | None
) -> tuple[Any, str, str]:
    """``(run, label, check row)``: the run's setup rebuilt from its config (with
    ``reference``, under that ``data.reference``); its D_w1 and g1 label. The check
    row sets the rebuilt D_w1's accuracies beside those in the run's first row of
    ``recorded`` (its metrics.csv)."""
    from hoil.errors import HoilError
    from hoil.experiments.run.run import Run

    c = saved.config
    if reference is not None:
        c = replace(c, data=replace(c.data, reference=reference))
    run = Run(c, folder, log=lambda line: None)
    run.build()  # writes nothing; D_w1 and g1 from the run's own setup
    rebuilt = run.method.metrics()
    if "d1/accuracy_expert_side" not in rebuilt or "queries/labelled_H" not in recorded[-1]:
        raise HoilError(f"{folder}: a run of {c.method}, which has no D_w1 and g1 to label with")
    check = (
        f"{rebuilt['d1/accuracy_expert_side']:.3f} / {rebuilt['d1/accuracy_learner_side']:.3f} "
        f"(recorded {float(recorded[0]['d1/accuracy_expert_side']):.3f} / "
        f"{float(recorded[0]['d1/accuracy_learner_side']):.3f})"
    )
    label = f"{c.method} {run.split.name} seed {c.seed}, reference {c.data.reference}"
    return run, label, f"| {label} | D_w1 rebuilt | | {check} | | | | | |"


def roll_out_policies(
    run: Any, saved: Any, episodes: int, seed: int, max_steps: int
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``{policy: (expert views, actions, episode returns)}`` of each of :data:`POLICIES`,
    ``episodes`` episodes from reset seed ``seed``, in a paired env of the harness."""
    from hoil.data.datasets import evolving_policy, resolve_policy
    from hoil.envs.views import LEARNER
    from hoil.zoo.acting import no_op_actor, random_actor

    c, split, greedy = run.config, run.split, saved.greedy()
    torch.manual_seed(seed)  # the learner's sampled actions repeat
    actors: dict[str, tuple[Any, str]] = {
        "expert": resolve_policy(split, c.data.expert, c.data.sampled_actions)[:2],
        "pi1": resolve_policy(
            split, evolving_policy(c.data.pi1, c.data.expert), c.data.sampled_actions
        )[:2],
        "learner": (lambda obs, rng: saved.act(obs, greedy), LEARNER),
        "random": (random_actor(split, LEARNER), LEARNER),
        "no-op": (no_op_actor(split), LEARNER),
    }
    out = {}
    for name in POLICIES:
        act, acts_on = actors[name]
        views, _, actions, returns = paired_rollout(split, act, acts_on, episodes, seed, max_steps)
        out[name] = (views, actions, returns)
    return out


def _metrics(folder: Path) -> list[dict[str, str]]:
    with (folder / "metrics.csv").open() as file:
        return list(csv.DictReader(file))


if __name__ == "__main__":
    from hoil.errors import HoilError

    try:
        main()
    except HoilError as err:  # bad input: one line, exit 1
        sys.exit(f"error: {err}")
