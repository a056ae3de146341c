"""Errors raised by formctl.

The matrix and solver errors come from :mod:`solvers.exceptions` (the lower
layer) so that one ``except`` catches them wherever they were raised.
"""

from __future__ import annotations

from solvers.exceptions import (
    DefinitenessError,
    DimensionError,
    FormctlError,
    NonFiniteError,
    SolverError,
)

__all__ = [
    "DefinitenessError",
    "DimensionError",
    "FormctlError",
    "NonFiniteError",
    "SolverError",
    "TopologyError",
]


class TopologyError(FormctlError, ValueError):
    """A communication graph is malformed or leaves a follower unreachable."""
