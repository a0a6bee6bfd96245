"""An ablation side by side: each change turned off (or on) alone, against the defaults.

    python benchmarks/ablation.py --name ablation-hopper-300k \\
        --default sweeps/hopper-300k \\
        --off reward=sweeps/hopper-300k-paper-reward \\
        --off normalizer_from_pi1=sweeps/ablation-normalizer-from-pi1 ...
    python benchmarks/ablation.py --name warm-start-hopper-512k --step 512000 \\
        --default sweeps/hopper-1M --on warm_start=sweeps/warmstart-512k

Each folder is a sweep folder (``hoil sweep --out``) or its archive, and ``--default``
takes several (a grid archived in parts); the runs are matched by
(env, method, budget, demos, seed). For every method and every ablation, the
table gives the final normalised return, its mean over the second half of the
run's evaluations (one final point of 10 episodes is noisy), episode length, x
or target distance (the columns the runs logged) and expert-action error beside
the defaults' (one row per ablation, the change in final normalised return as a
difference), then each setting's means over seeds.
``--step N`` compares the rows at env step N (a longer default run's evaluation at
the step where a shorter ablation ended: segments repeat exactly) instead of the
final rows. Writes ``benchmarks/results/<name>/README.md``
with the command, the runs' hoil revisions, the machine and the date.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

from hoil.experiments.fidelity import stands_still
from hoil.experiments.results.collect import RunResult, collect_runs
from hoil.experiments.results.tables import standing_count
from hoil.io import atomic_write_text
from hoil.versions import runtime

SECOND_HALF = "second_half/normalised"
"""A row's key for the mean normalised return over the run's later half of evaluations."""
COLUMNS = (
    ("eval/normalised", "normalised", ".3f"),
    (SECOND_HALF, "second half", ".3f"),
    ("eval/length_mean", "length", ".0f"),
    ("eval/forward_distance", "x (m)", ".2f"),
    ("eval/target_distance", "target (m)", ".3f"),
    ("eval/expert_action_error", "action error", ".3f"),
)


def _runs(*folders: Path) -> dict[tuple, RunResult]:
    """The finished runs of ``folders`` by (env, method, budget, demos, seed); a cell
    found twice is an error (which of the two would the table show?)."""
    runs: dict[tuple, RunResult] = {}
    for folder in folders:
        for run in collect_runs(folder):
            key = (*run.cell, run.config["seed"])
            if key in runs:
                raise SystemExit(f"error: {key} is in both {runs[key].folder} and {run.folder}")
            runs[key] = run
    return runs


def _row(run: RunResult | None, step: int | None) -> dict[str, float] | None:
    """The run's final row, or its row at env step ``step`` (``None`` if it has none),
    with :data:`SECOND_HALF`: the mean normalised return of the later half of the
    evaluations up to that row (the later 10 of 20)."""
    if run is None:
        return None
    rows = [r for r in run.rows if "eval/normalised" in r]
    if step is not None:
        rows = [r for r in rows if r.get("step", 0) <= step]
        if not rows or rows[-1].get("step") != step:
            return None
    if not rows:
        return None
    later = [r["eval/normalised"] for r in rows[len(rows) // 2 :]]
    return {**rows[-1], SECOND_HALF: sum(later) / len(later)}


def _cell(row: dict[str, float] | None, key: str, spec: str) -> str:
    if row is None or key not in row:
        return "-"
    return format(row[key], spec)


def _standing(env: str, rows: list[dict[str, float]]) -> str:
    """How many of ``rows`` stand still (:func:`stands_still`: long, and nowhere)."""
    return standing_count(
        [stands_still(env, r.get("eval/length_mean"), r.get("eval/forward_distance")) for r in rows]
    )


def _means(rows: list[dict[str, float]], columns: list[tuple[str, str, str]]) -> str:
    cells = []
    for key, _, spec in columns:
        values = [row[key] for row in rows if key in row]
        cells.append(format(sum(values) / len(values), spec) if values else "-")
    return " | ".join(cells)


def table(
    defaults: list[Path], ablations: list[tuple[str, Path]], step: int | None = None
) -> tuple[str, set[str]]:
    """The markdown tables (per seed, then means over seeds) and the runs' hoil revisions;
    ``defaults``: the folders of the defaults' runs (a grid archived in several parts)."""
    base = _runs(*defaults)
    offs = [(name, _runs(folder)) for name, folder in ablations]
    logged = {k for runs in (base, *(r for _, r in offs)) for run in runs.values()
              for row in run.rows for k in row}  # fmt: skip
    columns = [c for c in COLUMNS if c[0] in logged or c[0] == SECOND_HALF]
    header = "| method | seed | setting | " + " | ".join(c for _, c, _ in columns) + " | change |"
    lines = [header, "|" + " --- |" * (len(columns) + 4)]
    revisions: set[str] = set()
    pooled: dict[tuple[str, str], list[dict[str, float]]] = {}
    envs: dict[str, str] = {}
    changes: dict[tuple[str, str], list[float]] = {}
    methods = sorted({key for _, runs in offs for key in runs} & set(base))
    for key in methods:
        method, seed = key[1], key[4]
        envs[method] = key[0]
        reference = _row(base[key], step)
        if reference is None:
            continue
        revisions.add(base[key].revision or "?")
        pooled.setdefault((method, "defaults"), []).append(reference)
        values = " | ".join(_cell(reference, k, spec) for k, _, spec in columns)
        lines.append(f"| {method} | {seed} | defaults | {values} | |")
        for name, runs in offs:
            row = _row(runs.get(key), step)
            if row is None:
                continue
            revisions.add(runs[key].revision or "?")
            pooled.setdefault((method, name), []).append(row)
            values = " | ".join(_cell(row, k, spec) for k, _, spec in columns)
            change = row["eval/normalised"] - reference["eval/normalised"]
            changes.setdefault((method, name), []).append(change)
            lines.append(f"| {method} | {seed} | {name} | {values} | {change:+.3f} |")
    lines += ["", "Means over seeds (the change: in normalised return against the defaults' "
              "run of the same seed, its mean, and the seeds it raised):", "",
              "| method | setting | seeds | " + " | ".join(c for _, c, _ in columns)
              + " | stand still | change (mean) | seeds up |",
              "|" + " --- |" * (len(columns) + 6)]  # fmt: skip
    for (method, name), rows in sorted(pooled.items()):
        moved = changes.get((method, name))
        change = (f"{sum(moved) / len(moved):+.3f} | {sum(c > 0 for c in moved)} of {len(moved)}"
                  if moved else " | ")  # fmt: skip
        still = _standing(envs[method], rows)
        means = _means(rows, columns)
        lines.append(f"| {method} | {name} | {len(rows)} | {means} | {still} | {change} |")
    return "\n".join(lines) + "\n", revisions


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--name", required=True, help="benchmarks/results/<name>/")
    parser.add_argument("--default", type=Path, nargs="+", required=True,
                        help="the defaults' sweep folders (one or more)")  # fmt: skip
    parser.add_argument("--off", action="append", default=[], metavar="NAME=FOLDER",
                        help="the sweep folder of a change turned off (repeatable)")  # fmt: skip
    parser.add_argument("--on", action="append", default=[], metavar="NAME=FOLDER",
                        help="the sweep folder of a change turned on (repeatable)")  # fmt: skip
    parser.add_argument("--preface", type=Path, default=None,
                        help="a markdown file read into the README after its title "
                        "(what each setting is, what the table says)")  # fmt: skip
    parser.add_argument("--step", type=int, default=None,
                        help="compare the rows at this env step (default: final rows)")  # fmt: skip
    args = parser.parse_args(argv)
    ablations = []
    for flag, items in (("off", args.off), ("on", args.on)):
        for item in items:
            name, sep, folder = item.partition("=")
            if not sep:
                parser.error(f"--{flag} expects NAME=FOLDER, got {item!r}")
            ablations.append((f"{name} {flag}", Path(folder)))
    if not re.fullmatch(r"[A-Za-z0-9][-A-Za-z0-9_.]*", args.name):
        parser.error(f"--name is a folder name under benchmarks/results, got {args.name!r}")
    text, revisions = table(args.default, ablations, args.step)
    machine = runtime()
    out = Path(__file__).parent / "results" / args.name
    out.mkdir(parents=True, exist_ok=True)
    # no machine paths in what is committed: an absolute folder is named by its last two
    # parts (a relative one, from the checkout, is kept)
    words = argv if argv is not None else sys.argv[1:]
    command = "python benchmarks/ablation.py " + re.sub(
        r"(?<![^\s=])(/[^\s=/]+)+/([^\s=/]+/[^\s=/]+)", r"\2", " ".join(words)
    )
    preface = args.preface.read_text().strip() + "\n\n" if args.preface else ""
    report = (
        f"# {args.name}\n\n"
        + preface
        + (f"Rows at env step {args.step:,}.\n\n" if args.step is not None else "")
        + f"{text}\n"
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
