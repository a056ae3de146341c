"""QP backends behind one interface.

This package knows nothing of quadrotors: it validates and solves parametric
quadratic programs

.. math:: \\min_z \\tfrac12 z^T H z + q^T z \\quad \\text{s.t.}\\quad
          l \\le A z \\le u,\\; lb \\le z \\le ub

with the structure ``(H, A)`` fixed and the data ``(q, l, u, lb, ub)``
changing every step.  Backends are built by name through one registry::

    >>> import numpy as np, solvers
    >>> qp = solvers.QP(np.eye(2), [1.0, -1.0])
    >>> solvers.make("analytic", qp).solve().z
    array([-1.,  1.])
"""

from .backend import Backend, Outcome
from .exceptions import (
    BackendNotAvailableError,
    DefinitenessError,
    DimensionError,
    FormctlError,
    NonFiniteError,
    SolverError,
)
from .problem import QP
from .registry import available, check_settings, is_available, make, register
from .solution import QPSolution, Status

__all__ = [
    "QP",
    "Backend",
    "BackendNotAvailableError",
    "DefinitenessError",
    "DimensionError",
    "FormctlError",
    "NonFiniteError",
    "Outcome",
    "QPSolution",
    "SolverError",
    "Status",
    "available",
    "check_settings",
    "is_available",
    "make",
    "register",
]
