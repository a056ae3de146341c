"""QP backends behind one interface (see issue 3).

This package knows nothing of quadrotors: it validates and solves parametric
quadratic programs.  For now it holds the shared exception tree and the
argument validators used by :mod:`formctl`.
"""

from .exceptions import DefinitenessError, DimensionError, NonFiniteError, SolverError

__all__ = ["DefinitenessError", "DimensionError", "NonFiniteError", "SolverError"]
