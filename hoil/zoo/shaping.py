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
above a jump's apex so that jumping on the ground floor earns nothing, and (first
level) one for each unit of x it comes closer to its floor's ladder than before in
its life. Both pay records, so a life's bonus is bounded (the screen's height and
width times the bonuses) and cannot be farmed; they reset with each life and level.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym

from hoil.errors import HoilError


@dataclass(frozen=True)
class ClimbRam:
    """Where a game keeps its player's position, and where its ladders stand."""

    row: int
    """RAM address of the player's row: screen y / 8, smaller is higher (Kangaroo:
    16; standing on the ground floor 18, a jump's apex 16, the second floor 10-11)."""
    column: int
    """RAM address of the player's x (Kangaroo: 17; 8 at the start, bottom left)."""
    start_row: int
    """Rows below this one (higher on screen) earn the climb bonus; a jump from the
    ground floor reaches it but not beyond."""
    level: int
    """RAM address of the level (a new level puts the player back at the bottom)."""
    ladders: tuple[tuple[int, int], ...]
    """The first level's ladders, bottom floor first: ``(lowest row of the floor,
    the ladder's x)``; a player at ``row`` is on the first floor whose lowest row is
    at most ``row``."""


CLIMB_RAM: dict[str, ClimbRam] = {
    "Kangaroo": ClimbRam(
        row=16, column=17, start_row=16, level=36, ladders=((14, 114), (7, 6), (-1, 114))
    )
}
"""The games :class:`ClimbBonus` knows: the addresses of OCAtari's Kangaroo
object extraction (player y ``ram[16] * 8 + 5``, x ``ram[17] + 15``, level
``ram[36]``) and its level-0 ladders (screen x 132, 20, 132), the first two checked here by
walking to them and climbing (rows 18 to 10 at x 114, 11 to 7 at x 4-8)."""


class ClimbBonus(gym.Wrapper):
    """Adds ``bonus`` to the reward for each row the player climbs above the highest
    row it reached since its life (or level) began, rows above ``start_row`` only;
    and, on the first level, ``approach`` for each unit of x it comes closer to its
    floor's ladder than it had come on that floor in its life.

    The approach bonus is what makes the climb findable: PPO's policy on the ground
    floor stays at the left wall (x under 40), 100 units from the first ladder, and a
    random walk does not cross that within a life. Both are records, so a life's
    bonus is bounded and walking back and forth earns nothing.
    Wrap it outside :class:`~stable_baselines3.common.monitor.Monitor` (so that the
    logged episode returns are the game's) and inside SB3's ``EpisodicLifeEnv``.
    Reads the emulator's RAM and lives; the observation is left as it is.
    """

    def __init__(self, env: gym.Env, family: str, bonus: float, approach: float = 0.0) -> None:
        super().__init__(env)
        if family not in CLIMB_RAM:
            raise HoilError(f"no climb bonus for {family!r}: known {', '.join(sorted(CLIMB_RAM))}")
        if not bonus > 0 or approach < 0:
            raise HoilError(
                f"the climb bonus must be positive and the approach bonus not negative, "
                f"got {bonus} and {approach}"
            )
        self.ram = CLIMB_RAM[family]
        self.bonus = float(bonus)
        self.approach = float(approach)
        self._restart(lives=0, level=0)

    def _restart(self, lives: int, level: int) -> None:
        """A new life or level: the player is back at the bottom, its records cleared."""
        self._lives, self._level = lives, level
        self._highest = self.ram.start_row
        self._closest: dict[int, int] = {}  # floor -> closest x distance to its ladder

    def _state(self) -> tuple[int, int, int, int]:
        ale = self.env.unwrapped.ale  # type: ignore[attr-defined]
        ram = ale.getRAM()
        r = self.ram
        return int(ram[r.row]), int(ram[r.column]), int(ram[r.level]), int(ale.lives())

    def _floor(self, row: int) -> int:
        return next(i for i, (lowest, _) in enumerate(self.ram.ladders) if row >= lowest)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        _, _, level, lives = self._state()
        self._restart(lives, level)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        row, column, level, lives = self._state()
        if lives < self._lives or level != self._level:  # back at the bottom
            self._restart(lives, level)
        self._lives = lives
        climbed = max(0, self._highest - row)
        self._highest = min(self._highest, row)
        approached = 0
        if self.approach and level == 0:
            floor = self._floor(row)
            distance = abs(column - self.ram.ladders[floor][1])
            closest = self._closest.setdefault(floor, distance)
            approached = max(0, closest - distance)
            self._closest[floor] = min(closest, distance)
        shaped = float(reward) + self.bonus * climbed + self.approach * approached
        return obs, shaped, terminated, truncated, info
