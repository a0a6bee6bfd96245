"""One run: a config in, a run folder out; killed at any point, it resumes to the same numbers.

A run is cut into *segments* of ``segment_steps`` env steps. Each segment starts
by resetting every sub-env from seeds derived from (run seed, segment index),
trains, evaluates the policy on the true env in the learner view, and ends
with a checkpoint. Because a segment's start state is fully determined by the
checkpoint (weights, optimisers, normaliser, oracle, method state, random
generators) and by fresh seeded resets, a run resumed from a checkpoint
continues exactly as the uninterrupted run did. The cost is an episode cut
every segment (bootstrapped like a time-out), the same in both.

Run folder::

    config.json       the resolved config, versions, command, the datasets it
                      learns from (``datasets``: id and digest of each), and
                      ``extended`` (each extension of the run to more steps) and
                      ``data_changed`` (each resume on other datasets)
    metrics.csv       one row per segment: step, evaluation, pi_2's entropy, oracle,
                      method numbers
    sb3/              SB3's logger output (progress.csv; TensorBoard if installed)
    checkpoint/       the latest complete checkpoint; state.json is written last
    policy.zip        the final policy (``stable_baselines3.PPO.load`` reads it)
    vecnormalize.pkl  its observation normaliser (``VecNormalize.load``)

A resume keeps every log whole: SB3's ``progress.csv`` is cut back to the rows of
the checkpoint it resumes (the rows a killed run wrote after it are dropped) and
appended to, and the logger's pending numbers, episode buffers and update count
are part of the checkpoint, so the resumed run's log equals the uninterrupted
run's row for row (but for the wall-time columns :data:`SB3_WALL_TIME`).

Nothing is written before everything is checked: the config, the data, the
learner, and on a resume the whole checkpoint (each file against its checksum
in ``state.json``) and the thread count. A refused command changes no file. A
folder without a checkpoint holds no run yet: a command with another config
starts afresh there (a run that failed before its first checkpoint does not
refuse the corrected command).

A finished (or started) run resumed with a larger ``schedule.steps`` is extended:
it goes on from its last checkpoint, and its config.json takes the new steps and
records the extension. Under a constant learning rate its numbers are those of a
run trained that long from the start; fewer steps than it has trained are refused.
"""

from hoil.experiments.run.config import (
    EVAL_SEED,
    DataConfig,
    EvaluationConfig,
    RunConfig,
    ScheduleConfig,
    check_ppo_config,
)
from hoil.experiments.run.logs import SB3_WALL_TIME
from hoil.experiments.run.run import Run, default_run_folder

__all__ = [
    "EVAL_SEED",
    "SB3_WALL_TIME",
    "DataConfig",
    "EvaluationConfig",
    "Run",
    "RunConfig",
    "ScheduleConfig",
    "check_ppo_config",
    "default_run_folder",
]
