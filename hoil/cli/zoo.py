"""``hoil zoo``: the experts and pi_1 policies, trained with their recipes,
exported as checkpoints with cards, and listed.

    hoil zoo train ENV [--seed 0] [--steps N] [--until STEP] [--out DIR]   train (resumable)
    hoil zoo export ENV --run DIR [--run DIR ...]           pick expert/pi_1/paper, write cards
    hoil zoo export-paper-pi1 ENV --run DIR                 add the paper protocol's pi_1
    hoil zoo references ENV [ENV ...]                       measure the stand-still references
    hoil zoo list                                           the shipped policies' cards
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hoil.cli.parsing import _OneLineParser, _positive_int, _seed, _threads, add_cache_flag
from hoil.zoo.recipes import PRECISIONS

PACKAGE = "package"
"""``--into package``: write into the installed package's zoo (what hoil ships)."""
_INTO_HELP = ("zoo folder to write the cards into (default: the cache's zoo/export; "
              "'package': the installed package's zoo, which hoil's runs read)")  # fmt: skip


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``hoil zoo`` and its subcommands to ``commands``."""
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
    zoo_train.add_argument("--until", type=_positive_int, metavar="STEP",
                           help="stop at the first checkpoint at or after STEP, keeping the "
                           "schedule of --steps (run again without it to go on)")  # fmt: skip
    zoo_train.add_argument("--out", type=Path, help="run folder (default: the cache's zoo/runs)")
    zoo_train.add_argument("--threads", type=_threads, default=1, help="torch threads")
    zoo_train.add_argument("--recipe", default="default",
                           help="which of the family's recipes: default, or (Atari) pixels (a "
                           "CNN on the pixel view) or episodic-life (RAM; a lost life ends "
                           "the training episode); Kangaroo also climb (episodic-life with "
                           "a training bonus for climbing)")  # fmt: skip
    zoo_train.add_argument("--precision", choices=PRECISIONS, default="float32",
                           help="the CNN's arithmetic: bfloat16 autocast trains the pixel "
                           "recipes 2-3x faster on a CPU with bfloat16 units")  # fmt: skip
    add_cache_flag(zoo_train)
    zoo_train.set_defaults(func=_cmd_zoo_train)
    zoo_export = zoo_commands.add_parser(
        "export", help="choose expert, pi_1 and paper-strength checkpoints; measure; write cards"
    )
    zoo_export.add_argument("env", help="split name")
    zoo_export.add_argument(
        "--run", type=Path, action="append", help="training run folder (repeat for several seeds)"
    )
    zoo_export.add_argument("--into", type=Path, help=_INTO_HELP)
    zoo_export.add_argument("--episodes", type=_positive_int, default=50)
    add_cache_flag(zoo_export)
    zoo_export.set_defaults(func=_cmd_zoo_export)
    zoo_paper = zoo_commands.add_parser(
        "export-paper-pi1",
        help="add to a card a pi_1 at 20-50%% of its paper-strength expert (the paper protocol)",
    )
    zoo_paper.add_argument("env", help="split name")
    zoo_paper.add_argument("--run", type=Path, action="append", required=True,
                           help="training run folder (repeatable)")  # fmt: skip
    zoo_paper.add_argument("--into", type=Path, help=_INTO_HELP)
    zoo_paper.add_argument("--episodes", type=_positive_int, default=50)
    zoo_paper.set_defaults(func=_cmd_zoo_export_paper_pi1)
    zoo_refs = zoo_commands.add_parser(
        "references", help="measure the stand-still reference of cards and write it into them"
    )
    zoo_refs.add_argument("envs", nargs="+", help="split names")
    zoo_refs.add_argument("--into", type=Path, help=_INTO_HELP)
    zoo_refs.set_defaults(func=_cmd_zoo_references)
    zoo_list = zoo_commands.add_parser("list", help="the shipped policies' cards")
    zoo_list.add_argument("--markdown", action="store_true", help="as a markdown table")
    zoo_list.set_defaults(func=_cmd_zoo_list)


def _cmd_zoo_train(args: argparse.Namespace) -> None:
    from hoil.paths import cache_dir
    from hoil.splits import load_split
    from hoil.zoo.recipes import recipe_for
    from hoil.zoo.train import TrainRun, run_folder_name, train

    split = load_split(args.env)
    recipe_for(split.family, args.recipe)  # an unknown recipe is refused before anything
    out = args.out or cache_dir() / "zoo" / "runs" / run_folder_name(
        split.name, args.seed, args.recipe
    )
    run = TrainRun(split=split.name, seed=args.seed, out_dir=out, total_steps=args.steps,
                   until_step=args.until, threads=args.threads, variant=args.recipe,
                   precision=args.precision)  # fmt: skip
    state = train(run)
    print(f"{out}: trained to {state['step']} steps; next: hoil zoo export {args.env} --run {out}")


def _cmd_zoo_export(args: argparse.Namespace) -> None:
    from hoil.paths import cache_dir
    from hoil.splits import load_split
    from hoil.zoo.export import export

    split = load_split(args.env)
    runs = args.run or [cache_dir() / "zoo" / "runs" / f"{split.name}-seed0"]
    into = _export_folder(args.into, [])
    export(split.name, runs, into=into, episodes=args.episodes)
    _where(into)


def _cmd_zoo_export_paper_pi1(args: argparse.Namespace) -> None:
    from hoil.zoo.export import export_paper_pi1

    into = _export_folder(args.into, [args.env])
    export_paper_pi1(args.env, args.run, into=into, episodes=args.episodes)
    _where(into)


def _export_folder(into: Path | None, updated: list[str]) -> Path | None:
    """The zoo folder an export writes into (``None``: the package's, only when asked
    with ``--into package``). The cards of ``updated`` (commands that add to a card)
    are first copied there from the package, which itself is left as it is."""
    import shutil

    from hoil.paths import cache_dir
    from hoil.splits import load_split
    from hoil.zoo.shipped import zoo_dir

    if into is not None and str(into) == PACKAGE:
        return None
    folder = into or cache_dir() / "zoo" / "export"
    for env in updated:
        name = load_split(env).name
        if not (folder / name / "card.json").exists() and (zoo_dir() / name).is_dir():
            shutil.copytree(zoo_dir() / name, folder / name, dirs_exist_ok=True)
    return folder


def _where(into: Path | None) -> None:
    if into is not None:
        print(f"written into {into} (not the package: --into {PACKAGE} ships it with hoil)")


def _cmd_zoo_references(args: argparse.Namespace) -> None:
    from hoil.zoo.references import add_references

    into = _export_folder(args.into, args.envs)
    for env in args.envs:
        card = add_references(env, into)
        still = card["references"]["stand_still"]
        gains = still["gains"]
        print(
            f"{card['split']}: stand still ({still['policy']}, kp {gains['kp']:g}, "
            f"kd {gains['kd']:g}): return {still['return_mean']:.1f} "
            f"({still['normalised']:.3f} normalised), length {still['length_mean']:.0f}"
            + (
                f", x {still['forward_distance_mean']:+.2f} m"
                if "forward_distance_mean" in still
                else ""
            )
            + (
                f", target {still['target_distance_mean']:.3f} m away at the end"
                if "target_distance_mean" in still
                else ""
            )
        )
    _where(into)


def _cmd_zoo_list(args: argparse.Namespace) -> None:
    from hoil.zoo.shipped import cards_table, zoo_dir

    if not args.markdown:
        print(f"zoo: {zoo_dir()}")
    print(cards_table(markdown=args.markdown))
