"""Registry of backends: names, availability, construction.

Names:

- ``"analytic"``: closed-form unconstrained solution (always available).
- ``"osqp"``: OSQP used directly.
- ``"daqp"``: DAQP used directly (hot-started dual active set).
- ``"qpsolvers:<solver>"``: any solver qpsolvers finds installed.
- ``"casadi:<plugin>"``: CasADi's ``conic`` interface with that plugin.
- ``"casadi:opti"``: the QP written with ``casadi.Opti`` and solved by IPOPT.

Optional dependencies are imported only here and in the backend modules,
and only when a backend is asked for.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from typing import Any

import numpy as np

from .backend import Backend
from .exceptions import BackendNotAvailableError
from .problem import QP

__all__ = [
    "BackendNotAvailableError",
    "available",
    "check_settings",
    "is_available",
    "make",
    "register",
]

#: Family -> (module, class name, pip requirement for the error message).
_FAMILIES: dict[str, tuple[str, str, str]] = {
    "analytic": ("solvers.analytic_", "AnalyticBackend", ""),
    "osqp": ("solvers.osqp_", "OSQPBackend", "osqp"),
    "daqp": ("solvers.daqp_", "DaqpBackend", "daqp"),
    "qpsolvers": ("solvers.qpsolvers_", "QpsolversBackend", "qpsolvers[clarabel,daqp]"),
    "casadi": ("solvers.casadi_", "CasadiBackend", "casadi"),
}
_EXTRA: dict[str, Callable[..., Backend]] = {}


def register(name: str, factory: Callable[..., Backend]) -> None:
    """Register a user backend under ``name``.

    Parameters
    ----------
    name : str
        Registry name, non-empty; it shadows a built-in name.
    factory : callable
        ``factory(problem, **settings)`` returning a :class:`Backend`, usually
        the backend class itself.

    Raises
    ------
    TypeError
        If ``name`` is not a non-empty string.
    """
    if not isinstance(name, str) or not name:
        raise TypeError("name must be a non-empty string")
    _EXTRA[name] = factory


def _module_present(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


def available() -> list[str]:
    """Registry names of every backend usable on this machine.

    Returns
    -------
    list of str
        ``"analytic"``, the registered user backends, then the installed
        OSQP, DAQP, qpsolvers and CasADi backends, each family sorted.
    """
    names = ["analytic", *sorted(_EXTRA)]
    for family in ("osqp", "daqp", "qpsolvers", "casadi"):
        names += _family_names(family)
    return names


def is_available(name: str) -> bool:
    """Whether backend ``name`` is usable here: ``name in available()``, probing only
    its own family (the closed form, OSQP and DAQP import nothing to answer).

    Parameters
    ----------
    name : str
        A registry name; anything else is not available.

    Returns
    -------
    bool
        True if :func:`make` can build it here.

    Examples
    --------
    >>> is_available("analytic"), is_available("no-such-solver")
    (True, False)
    """
    if not isinstance(name, str):
        return False
    if name == "analytic" or name in _EXTRA:
        return True
    family = name.partition(":")[0]
    return family in _FAMILIES and name in _family_names(family)


def _family_names(family: str) -> list[str]:
    """The registry names of one family installed here (``[]`` if it is not)."""
    if not _module_present(family):
        return []
    if family in ("osqp", "daqp"):
        return [family]
    if family == "qpsolvers":
        return [f"qpsolvers:{s}" for s in _variants("solvers.qpsolvers_", "installed_solvers")]
    plugins = _variants("solvers.casadi_plugins", "installed_plugins")
    return [f"casadi:{p}" for p in plugins] + (["casadi:opti"] if plugins else [])


def _variants(module: str, lister: str) -> list[str]:
    # A family whose wrapper cannot be imported is simply not available.
    try:
        return list(getattr(importlib.import_module(module), lister)())
    except ImportError:
        return []


def make(
    name: str,
    problem: QP,
    **settings: Any,  # Any: each backend's settings have their own types
) -> Backend:
    """Build backend ``name`` for ``problem``.

    Parameters
    ----------
    name : str
        A registry name (module docstring, :func:`available`).
    problem : QP
        The problem whose structure ``(H, A)`` the backend is built for.
    **settings
        The backend's settings (its ``default_settings`` lists them).

    Returns
    -------
    Backend
        The backend, set up; call :meth:`Backend.solve` on it.

    Raises
    ------
    TypeError
        If ``name`` is not a string, or a setting is unknown or of the wrong type.
    BackendNotAvailableError
        If ``name`` is unknown or its package is missing; the message lists
        the installed backends and the pip requirement to get the missing one.
    """
    if not isinstance(name, str):
        raise TypeError(f"name must be a string, got {type(name).__name__}")
    if name in _EXTRA:
        return _EXTRA[name](problem, **settings)
    family, _, variant = name.partition(":")
    if family not in _FAMILIES or (family in ("qpsolvers", "casadi") and not variant):
        raise BackendNotAvailableError(
            f"unknown backend {name!r}; installed backends: {', '.join(available())}"
        )
    module_name, class_name, requirement = _FAMILIES[family]
    if family != "analytic" and not _module_present(family):
        raise BackendNotAvailableError(
            f"backend {name!r} needs the package {family!r}, which is not installed "
            f"(pip install {requirement!r}); installed backends: {', '.join(available())}"
        )
    cls = getattr(importlib.import_module(module_name), class_name)
    if variant:
        return cls(problem, variant=variant, **settings)
    return cls(problem, **settings)


def check_settings(name: str, settings: dict[str, Any] | None = None) -> None:
    """Check ``settings`` for backend ``name`` before there is a problem to solve.

    Builds the backend on a one-variable QP, which runs every check its
    construction runs (unknown names, types, the solver's own validation of
    the values), at a cost of milliseconds.  Scenario loaders and
    :class:`formctl.MPCSettings` call it so that a bad setting is reported
    when it is written, not when the first step is solved.

    Parameters
    ----------
    name : str
        A registry name.
    settings : dict, optional
        The settings, of the types the backend's defaults have (values of
        any type, hence ``dict[str, Any]``).

    Raises
    ------
    BackendNotAvailableError
        ``name`` is unknown or not installed.
    TypeError, ValueError
        A setting is unknown, of the wrong type, or refused by the solver;
        the message names it.

    Examples
    --------
    >>> check_settings("osqp", {"max_iter": 100})
    >>> check_settings("osqp", {"max_itr": 100})
    Traceback (most recent call last):
    ...
    TypeError: unknown setting(s) for backend 'osqp': max_itr; accepted: ...
    """
    make(name, QP(np.eye(1)), **dict(settings or {}))
