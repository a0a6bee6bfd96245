"""Imitation methods on SB3's PPO: the adversarial core and the methods built on it.

- :mod:`hoil.algorithms.rollout`: how a method's hook reaches PPO (zero env
  reward, relabelling rollout buffer, oracle keys of every transition).
- :mod:`hoil.algorithms.core`: :class:`~hoil.algorithms.core.Method`, the PPO
  settings, :func:`~hoil.algorithms.core.build_learner`.
- :mod:`hoil.algorithms.discriminator`, :mod:`hoil.algorithms.nets`: weighted-BCE
  discriminators on (observation, action).
- :mod:`hoil.algorithms.adversarial`: the adversarial loop; GAIL, IW, GAIL-Rand,
  IW-Rand, IWRE and homogeneous GAIL are presets of its config.
- :mod:`hoil.algorithms.paired` (TPIL, GAMA), :mod:`~hoil.algorithms.bc`,
  :mod:`~hoil.algorithms.lbc`, :mod:`~hoil.algorithms.ppo_l`: the other methods.
- :mod:`hoil.algorithms.registry`: every method by name, and its options.
"""
