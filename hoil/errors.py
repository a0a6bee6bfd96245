"""Exceptions that hoil raises for bad input.

Every error a user can cause derives from :class:`HoilError`; the CLI prints its
message as one line and exits non-zero. Messages name the offending file and
field so that they are actionable without a traceback.
"""


class HoilError(Exception):
    """Base class of every user-facing hoil error."""


class SplitError(HoilError, ValueError):
    """A split file or split definition is malformed or does not fit its env."""


class EnvVersionError(HoilError):
    """An environment or library version does not match what a split expects."""


class BudgetError(HoilError, ValueError):
    """A query budget is malformed (negative, NaN, non-numeric)."""


class BudgetExceededError(HoilError):
    """A query asked the oracle for more new samples than the budget allows now."""


class UnknownSampleError(HoilError, KeyError):
    """A query named a sample key that the oracle never issued or no longer retains."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it one plain line
        return str(self.args[0]) if self.args else "unknown sample"


class OracleStateError(HoilError):
    """An oracle checkpoint is unreadable or inconsistent, or a restore would roll one back."""


class OptionError(HoilError, ValueError):
    """A method option is unknown, of the wrong type, or out of its range."""
