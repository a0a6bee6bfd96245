"""What a Kangaroo policy does: its score, game length and the highest floor it reaches.

    python benchmarks/kangaroo_floors.py RUN/candidates/step_2900992.npz ... --games 8

A Kangaroo score says little by itself: PPO's ground-floor policies punch monkeys
until the level's timer takes each life (the pixel recipe's greedy policy: 1,800
in each of 8 games), and the climb to the joey is what the paper's experts do.
Each candidate plays ``--games`` whole games (sticky actions, as the cards'
evaluations; actions sampled as the Atari cards sample them), and each game's
highest floor is read from the player's RAM row (:data:`hoil.zoo.shaping.CLIMB_RAM`:
row 16 or more the ground floor, 7-13 the second, under 7 the third and the top).
The table goes to ``--out`` with the command, revision, machine and date.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

FLOORS = ((14, "ground"), (7, "2nd"), (1, "3rd"), (-1, "top"))
"""The floor of a RAM row (the lowest row of each, bottom first)."""


def floor_of(row: int) -> str:
    return next(name for lowest, name in FLOORS if row >= lowest)


def play(path: Path, games: int, seed: int) -> list[tuple[float, int, int]]:
    """``(score, steps, highest row)`` of each game."""
    from hoil.zoo.acting import make_acting_env
    from hoil.zoo.policy import ZooPolicy
    from hoil.zoo.shaping import CLIMB_RAM

    row_address = CLIMB_RAM["Kangaroo"].row

    policy = ZooPolicy.load(path)
    env = make_acting_env("Kangaroo", policy.acts_on)
    rng = np.random.default_rng(seed)
    out = []
    for game in range(games):
        obs, _ = env.reset(seed=seed + game)
        score, steps, highest = 0.0, 0, 99
        done = False
        while not done and steps < 27_000:
            obs, reward, terminated, truncated, _ = env.step(policy.act(obs[None], rng)[0])
            score, steps = score + float(reward), steps + 1
            highest = min(highest, int(env.unwrapped.ale.getRAM()[row_address]))  # type: ignore[attr-defined]
            done = terminated or truncated
        out.append((score, steps, highest))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies", nargs="+", type=Path, help="policy files (.npz)")
    parser.add_argument("--games", type=int, default=8)
    parser.add_argument("--seed", type=int, default=2_000_000, help="the cards' eval seed")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" /
                        "kangaroo-floors.md")  # fmt: skip
    args = parser.parse_args()
    from hoil.versions import machine_line, revision

    code = revision()
    lines = [
        "# Kangaroo: score, game length and the highest floor reached",
        "",
        f"- command: `python benchmarks/kangaroo_floors.py {' '.join(sys.argv[1:])}`",
        f"- revision: {code[:12]}{'+dirty' if code.endswith('+dirty') else ''}",
        f"- machine: {machine_line()}",
        f"- date: {time.strftime('%Y-%m-%d %H:%M %Z')}, load {os.getloadavg()[0]:.1f}",
        f"- {args.games} games a policy, sticky actions, sampled actions, seeds from {args.seed}",
        "",
        "| policy | score mean | scores | steps mean | games per highest floor |",
        "| --- | --- | --- | --- | --- |",
    ]
    for path in args.policies:
        games = play(path, args.games, args.seed)
        scores = [g[0] for g in games]
        floors = [floor_of(g[2]) for g in games]
        counts = ", ".join(f"{name} {floors.count(name)}" for _, name in FLOORS if name in floors)
        name = f"{path.parent.parent.name}/{path.name}" if path.parent.name == "candidates" else (
            path.name
        )  # fmt: skip
        lines.append(
            f"| `{name}` | {np.mean(scores):.0f} | {', '.join(f'{s:.0f}' for s in scores)} "
            f"| {np.mean([g[1] for g in games]):.0f} | {counts} |"
        )
        print(lines[-1], flush=True)
    from hoil.io import atomic_write_text

    atomic_write_text(args.out, "\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
