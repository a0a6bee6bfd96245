"""``hoil eval``: a finished run's policy, evaluated again on the true env in the
learner view (with its saved normaliser), and optionally filmed.

    hoil eval RUN_DIR [--episodes N] [--video] [--no-deterministic]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hoil.cli.parsing import _positive_int, _threads


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``hoil eval`` to ``commands``."""
    evaluate = commands.add_parser(
        "eval", help="a run's final policy on the true env (learner view); --video films it"
    )
    evaluate.add_argument("run", type=Path, metavar="RUN_DIR", help="a run folder (hoil train)")
    evaluate.add_argument("--episodes", type=_positive_int, default=None,
                          help="episodes (default: the run's evaluation episodes)")  # fmt: skip
    evaluate.add_argument(
        "--deterministic",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="the policy's greedy action, --no-deterministic samples (default: as the "
        "run's evaluation: greedy on MuJoCo, sampled on Atari)",
    )
    evaluate.add_argument("--max-steps", type=_positive_int, default=None,
                          help="cap on an episode's steps (default: the run's)")  # fmt: skip
    evaluate.add_argument(
        "--video",
        action="store_true",
        help="film the first episode into RUN_DIR/video/ (needs the video extra)",
    )
    evaluate.add_argument("--threads", type=_threads, default=1, help="torch threads")
    evaluate.set_defaults(func=_cmd_eval)


def _cmd_eval(args: argparse.Namespace) -> None:
    import torch

    from hoil.experiments.evaluation import evaluate_saved_run, load_saved_run, record_video

    torch.set_num_threads(args.threads)
    saved = load_saved_run(args.run)
    greedy = saved.greedy(args.deterministic)
    row = evaluate_saved_run(saved, args.episodes, greedy, args.max_steps)
    episodes = args.episodes or saved.config.evaluation.episodes
    mode = "deterministic" if greedy else "sampled"
    lines = [
        f"{saved.config.method} on {saved.config.to_dict()['env']} ({episodes} episodes, "
        f"{mode} actions, learner view, true reward):",
        f"  return              {row['eval/return_mean']:.1f} +- {row['eval/return_std']:.1f}",
    ]
    if "eval/normalised" in row:
        lines.append(f"  normalised          {row['eval/normalised']:.3f} (random 0, expert 1)")
    lines.append(f"  length              {row['eval/length_mean']:.1f} steps")
    if "eval/forward_distance" in row:
        lines.append(f"  forward distance    {row['eval/forward_distance']:.2f} m")
    if "eval/target_distance" in row:
        lines.append(f"  target distance     {row['eval/target_distance']:.3f} m (at the end)")
    lines.append(f"  expert-action error {row['eval/expert_action_error']:.3f}")
    if args.video:
        path = record_video(saved, args.run / "video", greedy, args.max_steps)
        lines.append(f"video: {path}")
    print("\n".join(lines))
