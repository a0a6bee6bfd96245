"""``hoil train``: one run of a method on one split, into a run folder
(metrics.csv, learning curve, policy); resumable with ``--resume``.

    hoil train [--env Hopper] [--method iwre] [--budget-ratio 0.25] [--steps N] [--seed 0]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from hoil.cli.parsing import _name, _positive_int, _seed, _threads
from hoil.config import parse_assignments
from hoil.errors import HoilError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``hoil train`` to ``commands``."""
    from hoil.algorithms.registry import METHODS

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
        help="any run setting, over the flags: ppo.learning_rate=1e-4, eval_max_steps=500, "
        "method_options.update_every=1 (repeatable; the keys of a run's config.json)",
    )
    train.add_argument("--budget-ratio", default="0.25", help="queries per env step ('inf')")
    train.add_argument("--max-queries", default=None, help="absolute cap on the queries")
    train.add_argument("--steps", type=_positive_int, default=1_000_000)
    train.add_argument("--seed", type=_seed, default=0)
    train.add_argument("--demos", type=_positive_int, default=20)
    train.add_argument("--evolving", type=_positive_int, default=20)
    train.add_argument("--expert", type=_name, default="expert",
                       help="expert, paper or a policy .npz")  # fmt: skip
    train.add_argument("--pi1", type=_name, default="pi1",
                       help="pi1, mixture:DELTA or a policy .npz")  # fmt: skip
    train.add_argument("--segment-steps", type=_positive_int, default=50_000,
                       help="env steps between evaluation + checkpoint")  # fmt: skip
    train.add_argument("--eval-episodes", type=_positive_int, default=10)
    train.add_argument(
        "--diagnostics",
        action="store_true",
        help="log IWRE's H/O/N curves (privileged, evaluation only; never charged)",
    )
    train.add_argument("--n-envs", type=_positive_int, default=8)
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

    from hoil.algorithms.core import PPOConfig
    from hoil.experiments.run import Run, RunConfig
    from hoil.oracle import Budget
    from hoil.paths import cache_dir

    options = parse_assignments(args.option, "--option")
    budget = Budget.parse(args.budget_ratio, args.max_queries)
    config = RunConfig(
        env=args.env,
        method=args.method,
        method_options=options,
        budget_ratio=budget.ratio,
        max_queries=budget.max_queries,
        steps=args.steps,
        seed=args.seed,
        demos=args.demos,
        evolving=args.evolving,
        expert=args.expert,
        pi1=args.pi1,
        segment_steps=args.segment_steps,
        eval_episodes=args.eval_episodes,
        diagnostics=args.diagnostics,
        ppo=PPOConfig(n_envs=args.n_envs),
        device=_device(args.device),
    ).overridden(parse_assignments(args.set, "--set"))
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
