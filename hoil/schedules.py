"""Learning-rate schedules that pickle with an SB3 model (a lambda would not)."""

from __future__ import annotations


class LinearSchedule:
    """``initial * progress_remaining``: SB3's progress goes from 1 at the first step to
    0 at the last, so the rate decays linearly to 0 (the zoo's recipes, and the
    learner's ``ppo.learning_rate_schedule = "linear"``)."""

    def __init__(self, initial: float) -> None:
        self.initial = initial

    def __call__(self, progress_remaining: float) -> float:
        return self.initial * progress_remaining
