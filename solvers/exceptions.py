"""Exception tree shared by :mod:`solvers` and :mod:`formctl`.

Every error a user can trigger with bad input is a subclass of a built-in
(``ValueError`` or ``TypeError``) so that ``except ValueError`` keeps working,
and carries a message that names the offending argument.
"""

from __future__ import annotations

__all__ = [
    "DefinitenessError",
    "DimensionError",
    "NonFiniteError",
    "SolverError",
]


class DimensionError(ValueError):
    """An array has the wrong number of dimensions or the wrong shape."""


class DefinitenessError(ValueError):
    """A matrix is not symmetric, or not positive (semi)definite as required."""


class NonFiniteError(ValueError):
    """An array holds NaN or infinite values where finite ones are required."""


class SolverError(RuntimeError):
    """A numerical solver failed; the message carries its status."""
