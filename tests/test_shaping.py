"""The zoo's training-reward shaping: Kangaroo's climb bonus, on the real game."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hoil.errors import HoilError
from hoil.zoo.recipes import recipe_for
from hoil.zoo.shaping import CLIMB_RAM, ClimbBonus

RIGHT, UP = 3, 2
LADDER_X = 114
"""Kangaroo's first ladder (level 0): the player's RAM x there, walking right from the start."""


def _kangaroo(bonus: float = 50.0, approach: float = 0.0) -> ClimbBonus:
    import ale_py

    gym.register_envs(ale_py)
    # no sticky actions: the scripted walk below reaches the ladder at the same step
    raw = gym.make("ALE/Kangaroo-v5", repeat_action_probability=0.0)
    return ClimbBonus(raw, "Kangaroo", bonus, approach)


def _walk_and_climb(
    env: ClimbBonus, steps: int
) -> tuple[list[float], list[int], list[int], list[int]]:
    """Walk right to the ladder, then hold UP: the shaped rewards, and the player's
    row, lives and x after each step."""
    env.reset(seed=0)
    ale = env.unwrapped.ale  # type: ignore[attr-defined]
    shaped, rows, lives, columns = [], [], [], []
    for _ in range(steps):
        action = RIGHT if int(ale.getRAM()[17]) < LADDER_X else UP
        _, reward, terminated, truncated, _ = env.step(action)
        shaped.append(float(reward))
        rows.append(int(ale.getRAM()[16]))
        lives.append(int(ale.lives()))
        columns.append(int(ale.getRAM()[17]))
        if terminated or truncated:
            break
    return shaped, rows, lives, columns


def test_climbing_a_ladder_earns_the_bonus_once_per_row_and_again_in_the_next_life() -> None:
    env = _kangaroo(bonus=50.0)
    shaped, rows, lives, _ = _walk_and_climb(env, 400)
    rows_arr, lives_arr = np.array(rows), np.array(lives)
    first_life = lives_arr == lives_arr[0]
    assert rows_arr[first_life].min() <= 11  # the second floor (rows 10-11)
    assert lives_arr.min() < lives_arr[0]  # it died up there and climbed again
    # the game pays nothing on this walk: every reward is the bonus
    bonus_first = sum(r for r, f in zip(shaped, first_life, strict=True) if f)
    bonus_after = sum(r for r, f in zip(shaped, first_life, strict=True) if not f)
    start = CLIMB_RAM["Kangaroo"].start_row
    assert bonus_first == 50.0 * (start - rows_arr[first_life].min())
    assert bonus_after == 50.0 * (start - rows_arr[~first_life].min()) > 0
    walking = np.flatnonzero(rows_arr < 18)[0]  # the first step off the ground floor
    assert sum(shaped[:walking]) == 0.0


def test_the_way_to_the_ladder_earns_the_approach_bonus_once_per_unit() -> None:
    env = _kangaroo(bonus=50.0, approach=2.0)
    shaped, rows, _, columns = _walk_and_climb(env, 130)
    start_x, ladder_x = 8, CLIMB_RAM["Kangaroo"].ladders[0][1]
    walking = np.flatnonzero(np.array(rows) < 18)[0]  # at the ladder, climbing
    closest = min(abs(x - ladder_x) for x in columns[:walking])
    assert closest <= 1  # it walked to the ladder
    assert sum(shaped[:walking]) == 2.0 * (ladder_x - start_x - closest)
    # walking away and back again earns nothing more: the bonus pays records
    env.reset(seed=0)
    ale = env.unwrapped.ale  # type: ignore[attr-defined]
    earned, columns = [], []
    for action in [RIGHT] * 80 + [4] * 40 + [RIGHT] * 40:  # 4: LEFT
        earned.append(float(env.step(action)[1]))
        columns.append(int(ale.getRAM()[17]))
    back = 80 + int(np.argmin(columns[80:120]))  # where it turned right again
    assert columns[back] < columns[79] < ladder_x  # it walked back, not to the ladder
    assert sum(earned) == 2.0 * (max(columns) - start_x)
    assert sum(earned[back:]) == 2.0 * (max(columns) - columns[79])  # only the new ground


def test_a_jumping_random_player_on_the_ground_floor_earns_nothing() -> None:
    env = _kangaroo()
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    total, highest = 0.0, 99
    raw = gym.make("ALE/Kangaroo-v5", repeat_action_probability=0.0)
    raw.reset(seed=1)
    for _ in range(500):
        action = int(rng.integers(18))
        _, shaped, terminated, truncated, _ = env.step(action)
        _, game, *_ = raw.step(action)
        total += float(shaped) - float(game)
        highest = min(highest, int(env.unwrapped.ale.getRAM()[16]))  # type: ignore[attr-defined]
        if terminated or truncated:
            break
    assert highest >= CLIMB_RAM["Kangaroo"].start_row  # it jumped (16) but never climbed
    assert total == 0.0


def test_the_climb_recipe_and_bad_settings() -> None:
    recipe = recipe_for("Kangaroo", "climb").to_dict()
    assert recipe["climb_bonus"] == 50.0 and recipe["ladder_bonus"] == 2.0
    assert recipe["episodic_life"] is True
    assert recipe["acts_on"] == "learner"
    assert "climb_bonus" not in recipe_for("Kangaroo").to_dict()  # old cards read the same
    with pytest.raises(HoilError, match="no 'climb' recipe for 'Qbert'"):
        recipe_for("Qbert", "climb")
    import ale_py

    gym.register_envs(ale_py)
    qbert = gym.make("ALE/Qbert-v5")
    with pytest.raises(HoilError, match="no climb bonus for 'Qbert'"):
        ClimbBonus(qbert, "Qbert", 50.0)
    with pytest.raises(HoilError, match="must be positive"):
        ClimbBonus(qbert, "Kangaroo", 0.0)
    with pytest.raises(HoilError, match="not negative"):
        ClimbBonus(qbert, "Kangaroo", 50.0, -1.0)
