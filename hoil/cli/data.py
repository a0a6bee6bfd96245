"""``hoil data make``: generate (or verify) a split's expert demonstrations (O_E
and actions) and its evolving data (pi_1's trajectories, both views and actions)
in the cache, as Minari datasets whose ids it prints.

    hoil data make ENV [--seed 0] [--demos 20] [--evolving 20] [--cache DIR] [--force]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hoil.cli.parsing import _int_at_least, _name, _OneLineParser, _positive_int, _seed
from hoil.errors import HoilError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``hoil data`` and its subcommand ``make`` to ``commands``."""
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
                      help="pi1, paper-pi1, mixture:DELTA or a policy .npz")  # fmt: skip
    make.add_argument("--max-episode-steps", type=_positive_int, default=None)
    make.add_argument("--sampled", action="store_true",
                      help="sampled actions, not the policies' deterministic ones")  # fmt: skip
    make.add_argument(
        "--cache",
        type=Path,
        default=None,
        help="cache folder (default: $HOIL_CACHE or ~/.cache/hoil)",
    )
    make.add_argument("--force", action="store_true", help="regenerate even if present")
    make.set_defaults(func=_cmd_data_make)


def _cmd_data_make(args: argparse.Namespace) -> None:
    from hoil.data.datasets import DatasetSpec, make_dataset, open_dataset, resolve_policy
    from hoil.splits import load_split

    split = load_split(args.env)
    wanted = (("demos", args.demos, args.expert), ("evolving", args.evolving, args.pi1))
    specs = [
        DatasetSpec(split.name, kind, n, args.seed, policy, args.max_episode_steps, args.sampled)
        for kind, n, policy in wanted
        if n > 0
    ]
    if not specs:
        raise HoilError("nothing to make: --demos and --evolving are both 0")
    for spec in specs:  # every policy checked before any dataset is written
        resolve_policy(split, spec.policy, spec.sampled)
    for spec in specs:
        folder = spec.folder(args.cache)
        if args.force or not folder.exists():
            print(f"making {spec.minari_id()}: {spec.n_episodes} episodes of {spec.policy} on "
                  f"{split.name} ...", flush=True)  # fmt: skip
            make_dataset(spec, args.cache)
        else:
            print(f"checking {spec.minari_id()} (found) ...", flush=True)
        _, manifest, _ = open_dataset(spec, args.cache, generate=False)
        returns = manifest["returns"]
        print(
            f"{folder}: {spec.kind}, {len(returns)} episodes, {manifest['steps']} steps, "
            f"return {sum(returns) / len(returns):.1f} (policy {manifest['policy']['description']})"
            f"; Minari id {spec.minari_id()}"
        )
    _print_minari_hint(args.cache)


def _print_minari_hint(cache: Path | None) -> None:
    """How to reach the datasets from Minari, and (on stderr) that a folder of the
    layout before Minari ids is dead weight: hoil no longer reads it."""
    from hoil.paths import cache_dir, datasets_dir

    print(
        f"Minari: MINARI_DATASETS_PATH={datasets_dir(cache)} lets minari.load_dataset(ID) "
        "load these and minari.list_local_datasets() list them"
    )
    old = (cache or cache_dir()) / "datasets"
    if old.is_dir():
        print(
            f"note: {old} holds datasets of hoil's layout before Minari ids, which hoil "
            "no longer reads; delete it",
            file=sys.stderr,
        )
