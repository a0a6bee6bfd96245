"""Methods by name, for configs and the command line."""

from __future__ import annotations

from collections.abc import Callable

from hoil.algorithms.core import Method
from hoil.algorithms.gail import GAIL
from hoil.algorithms.iw import IW
from hoil.algorithms.ppo_l import PPOL
from hoil.algorithms.rand import GAILRand, IWRand
from hoil.errors import HoilError

METHODS: dict[str, Callable[[], Method]] = {
    GAIL.name: GAIL,
    IW.name: IW,
    GAILRand.name: GAILRand,
    IWRand.name: IWRand,
    PPOL.name: PPOL,
}


def make_method(name: str) -> Method:
    """A fresh method object; one-line error for an unknown name."""
    try:
        return METHODS[name]()
    except KeyError:
        raise HoilError(f"unknown method {name!r}; known: {', '.join(sorted(METHODS))}") from None
