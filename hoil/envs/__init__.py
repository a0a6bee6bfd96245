"""One environment, two views: the learner's env, the paired env and single-view envs."""

from hoil.envs.registration import register_envs, view_env_id
from hoil.envs.two_view import TwoViewVecEnv, make_two_view_vec_env, paired_env_factory
from hoil.envs.views import (
    DEFAULT_INFO_KEYS,
    AtariPairedViews,
    IndexPairedViews,
    SingleView,
    make_paired_env,
    make_view_env,
)

register_envs()

__all__ = [
    "DEFAULT_INFO_KEYS",
    "AtariPairedViews",
    "IndexPairedViews",
    "SingleView",
    "TwoViewVecEnv",
    "make_paired_env",
    "make_two_view_vec_env",
    "make_view_env",
    "paired_env_factory",
    "register_envs",
    "view_env_id",
]
