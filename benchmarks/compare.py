"""Methods side by side: final normalised returns over seeds and mean learning curves.

    python benchmarks/compare.py --runs ~/.cache/hoil/runs --name hopper-b0.25-1M \\
        --env Hopper-v5 --budget 0.25 --methods iwre iw-rand gail-rand iw gail tpil gama ppo-l

Reads every finished run folder under ``--runs`` (``hoil train`` writes them),
keeps those of ``--env`` / ``--budget`` / ``--methods``, and writes
``benchmarks/results/<name>.md`` (the table, with the runs' commands, hoil
revisions, versions and wall times, and this script's command, machine and date)
and ``<name>.png`` (mean normalised return over seeds, min-max band).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

from hoil.experiments.results.collect import collect_runs
from hoil.experiments.results.figures import plot_mean_curves
from hoil.experiments.results.tables import final_scores_markdown


def _as_hoil_command(command: str) -> str:
    """``/some/env/bin/hoil train --env ...`` or ``.../cli.py train ...`` -> ``hoil train ...``:
    the arguments, without the machine's paths to the program."""
    words = command.split()
    return "hoil " + " ".join(words[words.index("train") :]) if "train" in words else command


def _without_cache_path(argv: list[str]) -> str:
    """The arguments with the cache folder written as ``<cache>`` (no machine paths)."""
    from hoil.paths import cache_dir

    return " ".join(argv).replace(str(cache_dir()), "<cache>")


def _final_policy_lengths(runs: list, episodes: int) -> dict[Path, str]:
    """Each run's saved policy (``policy.zip`` + ``vecnormalize.pkl``), replayed
    deterministically for ``episodes`` evaluation episodes: ``"R1 (L1), ..."``.
    Lengths tell apart returns that look alike (standing still on Hopper earns
    about 1 per step for 1,000 steps)."""
    import pickle

    from stable_baselines3 import PPO

    from hoil.experiments.run import EVAL_SEED
    from hoil.zoo.acting import evaluate_episodes

    out = {}
    for r in runs:
        model = PPO.load(r.folder / "policy.zip", device="cpu")
        with open(r.folder / "vecnormalize.pkl", "rb") as f:
            normaliser = pickle.load(f)

        def act(obs: Any, rng: Any, model: Any = model, normaliser: Any = normaliser) -> Any:
            return model.predict(normaliser.normalize_obs(obs), deterministic=True)[0]

        returns, lengths = evaluate_episodes(
            act, r.config["env"], "learner", episodes, EVAL_SEED, r.setting("evaluation.max_steps")
        )
        out[r.folder] = ", ".join(f"{g:.0f} ({n})" for g, n in zip(returns, lengths, strict=True))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, required=True, help="folder holding run folders")
    parser.add_argument("--name", required=True, help="results file name (no suffix)")
    parser.add_argument("--env", action="append", required=True, help="split name(s)")
    parser.add_argument("--budget", type=float, action="append", help="budget ratio(s)")
    parser.add_argument("--methods", nargs="+", required=True)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    parser.add_argument(
        "--lengths", type=int, default=0, help="replay each final policy for N episodes"
    )
    args = parser.parse_args()

    runs = [
        r for r in collect_runs(args.runs)
        if r.config["env"] in args.env and r.config["method"] in args.methods
        and (args.budget is None or float(r.config["budget_ratio"]) in args.budget)
    ]  # fmt: skip
    if not runs:
        sys.exit(f"compare.py: no finished runs of {args.env} {args.methods} under {args.runs}")
    table = final_scores_markdown(runs, order=args.methods)
    print(table)
    args.out.mkdir(parents=True, exist_ok=True)
    figure = plot_mean_curves(runs, args.out / f"{args.name}.png", args.name)
    lengths = _final_policy_lengths(runs, args.lengths) if args.lengths else {}
    provenance = [
        "| run | command | hoil revision | wall min | final policy: returns (lengths) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for r in sorted(runs, key=lambda r: (r.config["method"], r.config["seed"])):
        record = json.loads((r.folder / "config.json").read_text())
        revision = record["versions"].get("hoil_revision", "not recorded")
        provenance.append(
            f"| {r.folder.name} | `{_as_hoil_command(record['command'])}` | {revision[:12]} "
            f"| {r.final('time/wall_s') / 60:.1f} | {lengths.get(r.folder, '-')} |"
        )
    versions = json.loads((runs[0].folder / "config.json").read_text())["versions"]
    lines = [
        f"# {args.name}: final normalised return per method",
        "",
        f"- command: `python benchmarks/compare.py {_without_cache_path(sys.argv[1:])}`",
        f"- machine: {platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}",
        f"- versions (first run): {', '.join(f'{k} {v}' for k, v in versions.items())}",
        f"- date: {time.strftime('%Y-%m-%d %H:%M')}",
        "- normalised = (R - R_random) / (R_expert - R_random) with the zoo card's returns;",
        "  final = the last evaluation (10 episodes of the true env, learner view).",
        "",
        table,
        f"![mean curves]({figure.name})",
        "",
        "## Runs",
        "",
        *provenance,
        "",
    ]
    path = args.out / f"{args.name}.md"
    path.write_text("\n".join(lines))
    print(f"wrote {path} and {figure}")


if __name__ == "__main__":
    main()
