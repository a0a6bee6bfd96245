"""Training-reward shaping of the zoo's expert recipes (never of a HOIL learner).

An expert is a demonstrator: how it was trained is free, what it is worth is its
true game score, which its card measures on whole games without any shaping.
Kangaroo is the case here. PPO on its RAM (default and ``episodic-life`` recipes,
up to 3.6M steps) and on its pixels (4.6M steps) stays on the ground floor, where
punching monkeys and the level's timer cap a game at about 1,800: the greedy
pixel policy scored exactly 1,800 in 8 of 8 games. Climbing the ladders is what
scores more (the upper floors' fruit and monkeys, the bonus for reaching the joey),
and no recipe found it by itself.

:class:`ClimbBonus` pays for the climb: a bonus for each RAM row of height the
player reaches above the highest it had reached in its life, counted from just
above a jump's apex so that jumping on the ground floor earns nothing. The bonus
of a life is bounded (the screen's height times the bonus), so it cannot be farmed;
it resets with each life and each level.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym

from hoil.errors import HoilError


@dataclass(frozen=True)
class ClimbRam:
    """Where a game keeps its player's height, and from where the bonus counts."""

    row: int
    """RAM address of the player's row: screen y / 8, smaller is higher (Kangaroo:
    16; standing on the ground floor 18, a jump's apex 16, the second floor 10-11)."""
    start_row: int
    """Rows below this one (higher on screen) earn the bonus; a jump from the
    ground floor reaches it but not beyond."""
    level: int
    """RAM address of the level (a new level puts the player back at the bottom)."""


CLIMB_RAM: dict[str, ClimbRam] = {"Kangaroo": ClimbRam(row=16, start_row=16, level=36)}
"""The games :class:`ClimbBonus` knows: the addresses of OCAtari's Kangaroo
object extraction (player y ``ram[16] * 8 + 5``, level ``ram[36]``), checked here
by walking to the first ladder and climbing it (rows 18 to 10)."""


class ClimbBonus(gym.Wrapper):
    """Adds ``bonus`` to the reward for each row the player climbs above the highest
    row it reached since its life (or level) began, rows above ``start_row`` only.

    Wrap it outside :class:`~stable_baselines3.common.monitor.Monitor` (so that the
    logged episode returns are the game's) and inside SB3's ``EpisodicLifeEnv``.
    Reads the emulator's RAM and lives; the observation is left as it is.
    """

    def __init__(self, env: gym.Env, family: str, bonus: float) -> None:
        super().__init__(env)
        if family not in CLIMB_RAM:
            raise HoilError(f"no climb bonus for {family!r}: known {', '.join(sorted(CLIMB_RAM))}")
        if not bonus > 0:
            raise HoilError(f"the climb bonus must be positive, got {bonus}")
        self.ram = CLIMB_RAM[family]
        self.bonus = float(bonus)
        self._highest = self.ram.start_row
        self._lives = 0
        self._level = 0

    def _state(self) -> tuple[int, int, int]:
        ale = self.env.unwrapped.ale  # type: ignore[attr-defined]
        ram = ale.getRAM()
        return int(ram[self.ram.row]), int(ram[self.ram.level]), int(ale.lives())

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        _, self._level, self._lives = self._state()
        self._highest = self.ram.start_row
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        row, level, lives = self._state()
        if lives < self._lives or level != self._level:  # back at the bottom
            self._highest = self.ram.start_row
        self._lives, self._level = lives, level
        climbed = max(0, self._highest - row)
        if climbed:
            self._highest = row
        return obs, float(reward) + self.bonus * climbed, terminated, truncated, info
