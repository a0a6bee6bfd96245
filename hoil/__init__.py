"""hoil: Heterogeneously Observable Imitation Learning.

The expert is recorded in one observation space (the expert view, O_E) and the
learner acts in another (the learner view, O_L). See ``README.md`` and
``shared/design/method.md`` for the method and its sign conventions.
"""

from hoil.errors import HoilError

__version__ = "0.1.0"

__all__ = ["HoilError", "__version__"]
