"""hoil in a few lines of Python, as SB3 is used: a method on a split, trained.

    import hoil

    run = hoil.train(env="Hopper", method="iwre", budget_ratio=0.25, steps=100_000)
    run.model.save("iwre-hopper")         # an SB3 PPO: PPO.load reads the file
    print(run.out, run.rows[-1]["eval/normalised"])

:func:`train` is ``hoil train`` without the command line: the same config tree
(:class:`~hoil.experiments.run.RunConfig`), checks, run folder and resume.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hoil.experiments.run import Run, RunConfig, default_run_folder
from hoil.experiments.run.protocols import protocol_settings


def train(
    env: str = "Hopper",
    method: str = "iwre",
    *,
    steps: int | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
    protocol: str = "default",
    log: Any = print,
    **settings: Any,
) -> Run:
    """Train ``method`` on the split ``env``; returns the finished :class:`Run`
    (``run.model``: the learner, an SB3 PPO; ``run.out``: its folder;
    ``run.rows``: one metrics row per segment).

    Args:
        steps: env steps (``schedule.steps``; default 1,000,000).
        out: the run folder (default: the cache's ``runs/<config name>``).
        resume: continue the run in ``out`` (a folder holding a run is refused
            without it, as by ``hoil train``).
        protocol: ``default`` or ``paper`` (the paper's experts, pi_1 and reward).
        settings: any other field of :class:`RunConfig`, groups as dicts:
            ``budget_ratio=0.1, seed=2, ppo={"learning_rate": 1e-4},
            method_options={"update_every": 1}``.
    """
    chosen: dict[str, Any] = {"env": env, "method": method, **settings}
    if steps is not None:
        chosen.setdefault("schedule", {})
        chosen["schedule"] = {**chosen["schedule"], "steps": steps}
    config = RunConfig().overridden(protocol_settings(protocol, method, env), "protocol")
    config = config.overridden(chosen, "hoil.train")
    run = Run(config, Path(out) if out is not None else default_run_folder(config), log, progress)
    run.train(resume=resume)
    return run
