"""The zoo: experts, auxiliary policies pi_1 and paper-strength experts, trained here.

- :mod:`hoil.zoo.recipes`: how each family's expert is trained (SB3 PPO).
- :mod:`hoil.zoo.train`: resumable training runs with evaluated checkpoints.
- :mod:`hoil.zoo.export`: pick expert / pi_1 / paper-strength and write their cards.
- :mod:`hoil.zoo.shipped`: the policies shipped in the package and their cards.
"""
