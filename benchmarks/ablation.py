"""An ablation side by side: each change turned off alone, against the defaults.

    python benchmarks/ablation.py --name ablation-hopper-300k \\
        --default sweeps/hopper-300k \\
        --off reward=sweeps/hopper-300k-paper-reward \\
        --off normalizer_from_pi1=sweeps/ablation-normalizer-from-pi1 ...

Each folder is a sweep folder (``hoil sweep --out``); the runs are matched by
(env, method, budget, demos, seed). For every method and every ablation, the
table gives the final normalised return, episode length, x distance and
expert-action error beside the defaults' (one row per ablation, the change in
normalised return as a difference). Writes ``benchmarks/results/<name>/README.md``
with the command, the runs' hoil revisions, the machine and the date.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

from hoil.experiments.results.collect import RunResult, collect_runs
from hoil.io import atomic_write_text
from hoil.versions import runtime

COLUMNS = (
    ("eval/normalised", "normalised", ".3f"),
    ("eval/length_mean", "length", ".0f"),
    ("eval/forward_distance", "x (m)", ".2f"),
    ("eval/expert_action_error", "action error", ".3f"),
)


def _runs(folder: Path) -> dict[tuple, RunResult]:
    return {(*r.cell, r.config["seed"]): r for r in collect_runs(folder)}


def _cell(run: RunResult | None, key: str, spec: str) -> str:
    if run is None or key not in run.rows[-1]:
        return "-"
    return format(run.rows[-1][key], spec)


def table(default: Path, ablations: list[tuple[str, Path]]) -> tuple[str, set[str]]:
    """The markdown table and the hoil revisions of the runs in it."""
    base = _runs(default)
    offs = [(name, _runs(folder)) for name, folder in ablations]
    header = "| method | seed | setting | " + " | ".join(c for _, c, _ in COLUMNS) + " | change |"
    lines = [header, "|" + " --- |" * (len(COLUMNS) + 4)]
    revisions: set[str] = set()
    methods = sorted({key for _, runs in offs for key in runs} & set(base))
    for key in methods:
        method, seed = key[1], key[4]
        reference = base[key]
        revisions.add(reference.revision or "?")
        values = " | ".join(_cell(reference, k, spec) for k, _, spec in COLUMNS)
        lines.append(f"| {method} | {seed} | defaults | {values} | |")
        for name, runs in offs:
            run = runs.get(key)
            if run is None:
                continue
            revisions.add(run.revision or "?")
            values = " | ".join(_cell(run, k, spec) for k, _, spec in COLUMNS)
            change = run.final() - reference.final()
            lines.append(f"| {method} | {seed} | {name} off | {values} | {change:+.3f} |")
    return "\n".join(lines) + "\n", revisions


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--name", required=True, help="benchmarks/results/<name>/")
    parser.add_argument("--default", type=Path, required=True, help="the defaults' sweep folder")
    parser.add_argument("--off", action="append", default=[], metavar="NAME=FOLDER",
                        help="an ablation's sweep folder (repeatable)")  # fmt: skip
    args = parser.parse_args(argv)
    ablations = []
    for item in args.off:
        name, sep, folder = item.partition("=")
        if not sep:
            parser.error(f"--off expects NAME=FOLDER, got {item!r}")
        ablations.append((name, Path(folder)))
    if not re.fullmatch(r"[A-Za-z0-9][-A-Za-z0-9_.]*", args.name):
        parser.error(f"--name is a folder name under benchmarks/results, got {args.name!r}")
    text, revisions = table(args.default, ablations)
    machine = runtime()
    out = Path(__file__).parent / "results" / args.name
    out.mkdir(parents=True, exist_ok=True)
    # no machine paths in what is committed: a folder is named by its last two parts
    words = argv if argv is not None else sys.argv[1:]
    command = "python benchmarks/ablation.py " + re.sub(
        r"(/[^\s=/]+)+/([^\s=/]+/[^\s=/]+)", r"\2", " ".join(words)
    )
    report = (
        f"# {args.name}\n\n{text}\n"
        f"- Command: `{command}`\n"
        f"- Runs' hoil revisions: {', '.join(sorted(revisions))}\n"
        f"- Machine: {machine['cpu']}, {machine['cpu_count']} cores, no GPU used; "
        f"date {time.strftime('%Y-%m-%d')}\n"
    )
    atomic_write_text(out / "README.md", report)
    print(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
