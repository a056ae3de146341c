"""Exception tree shared by :mod:`solvers` and :mod:`formctl`.

Every error the project raises on purpose derives from :class:`FormctlError`,
so one ``except FormctlError`` (the command line's) catches them all; each is
also a subclass of the built-in it refines (``ValueError``, ``RuntimeError``,
``ImportError``) so that ``except ValueError`` keeps working.  Messages name
the offending argument.
"""

from __future__ import annotations

__all__ = [
    "BackendNotAvailableError",
    "DefinitenessError",
    "DimensionError",
    "FormctlError",
    "NonFiniteError",
    "SolverError",
]


class FormctlError(Exception):
    """Root of every error formctl, solvers and sims raise on purpose."""


class DimensionError(FormctlError, ValueError):
    """An array has the wrong number of dimensions or the wrong shape."""


class DefinitenessError(FormctlError, ValueError):
    """A matrix is not symmetric, or not positive (semi)definite as required."""


class NonFiniteError(FormctlError, ValueError):
    """An array holds NaN or infinite values where finite ones are required."""


class SolverError(FormctlError, RuntimeError):
    """A numerical solver failed; the message carries its status."""


class BackendNotAvailableError(FormctlError, ImportError):
    """A QP backend was asked for that is unknown or not installed here."""
