"""The interface every backend implements, and the shared bookkeeping."""

from __future__ import annotations

import numbers
import time
from collections.abc import Callable, Mapping
from math import isfinite
from types import MappingProxyType
from typing import Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .problem import ACTIVE_TOL, QP, check_bounds
from .solution import QPSolution, Status
from .validation import as_array

__all__ = ["ACTIVE_TOL", "Backend", "Outcome", "check_setting_types"]


class Outcome(NamedTuple):
    """What :meth:`Backend._solve` returns.

    A plain tuple ``(z, status, iterations, extras)`` is accepted too (no
    multipliers).

    Parameters
    ----------
    z : numpy.ndarray, shape (n,)
        The backend's primal answer.
    status : Status
        Its outcome, in the common vocabulary.
    iterations : int
        Iterations the solver reports.
    extras : dict
        Backend-specific information, values of any type (raw status, timings).
    y : numpy.ndarray, shape (m,), optional
        Row multipliers in the convention of :class:`QPSolution`
        (``H z + q + A^T y + y_box = 0``), an array the backend does not
        write to again; ``None`` where the backend has none.
    y_box : numpy.ndarray, shape (n,), optional
        Bound multipliers, likewise.
    duals : callable, optional
        Replaces ``y`` and ``y_box`` (leave them ``None``): a function of no
        arguments returning ``(y, y_box)``, called on the first access of
        :attr:`QPSolution.y` or :attr:`QPSolution.y_box` (never if nothing
        was found).  For a backend whose conversion of the multipliers costs
        more than the rest of its bookkeeping; the function must read only
        data that no later solve changes.
    """

    z: NDArray[np.float64]
    status: Status
    iterations: int
    extras: dict[str, Any]
    y: NDArray[np.float64] | None = None
    y_box: NDArray[np.float64] | None = None
    duals: Callable[[], tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]] | None = (
        None
    )


_FLOAT = np.dtype(np.float64)


def _setting_kind(default: Any) -> tuple[str, Any] | None:
    """What a setting with ``default`` accepts: a description and a test."""
    if isinstance(default, (bool, np.bool_)):
        return "a bool", lambda v: isinstance(v, (bool, np.bool_))
    if isinstance(default, numbers.Integral):
        return (
            "an integer",
            lambda v: isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_)),
        )
    if isinstance(default, numbers.Real):
        return (
            "a number",
            lambda v: isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)),
        )
    if isinstance(default, str):
        return "a string", lambda v: isinstance(v, str)
    if isinstance(default, Mapping):
        return "a table (dict)", lambda v: isinstance(v, Mapping)
    return None  # None defaults ("unset") and others: the backend checks


def check_setting_types(
    name: str, defaults: Mapping[str, Any], settings: Mapping[str, Any]
) -> None:
    """Refuse unknown settings and values of the wrong type for backend ``name``.

    The type a setting accepts is its default's (an integer, a number, a bool,
    a string, a table); settings whose default is ``None`` are checked by the
    backend.  The message names the setting first.

    Parameters
    ----------
    name : str
        The backend's registry name, for the message.
    defaults : Mapping
        Every accepted setting with its default (values of any type).
    settings : Mapping
        The settings given.

    Raises
    ------
    TypeError
        If a setting is unknown or its value is not of its default's type.

    Examples
    --------
    >>> check_setting_types("osqp", {"max_iter": 100}, {"max_iter": "abc"})
    Traceback (most recent call last):
    ...
    TypeError: max_iter must be an integer for backend 'osqp', got str 'abc'
    """
    unknown = sorted(set(settings) - set(defaults))
    if unknown:
        known = ", ".join(sorted(defaults)) or "none"
        raise TypeError(
            f"unknown setting(s) for backend {name!r}: {', '.join(unknown)}; accepted: {known}"
        )
    for key, value in settings.items():
        kind = _setting_kind(defaults[key])
        if kind is not None and value is not None and not kind[1](value):
            shown = repr(value)
            shown = shown if len(shown) <= 40 else shown[:37] + "..."
            raise TypeError(
                f"{key} must be {kind[0]} for backend {name!r}, got {type(value).__name__} {shown}"
            )


def _finite(v: NDArray[np.float64]) -> bool:
    """Every entry of ``v`` is finite (counting beats ``.all()``: half the cost)."""
    return np.count_nonzero(np.isfinite(v)) == v.size


def _vector(name: str, value: ArrayLike, n: int, *, finite: bool) -> NDArray[np.float64]:
    """Per-step validation of a data vector, cheap on the common path.

    A float64 array of the right shape is returned as is (no copy), checked
    for finiteness when ``finite``; anything else goes through the full
    validator, which converts and names the problem.  Bounds (``finite=False``)
    are checked for NaN by the caller's ``lo <= hi`` test, which fails on NaN.
    """
    if (
        type(value) is np.ndarray
        and value.dtype == _FLOAT
        and value.shape == (n,)
        and (not finite or _finite(value))
    ):
        return value
    return as_array(name, value, shape=(n,), finite=finite)


def _as_fields(
    duals: Callable[[], tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]],
) -> Callable[[], dict[str, Any]]:
    """An :attr:`Outcome.duals` function as a deferred-field function of :class:`QPSolution`."""

    def fields() -> dict[str, Any]:
        y, y_box = duals()
        return {"y": y, "y_box": y_box}

    return fields


def _no_rows(l: ArrayLike | None, u: ArrayLike | None) -> None:
    """Validate the (empty) ``l`` and ``u`` of a problem without rows."""
    for name, value in (("l", l), ("u", u)):
        if value is not None and not (type(value) is np.ndarray and value.shape == (0,)):
            as_array(name, value, shape=(0,), finite=False)


class Backend:
    """A QP solver built once for a fixed ``(H, A)`` and re-solved with new data.

    Subclasses implement :meth:`_setup` (called once) and :meth:`_solve`
    (called every step with validated data, returning an :class:`Outcome`)
    and set :attr:`name`.  The base
    class validates the per-step data, keeps the current ``q, l, u, lb, ub``
    (a ``None`` argument keeps the previous value, as OSQP's ``update``),
    times the call and fills the common fields of :class:`QPSolution`.

    The bounds live in two stacked buffers, ``[l; lb]`` and ``[u; ub]`` (the
    bounds of the rows ``[A; I]``), allocated once; ``l``, ``u``, ``lb`` and
    ``ub`` are views into them, updated in place, so that neither the check
    of a solution nor a backend that stacks the bounds (OSQP) concatenates
    anything per step.

    Parameters
    ----------
    problem : QP
        Structure (``H``, ``A``) and initial data.
    **settings
        Backend-specific settings; unknown names, and values of another type
        than the setting's default (:func:`check_setting_types`), raise
        ``TypeError``.

    Attributes
    ----------
    name : str
        Registry name, e.g. ``"osqp"`` or ``"qpsolvers:daqp"`` (families with
        variants set it per instance).
    supports_constraints : bool
        Whether the backend honours constraints.
    default_settings : Mapping
        Settings accepted by the backend, with defaults (per instance where
        they depend on the variant).
    settings : dict
        The defaults updated with the settings given.
    problem : QP
        The problem the backend was built for.

    Raises
    ------
    TypeError
        If ``problem`` is not a :class:`QP`, or a setting is unknown or of
        the wrong type.
    """

    # Documented in the class docstring (Attributes); no `#:` comments, which would
    # make autodoc document them once more, as members.
    name: str = "backend"
    supports_constraints: ClassVar[bool] = True
    # Any: every backend's settings have their own types.
    default_settings: Mapping[str, Any] = MappingProxyType({})
    #: Order of the stacked bounds: ``[lb; l]`` when True, ``[l; lb]`` otherwise.
    _box_first: ClassVar[bool] = False
    #: True when the backend solves the problem without its constraints
    #: (reported as :attr:`QPSolution.constraints_ignored`).
    _ignores_constraints: bool = False
    #: Largest constraint violation a found solution may have; beyond it the
    #: solve is reported as ``NUMERICAL_ERROR`` (``None``: no limit).  For
    #: backends whose solver reports success without a certificate of it.
    _residual_limit: float | None = None

    def __init__(
        self,
        problem: QP,
        **settings: Any,  # Any: each backend's settings have their own types
    ) -> None:
        if not isinstance(problem, QP):
            raise TypeError(f"problem must be a solvers.QP, got {type(problem).__name__}")
        check_setting_types(self.name, self.default_settings, settings)
        self.problem = problem
        self.settings: dict[str, Any] = {**self.default_settings, **settings}
        n, m = problem.n, problem.m
        self._n, self._m = n, m
        self.q = problem.q.copy()
        # Rows first ([A; I], OSQP's order) or the box first ([I; A], DAQP's):
        # the backend then hands the stacked buffers to its solver as they are.
        # Both stacked buffers are halves of one array (_bounds = [lo; hi]), so
        # that a backend can gather from both with one ``np.take``.
        k = n + m
        self._bounds = np.empty(2 * k)
        self._lo, self._hi = self._bounds[:k], self._bounds[k:]
        if self._box_first:
            self._lo[:] = np.concatenate([problem.lb, problem.l])
            self._hi[:] = np.concatenate([problem.ub, problem.u])
            self.lb, self.l = self._lo[:n], self._lo[n:]
            self.ub, self.u = self._hi[:n], self._hi[n:]
            rows, box = slice(n, n + m), slice(0, n)
        else:
            self._lo[:] = np.concatenate([problem.l, problem.lb])
            self._hi[:] = np.concatenate([problem.u, problem.ub])
            self.l, self.lb = self._lo[:m], self._lo[m:]
            self.u, self.ub = self._hi[:m], self._hi[m:]
            rows, box = slice(0, m), slice(m, m + n)
        self._rows = rows
        # Matrices for the per-step products (objective, residual), CSR when
        # large and sparse (the sparse MPC formulation), dense otherwise.
        self._H_op, self._A_op = problem.H_operator, problem.A_operator
        # Work arrays of _check: [A z; z] and the gap to the upper bounds (the
        # gap it keeps for the deferred active count is a new array each solve).
        self._v, self._gap_hi = np.zeros(m + n), np.empty(m + n)
        self._v_rows, self._v_box = self._v[rows], self._v[box]
        self._A_dense = type(self._A_op) is np.ndarray and self._A_op.flags.c_contiguous
        self._last_z: NDArray[np.float64] | None = None
        self._box_bounds_changed()
        self._setup()

    # --- to implement ------------------------------------------------------
    def _setup(self) -> None:
        """Build the solver workspace for ``self.problem`` (called once)."""

    def _solve(self, warm_start: NDArray[np.float64] | None) -> Outcome:
        """Solve with the current data; return ``z``, status, iterations, extras, multipliers."""
        raise NotImplementedError

    def _bounds_changed(self, rows: bool, box: bool) -> None:
        """Hook: new ``l``/``u`` (``rows``) or ``lb``/``ub`` (``box``) were stored.

        Subclasses that cache anything derived from the bounds extend it
        (and call ``super()``).
        """
        if box:
            self._box_bounds_changed()

    # --- shared ------------------------------------------------------------
    def solve(
        self,
        q: ArrayLike | None = None,
        l: ArrayLike | None = None,
        u: ArrayLike | None = None,
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
        *,
        warm_start: ArrayLike | None = None,
    ) -> QPSolution:
        """Solve the QP with updated data.

        Parameters
        ----------
        q, l, u, lb, ub : array_like, optional
            New data; ``None`` keeps the current value.
        warm_start : array_like, shape (n,), optional
            Primal starting point (e.g. the previous solution shifted one
            step).  Backends without a warm start ignore it.

        Returns
        -------
        QPSolution
            Never raises for a solver failure: the status says what happened
            and ``z`` is NaN unless :attr:`QPSolution.found`.

        Raises
        ------
        DimensionError, NonFiniteError, TypeError, ValueError
            On data of the wrong shape, a non-finite ``q`` or ``warm_start``,
            a NaN bound or a lower bound above its upper bound.  The stored
            data are unchanged then.
        """
        t0 = time.perf_counter()
        q_new = None if q is None else _vector("q", q, self._n, finite=True)
        rows = l is not None or u is not None
        if rows and not self._m:
            # Nothing to store: only the shape is checked (an MPC without
            # rows still passes its empty l and u every step).
            _no_rows(l, u)
            rows = False
        box = lb is not None or ub is not None
        if rows:
            l_new, u_new = self._pair("l", l, self.l, "u", u, self.u, self._m)
        if box:
            lb_new, ub_new = self._pair("lb", lb, self.lb, "ub", ub, self.ub, self._n)
        if warm_start is not None:
            warm_start = _vector("warm_start", warm_start, self._n, finite=True)
        # Everything is validated: only now is the stored data replaced.
        if q_new is not None:
            np.copyto(self.q, q_new)
        if rows:
            np.copyto(self.l, l_new)
            np.copyto(self.u, u_new)
        if box:
            np.copyto(self.lb, lb_new)
            np.copyto(self.ub, ub_new)
        if rows or box:
            self._bounds_changed(rows, box)
        return self._solve_and_finish(t0, warm_start)

    def step(
        self,
        q: NDArray[np.float64],
        l: NDArray[np.float64],
        u: NDArray[np.float64],
        *,
        warm_start: NDArray[np.float64] | None = None,
    ) -> QPSolution:
        """:meth:`solve` for a caller that guarantees its data: the per-step path.

        A controller that builds ``q``, ``l`` and ``u`` itself from
        validated inputs and constant, checked data (formctl's
        transcriptions) knows what :meth:`solve` would check.  This call
        skips that: the arrays are copied into the stored data and solved,
        and the answer is checked as by :meth:`solve` (objective, largest
        violation of the rows and bounds, active set).  The box ``lb``,
        ``ub`` keeps its current value.

        Parameters
        ----------
        q : numpy.ndarray, shape (n,)
            Finite, float64.
        l, u : numpy.ndarray, shape (m,)
            Float64 with ``l <= u`` (infinite entries allowed).
        warm_start : numpy.ndarray, shape (n,), optional
            Finite, float64.

        Returns
        -------
        QPSolution
            As from :meth:`solve`.

        Notes
        -----
        Nothing is validated, so data that break the contract give the
        solver's own answer to them (or an exception from NumPy on a shape
        mismatch); :meth:`solve` is the call for data from elsewhere.
        """
        t0 = time.perf_counter()
        np.copyto(self.q, q)
        if self._m:
            np.copyto(self.l, l)
            np.copyto(self.u, u)
            self._bounds_changed(True, False)
        return self._solve_and_finish(t0, warm_start)

    def _solve_and_finish(self, t0: float, warm_start: NDArray[np.float64] | None) -> QPSolution:
        """The native solve, timed, and its answer checked (the data are stored)."""
        t_native = time.perf_counter()
        outcome = self._solve(warm_start)
        native = time.perf_counter() - t_native
        if type(outcome) is not Outcome:
            outcome = Outcome(*outcome)  # a subclass's plain 4-tuple
        return self._finish(t0, outcome, native)

    @staticmethod
    def _pair(
        name_lo: str,
        lo: ArrayLike | None,
        cur_lo: NDArray[np.float64],
        name_hi: str,
        hi: ArrayLike | None,
        cur_hi: NDArray[np.float64],
        k: int,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        lo_ = cur_lo if lo is None else _vector(name_lo, lo, k, finite=False)
        hi_ = cur_hi if hi is None else _vector(name_hi, hi, k, finite=False)
        if np.count_nonzero(lo_ <= hi_) != k:  # NaN compares false too
            check_bounds(name_lo, lo_, name_hi, hi_)
        return lo_, hi_

    def _box_bounds_changed(self) -> None:
        # The box part of the check is skipped while no variable bound is
        # finite; the views the check works on are cut here, not per solve.
        self._box_bounded = bool(np.isfinite(self.lb).any() or np.isfinite(self.ub).any())
        part = slice(0, self._m + self._n) if self._box_bounded else self._rows
        if part.stop == part.start:
            self._check_views = None
            return
        self._check_views = (self._v[part], self._lo[part], self._hi[part], self._gap_hi[part])

    def _check(self, z: NDArray[np.float64]) -> tuple[float, Callable[[], dict[str, Any]] | None]:
        """Largest violation at ``z``, and the count of active rows/bounds, deferred.

        Rows and bounds are checked together as ``lo <= [A; I] z <= hi`` on
        the stacked buffers: a handful of vector operations per solve.  A
        bound is active when its gap is at most ``ACTIVE_TOL * (1 + |v|)``
        with ``v`` the value of its row; that is the tolerance relative to
        the bound (an active bound equals ``v`` to within it), and an
        infinite bound is never active.  The count decides no status: it is
        returned as a function for :attr:`QPSolution.active_constraints` to
        call on first access (``None``: nothing to count, 0).  The gaps and
        ``|v|`` it reads are new arrays of this call, which no later solve
        writes to.
        """
        views = self._check_views
        if views is None:
            return 0.0, None
        v, lo, hi, other = views
        if self._m:
            if self._A_dense:
                np.dot(self._A_op, z, out=self._v_rows)
            else:
                self._v_rows[:] = self._A_op.dot(z)
        if self._box_bounded:
            self._v_box[:] = z
        gap = np.subtract(v, lo)
        np.subtract(hi, v, out=other)
        np.minimum(gap, other, out=gap)
        # The smallest gap by argmin: a third of gap.min()'s call overhead, the
        # same value (NaN if any is NaN; only the sign of a zero can differ,
        # which max(0.0, .) below erases).
        violation = -float(gap[gap.argmin()])
        magnitude = np.abs(v)

        def active() -> dict[str, Any]:
            tol = (magnitude + 1.0) * ACTIVE_TOL
            return {"active_constraints": int(np.count_nonzero(gap <= tol))}

        # max(0.0, .) so that a feasible point reports 0.0, not -0.0.
        return max(0.0, violation), active

    def _finish(self, t0: float, outcome: Outcome, native: float = float("nan")) -> QPSolution:
        z, status, iterations, extras, y, y_box, duals = outcome
        found = status is Status.OPTIMAL or status is Status.OPTIMAL_INACCURATE
        if found:
            # Python floats: the same IEEE operations as on NumPy scalars, cheaper.
            objective = 0.5 * float(z.dot(self._H_op.dot(z))) + float(self.q.dot(z))
            # A non-finite z gives a non-finite objective; only then is z
            # itself looked at (a finite z can overflow the objective).
            if not isfinite(objective) and not _finite(z):
                extras = {**extras, "reason": "backend reported success with non-finite z"}
                status, found = Status.NUMERICAL_ERROR, False
        if found:
            residual, count = self._check(z)
            limit = self._residual_limit
            if limit is not None and residual > limit:
                extras = {
                    **extras,
                    "reason": f"solver reported {status.value} but the constraint violation "
                    f"{residual:.3g} exceeds residual_tol = {limit:.3g}",
                }
                status, found = Status.NUMERICAL_ERROR, False
        # The diagnostics that decide no status (the active count, converted
        # multipliers) are computed on first access of their fields.
        later: dict[str, Callable[[], dict[str, Any]]] = {}
        if found:
            self._last_z = z
            if count is not None:
                later["active_constraints"] = count
            if duals is not None:
                later["y"] = later["y_box"] = _as_fields(duals)
        else:
            z = np.full(self._n, np.nan)
            objective, residual = float("nan"), float("nan")
            y = y_box = None
        return QPSolution._fast(
            {
                "z": z,
                "status": status,
                "backend": self.name,
                "iterations": int(iterations),
                "solve_time": time.perf_counter() - t0,
                "native_time": native,
                "objective": objective,
                "primal_residual": residual,
                "active_constraints": 0,
                "constraints_ignored": self._ignores_constraints,
                "extras": extras,
                "y": y,
                "y_box": y_box,
            },
            later,
        )

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} n={self.problem.n} m={self.problem.m}>"
