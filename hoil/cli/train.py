"""``hoil train``: one run of a method on one split, into a run folder
(metrics.csv, learning curve, policy); resumable with ``--resume``.

    hoil train [--env Hopper] [--method iwre] [--budget-ratio 0.25] [--steps N] [--seed 0]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from hoil.cli.parsing import (
    RUN_SETTING_FLAGS,
    SettingFlag,
    _seed,
    _threads,
    add_setting_flags,
    settings_from_flags,
)
from hoil.config import parse_assignments
from hoil.errors import HoilError

TRAIN_SETTING_FLAGS = (
    SettingFlag("--steps", "schedule.steps", "env steps of the run (default: 1,000,000)"),
    SettingFlag("--seed", "seed", "run seed (default: 0)", _seed),
    SettingFlag("--demos", "data.demos", "expert trajectories (O_E; default: 20)"),
    *RUN_SETTING_FLAGS,
)


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``hoil train`` to ``commands``."""
    from hoil.algorithms.registry import METHODS
    from hoil.experiments.run.protocols import PROTOCOLS

    train = commands.add_parser("train", help="one run of a method: a run folder, resumable")
    train.add_argument("--env", default="Hopper", help="split name (default: Hopper)")
    train.add_argument("--method", default="iwre", choices=sorted(METHODS), help="(default: iwre)")
    train.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="method option, e.g. update_every=1 or weighting.pretrain_steps=500 (repeatable)",
    )
    train.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any run setting, over the flags: ppo.learning_rate=1e-4, evaluation.max_steps=500, "
        "method_options.update_every=1 (repeatable; the keys of a run's config.json)",
    )
    train.add_argument("--protocol", default="default", choices=sorted(PROTOCOLS),
                       help="a bundle of settings under the flags: paper = the paper's "
                       "experts, pi_1 and reward (default: default)")  # fmt: skip
    train.add_argument("--budget-ratio", default="0.25", help="queries per env step ('inf')")
    train.add_argument("--max-queries", default=None, help="absolute cap on the queries")
    add_setting_flags(train, TRAIN_SETTING_FLAGS)
    train.add_argument("--threads", type=_threads, default=1, help="torch threads")
    train.add_argument("--device", default="cpu", choices=["auto", "cpu", "cuda"])
    train.add_argument("--out", type=Path, help="run folder (default: the cache's runs/)")
    train.add_argument("--resume", action="store_true", help="continue the run in --out")
    train.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: when stderr is a terminal)",
    )
    train.set_defaults(func=_cmd_train)


def _cmd_train(args: argparse.Namespace) -> None:
    import torch

    from hoil.experiments.run import Run, RunConfig
    from hoil.experiments.run.protocols import protocol_settings
    from hoil.oracle import Budget
    from hoil.paths import cache_dir

    budget = Budget.parse(args.budget_ratio, args.max_queries)
    chosen = {
        "env": args.env,
        "method": args.method,
        "method_options": parse_assignments(args.option, "--option"),
        "budget_ratio": budget.ratio,
        "max_queries": budget.max_queries,
        "device": _device(args.device),
        **settings_from_flags(args, TRAIN_SETTING_FLAGS),
    }
    # the protocol, then the flags, then --set, key by key; each checked against RunConfig
    config = RunConfig().overridden(
        protocol_settings(args.protocol, args.method, args.env), "--protocol"
    )
    config = config.overridden(chosen, "flags")
    config = config.overridden(parse_assignments(args.set, "--set"))
    torch.set_num_threads(args.threads)  # after every check: a refused command changes nothing
    ratio = "inf" if math.isinf(config.budget_ratio) else f"{config.budget_ratio:g}"
    name = f"{config.method}-{config.to_dict()['env']}-b{ratio}-seed{config.seed}"
    out = args.out or cache_dir() / "runs" / name
    show = sys.stderr.isatty() if args.progress is None else args.progress
    rows = Run(config, out, progress=show).train(resume=args.resume)
    last = rows[-1]
    normalised = last.get("eval/normalised")
    score = "" if normalised is None else f" ({normalised:.2f} of the expert, normalised)"
    print(
        f"{config.method} on {config.to_dict()['env']}: {last['step']:,} steps, "
        f"return {last['eval/return_mean']:.1f}{score}, "
        f"queries used {last['oracle/queries_used']:,} of {last['oracle/queries_allowed']:,}\n"
        f"run folder: {out}\n"
        f"  metrics.csv, learning_curve.png{', hon.png' if (out / 'hon.png').exists() else ''}, "
        "policy.zip (PPO.load) + vecnormalize.pkl"
    )


def _device(choice: str) -> str:
    import torch

    if choice == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if choice == "cuda" and not torch.cuda.is_available():
        raise HoilError("--device cuda: no CUDA device is available")
    return choice
