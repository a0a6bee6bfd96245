"""``hoil demo``: a random learner in the two-view env, querying the oracle at
random under the budget (the whole loop in seconds, no training).

    hoil demo [--split Hopper] [--budget-ratio 0.25] ...
"""

from __future__ import annotations

import argparse
import json

from hoil.cli.parsing import _positive_int, _seed


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``hoil demo`` to ``commands``."""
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
