"""``hoil splits``: the observation splits (which part of the observation the
expert sees, O_E, and which the learner sees, O_L).

    hoil splits list                      the built-in splits
    hoil splits show NAME                 sizes, indices and what each index means
    hoil splits export NAME [-o FILE]     a standalone split file (reuse it anywhere)
    hoil splits validate FILE [--check-env]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hoil.cli.parsing import _OneLineParser


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``hoil splits`` and its subcommands to ``commands``."""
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
