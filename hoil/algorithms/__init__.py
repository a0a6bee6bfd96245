"""Imitation methods on SB3's PPO: the adversarial core and the methods built on it.

- :mod:`hoil.algorithms.rollout`: how a method's hook reaches PPO (zero env
  reward, relabelling rollout buffer, oracle keys of every transition).
- :mod:`hoil.algorithms.core`: :class:`~hoil.algorithms.core.Method`, the PPO
  settings, :func:`~hoil.algorithms.core.build_learner`.
- :mod:`hoil.algorithms.discriminator`, :mod:`hoil.algorithms.nets`: weighted-BCE
  discriminators on (observation, action).
- one file per method: :mod:`~hoil.algorithms.gail`, :mod:`~hoil.algorithms.ppo_l`.
"""
