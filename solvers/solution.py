"""What every backend returns: one status vocabulary, timings, residuals, multipliers."""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .kkt import KKTResiduals, kkt_residuals
from .problem import QP

__all__ = ["QPSolution", "Status"]


class Status(enum.Enum):
    """Outcome of one solve, the same for every backend.

    Only :attr:`OPTIMAL` and :attr:`OPTIMAL_INACCURATE` carry a usable ``z``;
    see :attr:`QPSolution.found`.
    """

    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    MAX_ITERATIONS = "max_iterations"
    PRIMAL_INFEASIBLE = "primal_infeasible"
    DUAL_INFEASIBLE = "dual_infeasible"
    NUMERICAL_ERROR = "numerical_error"
    TIME_LIMIT = "time_limit"

    @property
    def found(self) -> bool:
        """True for the statuses that return a solution."""
        return self in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE)


@dataclass(frozen=True, eq=False)
class QPSolution:
    """Result of :meth:`solvers.Backend.solve`.

    Built by the backends; the fields are stored as given and are the
    attributes of the same names.

    Parameters
    ----------
    z : numpy.ndarray, shape (n,)
        Primal solution.  Filled with NaN when nothing was found,
        so an unchecked use can never pass for a real input.
    status : Status
        Outcome, in the common vocabulary.
    backend : str
        Registry name of the backend that produced it.
    iterations : int, default 0
        Iterations reported by the backend (0 for the analytic solution).
    solve_time : float, default nan
        Wall time of the whole ``solve`` call [s], measured by the wrapper.
    native_time : float, default nan
        Wall time of the backend's own part of it [s]: the call into the
        native solver and the conversion of its answer (:attr:`solve_time`
        minus the wrapper's validation and residual checks).
    objective : float, default nan
        ``1/2 z'Hz + q'z`` at ``z`` (NaN when nothing was found).
    primal_residual : float, default nan
        Largest constraint violation of ``z`` (inf-norm, 0 when feasible).
    active_constraints : int, default 0
        Rows and bounds active at ``z``.
    constraints_ignored : bool, default False
        True when the backend solved the problem *without* its constraints
        (analytic backend with ``on_constraints="ignore"`` or ``"clip"``).
    extras : dict, optional
        Backend-specific information (raw status, solver timings, ...),
        values of any type.
    y : numpy.ndarray, shape (m,), optional
        Multipliers of the rows ``l <= A z <= u``.
    y_box : numpy.ndarray, shape (n,), optional
        Multipliers of the bounds ``lb <= z <= ub``.

    Notes
    -----
    The multipliers are in one sign convention for every backend, OSQP's:

    .. math:: H z + q + A^T y + y_{box} = 0,

    a multiplier is positive at an active upper bound, negative at an active
    lower one (either sign on an equality row ``l = u``) and zero when the
    row or bound is inactive.  They are as accurate as the solver makes them:
    exact on the active set for the active-set solvers (daqp, quadprog,
    qpOASES) and polished OSQP; an interior-point or ADMM solver leaves
    inactive multipliers of the size of its tolerance.

    ``active_constraints``, ``y`` and ``y_box`` decide no status; the
    per-step path computes them on their first access (the count for every
    backend, the multipliers for ``qpsolvers:<solver>``), from data of that
    solve kept for it, so the values are those of an eager computation
    whenever they are read.

    ``y`` and ``y_box`` are ``None`` when nothing was found, and where a
    backend cannot give them:

    - ``analytic`` with ``on_constraints="ignore"`` or ``"clip"`` on a
      constrained problem: its ``z`` is not the constrained optimum, so no
      multipliers make it a KKT point.  Without finite constraints it returns
      ``y = 0`` (shape (m,)) and ``y_box = 0``: its ``z`` is the exact
      minimiser and every multiplier of an absent bound is zero.
    - ``casadi:opti`` subclassed with its own ``formulate``: the NLP is then
      no longer this QP, and its multipliers are not this QP's.
    - ``qpsolvers:<solver>`` when the solver returns no multipliers (each of
      clarabel, daqp, osqp and quadprog does).
    - a user backend (:func:`solvers.register`) whose ``_solve`` returns none.

    Examples
    --------
    >>> import numpy as np, solvers
    >>> qp = solvers.QP(np.eye(2), [1.0, -1.0])
    >>> sol = solvers.make("analytic", qp).solve()
    >>> sol.y, sol.y_box
    (array([], dtype=float64), array([0., 0.]))
    >>> sol.kkt_residuals(qp).largest
    0.0
    """

    z: NDArray[np.float64]
    status: Status
    backend: str
    iterations: int = 0
    solve_time: float = float("nan")
    native_time: float = float("nan")
    objective: float = float("nan")
    primal_residual: float = float("nan")
    active_constraints: int = 0
    constraints_ignored: bool = False
    extras: dict[str, Any] = field(default_factory=dict)
    y: NDArray[np.float64] | None = None
    y_box: NDArray[np.float64] | None = None

    @classmethod
    def _fast(
        cls,
        values: dict[str, Any],
        later: dict[str, Callable[[], dict[str, Any]]] | None = None,
    ) -> QPSolution:
        """Build from a dictionary of every field by name, as the per-step path does.

        The frozen dataclass's ``__init__`` sets each of the 13 fields
        through ``object.__setattr__`` (about 2 us a solve, as much as DAQP's
        own solve), and even passing them as keywords costs 1 us; filling the
        instance dictionary from one ``dict`` gives the same object.  Every
        field must be given (tested against ``__init__``).

        ``later`` defers fields of :data:`_DEFERRABLE` (diagnostics that
        decide no status): field name -> function of no arguments returning
        that field's value (and maybe others', by name).  Such a field is
        computed on its first access and kept; its entry in ``values`` is
        dropped.  The function must read only data that nothing changes
        afterwards (copies, or arrays of this solve alone), so that the value
        is the one computing it at once would have given.
        """
        obj = object.__new__(cls)
        d = obj.__dict__
        d.update(values)
        if later:
            for name in later:
                del d[name]
            d["_later"] = later
        return obj

    def __getstate__(self) -> dict[str, Any]:
        """Every field, deferred ones computed (for pickle and copy)."""
        for name in _DEFERRABLE:
            getattr(self, name)
        state = dict(self.__dict__)
        state.pop("_later", None)
        return state

    @property
    def found(self) -> bool:
        """True when ``status`` carries a usable solution."""
        return self.status.found

    @property
    def solver_time(self) -> float:
        """The solver's own timer [s] where it reports one, else the native call.

        OSQP: ``run_time`` (its update, solve and polish phases of the call);
        DAQP: ``solve_time``.
        """
        own = self.extras.get("solver_time")
        return float(own) if own is not None else self.native_time

    def kkt_residuals(
        self,
        qp: QP,
        *,
        q: ArrayLike | None = None,
        l: ArrayLike | None = None,
        u: ArrayLike | None = None,
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
    ) -> KKTResiduals:
        """KKT residuals of ``(z, y, y_box)`` for ``qp``, by :func:`solvers.kkt.kkt_residuals`.

        Stationarity, primal feasibility and complementarity, each relative
        (see :class:`solvers.kkt.KKTResiduals` for the norms and scales).

        Parameters
        ----------
        qp : QP
            The problem solved (the one the backend was built for).
        q, l, u, lb, ub : array_like, optional
            The data of the solve where they differ from ``qp``'s (the
            backend was re-solved with new data).

        Returns
        -------
        KKTResiduals
            The three relative residuals.

        Raises
        ------
        ValueError
            If nothing was found, or the backend gave no multipliers.
        """
        if not self.found:
            raise ValueError(
                f"no KKT residuals: backend {self.backend!r} found no solution "
                f"(status {self.status.value!r})"
            )
        if self.y is None or self.y_box is None:
            raise ValueError(
                f"no KKT residuals: backend {self.backend!r} gives no multipliers here"
            )
        return kkt_residuals(qp, self.z, self.y, self.y_box, q=q, l=l, u=u, lb=lb, ub=ub)


#: Fields of :class:`QPSolution` a backend may leave to be computed on first
#: access (:meth:`QPSolution._fast`'s ``later``).
_DEFERRABLE = ("active_constraints", "y", "y_box")


class _Deferrable:
    """Data descriptor of a :class:`QPSolution` field that may be computed on first access.

    The value lives in the instance dictionary, as a plain field's does
    (``__init__`` and ``dataclasses.replace`` store it there through
    :meth:`__set__`); when it is missing, the instance's ``_later`` entry
    for the field computes it (with any other deferred fields the same
    function returns), once.
    """

    __slots__ = ("default", "name")

    def __init__(self, name: str, default: Any) -> None:
        self.name, self.default = name, default

    def __get__(self, obj: QPSolution | None, owner: type | None = None) -> Any:
        if obj is None:
            return self.default  # the class attribute: the field's default
        d = obj.__dict__
        try:
            return d[self.name]
        except KeyError:
            d.update(d["_later"][self.name]())
            return d[self.name]

    def __set__(self, obj: QPSolution, value: Any) -> None:
        obj.__dict__[self.name] = value


# Installed after the dataclass is built: its __init__ keeps the defaults it was
# generated with, and dataclasses.fields still lists these as plain fields.
for _name in _DEFERRABLE:
    setattr(QPSolution, _name, _Deferrable(_name, getattr(QPSolution, _name)))
del _name
