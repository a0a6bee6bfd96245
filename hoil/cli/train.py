"""``hoil train``: one run of a method on one split, into a run folder
(metrics.csv, learning curve, policy); resumable with ``--resume``.

    hoil train [--env Hopper] [--method iwre] [--budget-ratio 0.25] [--steps N] [--seed 0]
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import Any

from hoil.cli.parsing import (
    RUN_SETTING_FLAGS,
    SettingFlag,
    _seed,
    _threads,
    add_cache_flag,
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
    train.add_argument("--config", type=Path, metavar="FILE",
                       help="run settings from a .toml or .json file (a run's own config.json "
                       "too), under the flags and --set")  # fmt: skip
    train.add_argument("--print-config", action="store_true",
                       help="print the resolved config (every default) and exit")  # fmt: skip
    train.add_argument("--env", default=None, help="split name (default: Hopper)")
    train.add_argument("--method", default=None, choices=sorted(METHODS),
                       help="(default: iwre; options: hoil methods NAME)")  # fmt: skip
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
    train.add_argument("--budget-ratio", default=None,
                       help="queries per env step ('inf'; default: 0.25)")  # fmt: skip
    train.add_argument("--max-queries", default=None, help="absolute cap on the queries")
    add_setting_flags(train, TRAIN_SETTING_FLAGS)
    train.add_argument("--track", action="store_true",
                       help="track the run with Weights & Biases (the wandb extra)")  # fmt: skip
    train.add_argument("--wandb-project", default="hoil", help="W&B project (default: hoil)")
    train.add_argument("--wandb-entity", default=None, help="W&B entity (default: yours)")
    train.add_argument("--threads", type=_threads, default=1, help="torch threads")
    train.add_argument("--device", default=None, choices=["auto", "cpu", "cuda"],
                       help="(default: cpu)")  # fmt: skip
    train.add_argument("--out", type=Path, help="run folder (default: the cache's runs/)")
    add_cache_flag(train)
    train.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out, with its own config.json unless --config is "
        "given (flags that differ from it are refused)",
    )
    train.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: when stderr is a terminal)",
    )
    train.set_defaults(func=_cmd_train)


def resolved_config(args: argparse.Namespace) -> Any:
    """The run config of ``hoil train``'s arguments, each layer over the one before:
    RunConfig's defaults, the protocol, the ``--config`` file (with ``--resume`` and no
    ``--config``, the run folder's own config.json, so that ``--out DIR --resume`` alone
    continues a run), the flags, ``--set`` (every key checked against RunConfig)."""
    from hoil.config import read_table_file
    from hoil.experiments.run import RunConfig
    from hoil.experiments.run.protocols import protocol_settings
    from hoil.oracle import Budget

    chosen: dict[str, Any] = {"method_options": parse_assignments(args.option, "--option")}
    for key in ("env", "method"):
        if getattr(args, key) is not None:
            chosen[key] = getattr(args, key)
    if args.budget_ratio is not None:
        chosen["budget_ratio"] = Budget.parse(args.budget_ratio).ratio
    if args.max_queries is not None:  # checked here, with the ratio of the flag or 0.25
        chosen["max_queries"] = Budget.parse(
            args.budget_ratio or "0.25", args.max_queries
        ).max_queries
    if args.device is not None:
        chosen["device"] = _device(args.device)
    chosen.update(settings_from_flags(args, TRAIN_SETTING_FLAGS))
    if not chosen["method_options"]:
        del chosen["method_options"]
    settings = parse_assignments(args.set, "--set")
    from_file: dict[str, Any] = {}
    source = args.config
    if source is None and args.resume and args.out is not None:
        own = Path(args.out) / "config.json"
        source = own if own.is_file() else None  # the run's own settings, under the flags
    if source is not None:
        from_file = read_table_file(source, "run config")
        if isinstance(from_file.get("config"), dict) and "versions" in from_file:
            from_file = from_file["config"]  # a run's config.json: its resolved config
    # the protocol depends on the method and env, which the file or the flags may set
    above = RunConfig().overridden(from_file, str(source)).overridden(chosen, "flags")
    above = above.overridden(settings)
    config = RunConfig().overridden(
        protocol_settings(args.protocol, above.method, above.env), "--protocol"
    )
    config = config.overridden(from_file, str(source)).overridden(chosen, "flags")
    return config.overridden(settings)


def _cmd_train(args: argparse.Namespace) -> None:
    import json

    import torch

    from hoil.experiments.run import Run, default_run_folder

    config = resolved_config(args)
    if args.print_config:
        print(json.dumps(config.to_dict(), indent=2))
        return
    torch.set_num_threads(args.threads)  # after every check: a refused command changes nothing
    if args.budget_ratio is not None and not config.queries:
        print(f"note: {config.method} never queries the oracle: --budget-ratio does not apply")
    out = args.out or default_run_folder(config)
    show = sys.stderr.isatty() if args.progress is None else args.progress
    run = Run(config, out, progress=show)
    with contextlib.ExitStack() as stack:
        if args.track:
            from hoil.experiments.run.tracking import wandb_tracking

            stack.enter_context(wandb_tracking(config, out, args.wandb_project, args.wandb_entity))
        rows = run.train(resume=args.resume)
    last = rows[-1]
    normalised = last.get("eval/normalised")
    score = "" if normalised is None else f" ({normalised:.2f} of the expert, normalised)"
    queries = (
        f", queries used {last['oracle/queries_used']:,} of {last['oracle/queries_allowed']:,}"
        if config.queries
        else ""
    )
    print(
        f"{config.method} on {config.to_dict()['env']}: {last['step']:,} steps, "
        f"return {last['eval/return_mean']:.1f}{score}{queries}\n"
        f"run folder: {out}\n"
        f"  metrics.csv, learning_curve.png{', hon.png' if (out / 'hon.png').exists() else ''}, "
        "policy.zip (PPO.load) + vecnormalize.pkl; hoil eval RUN_DIR evaluates it again"
    )


def _device(choice: str) -> str:
    import torch

    if choice == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if choice == "cuda" and not torch.cuda.is_available():
        raise HoilError("--device cuda: no CUDA device is available")
    return choice
