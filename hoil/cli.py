"""The ``hoil`` command.

    hoil splits list                      the built-in splits
    hoil splits show NAME                 sizes, indices and what each index means
    hoil splits export NAME [-o FILE]     a standalone split file (reuse it anywhere)
    hoil splits validate FILE [--check-env]
    hoil demo [--split Hopper] [--budget-ratio 0.25] ...
    hoil zoo train ENV [--seed 0] [--steps N] [--out DIR]   train an expert (resumable)
    hoil zoo export ENV --run DIR [--run DIR ...]           pick expert/pi_1/paper, write cards
    hoil zoo list                                           the shipped policies' cards
    hoil data make ENV [--seed 0] [--demos 20] [--evolving 20] [--cache DIR] [--force]
    hoil train [--env Hopper] [--method iwre] [--budget-ratio 0.25] [--steps N] [--seed 0]
    hoil sweep [--preset budget-study] [--scale smoke] [--config FILE] [--seeds 0 1] ...
    hoil report SWEEP_DIR [--out DIR]     figures, report.md, IQM table (rliable)

Every user error prints one line, ``hoil: error: ...``, on stderr and exits
non-zero (2 for bad arguments, 1 for bad input files or values).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from hoil.errors import HoilError


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (the usage stays in ``--help``)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"hoil: error: {message} (see '{self.prog} --help')\n")


def _int_at_least(minimum: int, what: str, maximum: int | None = None, why: str = ""):
    def parse(text: str) -> int:
        if not re.fullmatch(r"[+-]?[0-9]+", text.strip()):  # int() would take "1_0"
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {text!r}")
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {value}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"expected at most {maximum:,}{why}, got {value:,}")
        return value

    return parse


def _name(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a name or a path, got {text!r}")
    return text


_positive_int = _int_at_least(1, "positive")
_seed = _int_at_least(0, "non-negative", 2**32 - 1, " (the seeds numpy takes)")
_threads = _int_at_least(
    1, "positive", 4 * (os.cpu_count() or 1), " (4 per CPU core of this machine)"
)
_reps = _int_at_least(1, "positive", 1_000_000)  # 10^8 resamples take minutes


# ------------------------------------------------------------------ splits


def _cmd_splits_list(args: argparse.Namespace) -> None:
    from hoil.splits import builtin_split_files

    rows = [("name", "kind", "env id", "O_E", "O_L", "file")]
    for split_file in builtin_split_files():
        for s in split_file.splits:
            expert = "x".join(map(str, s.expert_shape))
            learner = "x".join(map(str, s.learner_shape))
            rows.append((s.name, s.kind, s.env_id, expert, learner, Path(split_file.path).name))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for row in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip())
    print(
        "\nA bare family name (e.g. 'Hopper') means its highest version; a path to a "
        "JSON split file works wherever a name does."
    )


def _cmd_splits_show(args: argparse.Namespace) -> None:
    from hoil.envs.registration import view_env_id
    from hoil.splits import IndexSplit, load_split

    split = load_split(args.name)
    print(f"{split.name}: {split.kind} split of {split.env_id}  (from {split.origin})")
    print(f"  source: {split.source}")
    print(
        f"  gymnasium ids: {view_env_id(split.name, 'expert')}, "
        f"{view_env_id(split.name, 'learner')}, {view_env_id(split.name, 'paired')}"
    )
    if isinstance(split, IndexSplit):
        print(
            f"  observation size {split.observation_size}: expert view (O_E) "
            f"{len(split.expert_indices)}, learner view (O_L) {len(split.learner_indices)}"
        )
        print(f"  O_E indices: {list(split.expert_indices)}")
        print(f"  O_L indices: {list(split.learner_indices)}")
        expert, learner = set(split.expert_indices), set(split.learner_indices)
        print("  index  view     meaning")
        for i in range(split.observation_size):
            view = "expert" if i in expert else "learner" if i in learner else "unused"
            meaning = split.feature_names[i] if split.feature_names else "(undocumented)"
            print(f"  {i:5d}  {view:7s}  {meaning}")
    else:
        print(
            f"  O_E: {split.frame_stack} stacked grey {split.screen_size}x{split.screen_size} "
            f"frames, shape {list(split.expert_shape)} uint8 (up to {split.noop_max} no-op "
            f"starts, frame skip {split.frame_skip} with max-pooling)"
        )
        print(
            f"  O_L: the {split.ram_size}-byte RAM of the same step, shape "
            f"{list(split.learner_shape)} uint8"
        )
        print(f"  ALE settings: {json.dumps(split.ale_kwargs)}")


def _cmd_splits_export(args: argparse.Namespace) -> None:
    from hoil.splits import SplitFile, load_split
    from hoil.splits.model import dumps_readable, write_split_file

    split = load_split(args.name)
    exported = SplitFile(
        str(args.output or "-"),
        f"export-{split.name}",
        f"Split {split.name} exported by hoil",
        split.source,
        (split,),
    )
    if args.output is None:
        print(dumps_readable(exported.to_dict()))
    else:
        write_split_file(exported, args.output)
        print(f"wrote {args.output}")


def _cmd_splits_validate(args: argparse.Namespace) -> None:
    from hoil.envs import make_paired_env
    from hoil.splits import read_split_file

    split_file = read_split_file(args.file)
    for split in split_file.splits:
        if args.check_env:
            make_paired_env(split).close()  # raises on an observation-size mismatch
        print(f"ok  {split.name}  ({split.kind}, {split.env_id})")
    checked = (
        "checked against the envs"
        if args.check_env
        else "schema only; --check-env also builds each env"
    )
    print(f"{args.file}: {len(split_file.splits)} valid split(s), {checked}")


# -------------------------------------------------------------------- demo


def _cmd_demo(args: argparse.Namespace) -> None:
    from hoil.demo import DemoConfig, run_demo
    from hoil.oracle import Budget

    budget = Budget.parse(args.budget_ratio, args.max_queries)
    config = DemoConfig(
        split=args.split,
        steps=args.steps,
        n_envs=args.n_envs,
        rollout_steps=args.rollout_steps,
        budget=budget,
        seed=args.seed,
    )
    summary = run_demo(config)
    printable = {k: "unlimited" if v == float("inf") else v for k, v in summary.items()}
    print(json.dumps(printable, indent=2))
    print(
        f"queries used: {summary['oracle/queries_used']} of "
        f"{summary['oracle/queries_allowed']} released after {summary['steps']} steps"
    )


# --------------------------------------------------------------------- zoo


def _cmd_zoo_train(args: argparse.Namespace) -> None:
    from hoil.paths import cache_dir
    from hoil.splits import load_split
    from hoil.zoo.train import TrainRun, train

    split = load_split(args.env)
    out = args.out or cache_dir() / "zoo" / "runs" / f"{split.name}-seed{args.seed}"
    run = TrainRun(
        split=split.name, seed=args.seed, out_dir=out, total_steps=args.steps, threads=args.threads
    )
    state = train(run)
    print(f"{out}: trained to {state['step']} steps; next: hoil zoo export {args.env} --run {out}")


def _cmd_zoo_export(args: argparse.Namespace) -> None:
    from hoil.paths import cache_dir
    from hoil.splits import load_split
    from hoil.zoo.export import export

    split = load_split(args.env)
    runs = args.run or [cache_dir() / "zoo" / "runs" / f"{split.name}-seed0"]
    export(split.name, runs, into=args.into, episodes=args.episodes)


def _cmd_zoo_list(args: argparse.Namespace) -> None:
    from hoil.zoo.shipped import cards_table, zoo_dir

    if not args.markdown:
        print(f"zoo: {zoo_dir()}")
    print(cards_table(markdown=args.markdown))


# -------------------------------------------------------------------- data


def _cmd_data_make(args: argparse.Namespace) -> None:
    from hoil.data.datasets import DatasetSpec, make_dataset, open_dataset, resolve_policy
    from hoil.splits import load_split

    split = load_split(args.env)
    wanted = (("demos", args.demos, args.expert), ("evolving", args.evolving, args.pi1))
    specs = [
        DatasetSpec(split.name, kind, n, args.seed, policy, args.max_episode_steps)
        for kind, n, policy in wanted
        if n > 0
    ]
    if not specs:
        raise HoilError("nothing to make: --demos and --evolving are both 0")
    for spec in specs:  # every policy checked before any dataset is written
        resolve_policy(split, spec.policy)
    for spec in specs:
        folder = spec.folder(args.cache)
        if args.force or not folder.exists():
            make_dataset(spec, args.cache)
        _, manifest, _ = open_dataset(spec, args.cache, generate=False)
        returns = manifest["returns"]
        print(
            f"{folder}: {spec.kind}, {len(returns)} episodes, {manifest['steps']} steps, "
            f"return {sum(returns) / len(returns):.1f} (policy {manifest['policy']['description']})"
        )


# ------------------------------------------------------------------- train


def _cmd_train(args: argparse.Namespace) -> None:
    import torch

    from hoil.algorithms.core import PPOConfig
    from hoil.algorithms.registry import validate_method_options
    from hoil.experiments.run import Run, RunConfig
    from hoil.oracle import Budget
    from hoil.paths import cache_dir

    options = _options(args.option)
    validate_method_options(args.method, options)
    budget = Budget.parse(args.budget_ratio, args.max_queries)
    torch.set_num_threads(args.threads)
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
    )
    name = f"{config.method}-{config.to_dict()['env']}-b{args.budget_ratio}-seed{config.seed}"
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


# ------------------------------------------------------------ sweep, report

_GRID_LISTS = ("envs", "methods", "budget_ratios", "demos", "seeds")
_GRID_VALUES = ("steps", "atari_steps", "evolving", "segment_steps", "eval_episodes", "n_envs",
                "expert", "pi1", "diagnostics")  # fmt: skip


def _cmd_sweep(args: argparse.Namespace) -> None:
    from hoil.algorithms.registry import validate_method_options
    from hoil.experiments.presets import build_grid
    from hoil.experiments.sweep import run_sweep
    from hoil.paths import cache_dir

    overrides: dict[str, Any] = {}
    for key in _GRID_LISTS:
        items = getattr(args, key)
        if items is not None:  # "--seeds 0 1" and "--seeds 0,1" alike
            overrides[key] = [part for item in items for part in item.split(",") if part]
    for key in _GRID_VALUES:
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    grid, label = build_grid(args.preset, args.scale, args.config, overrides)
    for method, options in grid.method_options.items():  # also those of methods not run
        try:
            validate_method_options(method, options)
        except HoilError as err:
            raise HoilError(f"method_options: {err}") from None
    out = args.out or cache_dir() / "sweeps" / label
    if args.dry_run:
        cells = grid.cells()
        for cell in cells:
            print(cell.name)
        print(f"{len(cells)} cells; sweep folder: {out}")
        return
    show = sys.stderr.isatty() if args.progress is None else args.progress
    outcome = run_sweep(grid, out, args.workers, args.backend, args.address, args.cpus_per_task,
                        progress=show)  # fmt: skip
    print(
        f"{out}: {outcome.total} cells: {len(outcome.skipped)} were done, "
        f"{len(outcome.finished)} finished now ({len(outcome.resumed)} resumed), "
        f"{len(outcome.failed)} failed; next: hoil report {out}"
    )
    if outcome.failed:
        name, error = next(iter(outcome.failed.items()))
        raise HoilError(
            f"{len(outcome.failed)} cell(s) failed, first {name}: {error} "
            "(traceback in its error.txt; run the same command again to retry)"
        )


def _cmd_report(args: argparse.Namespace) -> None:
    from hoil.experiments.report import write_report

    written = write_report(args.sweep_dir, args.out, reps=args.reps)
    print(f"report: {written[0]} and {len(written) - 1} figure(s) beside it")


def _options(pairs: list[str]) -> dict[str, Any]:
    """``["weighting.pretrain_steps=50", ...]`` -> nested dict (values as JSON, else text).

    A key given twice, or both as a value and as a group (``update_every=1`` and
    ``update_every.x=2``), is an error; the values' types and ranges are the
    method's to check (:func:`~hoil.algorithms.registry.validate_method_options`)."""
    options: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        parts = key.split(".")
        if not sep or not all(part.strip() for part in parts):
            raise HoilError(f"--option expects KEY=VALUE (KEY like a.b), got {pair!r}")
        try:
            value = json.loads(text)
        except ValueError:
            value = text
        node = options
        for depth, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise HoilError(
                    f"--option {pair!r}: {'.'.join(parts[: depth + 1])} was given a value, "
                    "so it has no sub-options"
                )
        if isinstance(node.get(parts[-1]), dict):
            raise HoilError(f"--option {pair!r}: {key} already has sub-options ({key}.KEY=...)")
        if parts[-1] in node:
            raise HoilError(f"--option {key} given twice (the second: {pair!r})")
        node[parts[-1]] = value
    return options


def _device(choice: str) -> str:
    import torch

    if choice == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if choice == "cuda" and not torch.cuda.is_available():
        raise HoilError("--device cuda: no CUDA device is available")
    return choice


# ------------------------------------------------------------------ parser


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog="hoil",
        description="Heterogeneously Observable Imitation "
        "Learning: the expert and the learner see the world differently.",
    )
    parser.add_argument("--version", action="version", version=_version())
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)

    splits = commands.add_parser("splits", help="observation splits: list, show, export, validate")
    split_commands = splits.add_subparsers(
        dest="splits_command", required=True, parser_class=_OneLineParser
    )
    split_commands.add_parser("list", help="list the built-in splits").set_defaults(
        func=_cmd_splits_list
    )
    show = split_commands.add_parser("show", help="sizes, indices and meaning of each index")
    show.add_argument("name", help="split name (Hopper, Hopper-v4) or a split file")
    show.set_defaults(func=_cmd_splits_show)
    export = split_commands.add_parser("export", help="write a standalone split file")
    export.add_argument("name", help="split name or file")
    export.add_argument("-o", "--output", type=Path, help="file to write (default: stdout)")
    export.set_defaults(func=_cmd_splits_export)
    validate = split_commands.add_parser("validate", help="check a split file")
    validate.add_argument("file", help="path to a split file")
    validate.add_argument(
        "--check-env",
        action="store_true",
        help="also build each env and compare its observation size",
    )
    validate.set_defaults(func=_cmd_splits_validate)

    demo = commands.add_parser(
        "demo",
        help="a random learner in the two-view env, querying the oracle at random under the budget",
    )
    demo.add_argument("--split", default="Hopper", help="split name or file (default: Hopper)")
    demo.add_argument("--steps", type=_positive_int, default=2048, help="learner env steps")
    demo.add_argument("--n-envs", type=_positive_int, default=2, help="parallel sub-envs")
    demo.add_argument(
        "--rollout-steps",
        type=_positive_int,
        default=256,
        help="steps per sub-env between query rounds",
    )
    demo.add_argument(
        "--budget-ratio",
        default="0.25",
        help="queries allowed per learner env step (>= 0; 'inf' = unlimited)",
    )
    demo.add_argument("--max-queries", default=None, help="absolute cap on the queries")
    demo.add_argument("--seed", type=_seed, default=0)
    demo.set_defaults(func=_cmd_demo)

    zoo = commands.add_parser("zoo", help="experts and pi_1: train, export, list")
    zoo_commands = zoo.add_subparsers(
        dest="zoo_command", required=True, parser_class=_OneLineParser
    )
    zoo_train = zoo_commands.add_parser(
        "train", help="train an expert with its recipe (run it again to resume)"
    )
    zoo_train.add_argument("env", help="split name: Hopper, Hopper-v5, Qbert, ...")
    zoo_train.add_argument("--seed", type=_seed, default=0)
    zoo_train.add_argument("--steps", type=_positive_int, help="total env steps (default: recipe)")
    zoo_train.add_argument("--out", type=Path, help="run folder (default: the cache's zoo/runs)")
    zoo_train.add_argument("--threads", type=_threads, default=1, help="torch threads")
    zoo_train.set_defaults(func=_cmd_zoo_train)
    zoo_export = zoo_commands.add_parser(
        "export", help="choose expert, pi_1 and paper-strength checkpoints; measure; write cards"
    )
    zoo_export.add_argument("env", help="split name")
    zoo_export.add_argument(
        "--run", type=Path, action="append", help="training run folder (repeat for several seeds)"
    )
    zoo_export.add_argument("--into", type=Path, help="zoo folder (default: the package's)")
    zoo_export.add_argument("--episodes", type=_positive_int, default=50)
    zoo_export.set_defaults(func=_cmd_zoo_export)
    zoo_list = zoo_commands.add_parser("list", help="the shipped policies' cards")
    zoo_list.add_argument("--markdown", action="store_true", help="as a markdown table")
    zoo_list.set_defaults(func=_cmd_zoo_list)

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

    sweep = commands.add_parser(
        "sweep",
        help="a grid of runs (envs x methods x budgets x demos x seeds): parallel, resumable",
    )
    from hoil.experiments.presets import PRESETS, SCALES

    sweep.add_argument("--preset", choices=PRESETS, help="one of the paper's experiments")
    sweep.add_argument("--scale", choices=SCALES, help="of the preset (default: smoke)")
    sweep.add_argument("--config", type=Path, help="grid file (.json or .toml; keys as the flags)")
    axes = (
        ("envs", "split names"),
        ("methods", "method names"),
        ("budget-ratios", "queries per env step ('inf')"),
        ("demos", "numbers of expert trajectories"),
        ("seeds", "run seeds"),
    )
    for flag, what in axes:
        sweep.add_argument(f"--{flag}", nargs="+", metavar="V", help=f"{what} (or comma-separated)")
    sweep.add_argument("--steps", type=_positive_int, help="env steps per run")
    sweep.add_argument("--atari-steps", type=_positive_int, help="env steps of Atari runs")
    sweep.add_argument("--evolving", type=_positive_int, help="pi_1 trajectories")
    sweep.add_argument("--segment-steps", type=_positive_int)
    sweep.add_argument("--eval-episodes", type=_positive_int)
    sweep.add_argument("--n-envs", type=_positive_int)
    sweep.add_argument("--expert", help="expert, paper or a policy .npz")
    sweep.add_argument("--pi1", help="pi1, mixture:DELTA or a policy .npz")
    sweep.add_argument("--diagnostics", action="store_true", default=None,
                       help="log IWRE's H/O/N curves")  # fmt: skip
    sweep.add_argument("--out", type=Path, help="sweep folder (default: the cache's sweeps/)")
    sweep.add_argument("--workers", type=_positive_int, help="local workers (default: cores)")
    sweep.add_argument("--backend", choices=["local", "ray"], default="local")
    sweep.add_argument("--address", help="Ray cluster address (default: start a local Ray)")
    sweep.add_argument("--cpus-per-task", type=_positive_int, default=1,
                       help="Ray num_cpus (and torch threads) per cell")  # fmt: skip
    sweep.add_argument("--dry-run", action="store_true", help="list the cells, run nothing")
    sweep.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                       help="progress bar (default: when stderr is a terminal)")  # fmt: skip
    sweep.set_defaults(func=_cmd_sweep)

    report = commands.add_parser(
        "report", help="a sweep's figures, report.md and IQM table with bootstrap CIs"
    )
    report.add_argument("sweep_dir", type=Path, help="a sweep folder (or any folder of runs)")
    report.add_argument("--out", type=Path, help="folder for the report (default: sweep_dir)")
    report.add_argument("--reps", type=_reps, default=10_000,
                        help="bootstrap resamples of the confidence intervals")  # fmt: skip
    report.set_defaults(func=_cmd_report)

    data = commands.add_parser("data", help="expert demonstrations and evolving data")
    data_commands = data.add_subparsers(
        dest="data_command", required=True, parser_class=_OneLineParser
    )
    make = data_commands.add_parser(
        "make", help="generate (or verify) the demonstrations and the evolving data"
    )
    make.add_argument("env", help="split name")
    make.add_argument("--seed", type=_seed, default=0)
    make.add_argument(
        "--demos",
        type=_int_at_least(0, "non-negative"),
        default=20,
        help="expert trajectories (O_E and actions)",
    )
    make.add_argument(
        "--evolving",
        type=_int_at_least(0, "non-negative"),
        default=20,
        help="pi_1 trajectories (both views and actions)",
    )
    make.add_argument("--expert", type=_name, default="expert",
                      help="expert, paper or a policy .npz")  # fmt: skip
    make.add_argument("--pi1", type=_name, default="pi1",
                      help="pi1, mixture:DELTA or a policy .npz")  # fmt: skip
    make.add_argument("--max-episode-steps", type=_positive_int, default=None)
    make.add_argument(
        "--cache",
        type=Path,
        default=None,
        help="cache folder (default: $HOIL_CACHE or ~/.cache/hoil)",
    )
    make.add_argument("--force", action="store_true", help="regenerate even if present")
    make.set_defaults(func=_cmd_data_make)
    return parser


def _version() -> str:
    from hoil import __version__

    return f"hoil {__version__}"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hoil`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except HoilError as err:
        print(f"hoil: error: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # e.g. an output path that is a folder
        print(
            f"hoil: error: {err.strerror or err}: {err.filename or ''}".rstrip(": "),
            file=sys.stderr,
        )
        return 1
    except KeyboardInterrupt:
        print("hoil: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
