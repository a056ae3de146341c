"""Terminal weight of the MPC cost from the discrete algebraic Riccati equation.

Section 7.1 chooses the terminal weight ``P`` of the horizontal QP "by the
methodology of Ref. [18]": ``P`` is the stabilising solution of the DARE, so
that the finite-horizon cost of Eq. (17) equals the infinite-horizon LQR cost
and the first MPC control equals the LQR control when no constraint is active.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_positive_definite, as_psd

from .exceptions import SolverError
from .plan import system_matrices

if TYPE_CHECKING:
    import control as ct

__all__ = ["STABILITY_MARGIN", "terminal_weight"]

#: The closed loop ``A - B K`` counts as stable when its spectral radius is
#: below ``1 - STABILITY_MARGIN``; a DARE solution that only reaches the unit
#: circle (e.g. an unweighted integrator) is not stabilising.
STABILITY_MARGIN = 1e-9


def terminal_weight(sysd: ct.StateSpace, Q: ArrayLike, R: ArrayLike) -> NDArray[np.float64]:
    """Stabilising solution ``P`` of the DARE (Section 7.1, Ref. [18]).

    .. math::

        A^T P A - P - A^T P B (B^T P B + R)^{-1} B^T P A + Q = 0,

    solved with :func:`control.dare`.  With this ``P`` as terminal weight the
    finite-horizon cost of Eq. (17) (``C = I``) is the infinite-horizon LQR
    cost; with the paper's follower weights of Eq. (48) it reproduces the
    printed ``P``.

    Parameters
    ----------
    sysd : control.StateSpace
        Discrete-time model of Eq. (16); only ``A`` and ``B`` are used.
    Q : array_like, shape (n, n)
        State weight, symmetric positive semidefinite.
    R : array_like, shape (m, m)
        Input weight, symmetric positive definite (a scalar for ``m = 1``).

    Returns
    -------
    numpy.ndarray, shape (n, n)
        The symmetrised solution ``P``.

    Raises
    ------
    TypeError
        If ``sysd`` is not a :class:`control.StateSpace`.
    ValueError
        If ``sysd`` is continuous-time.
    DimensionError, DefinitenessError, NonFiniteError
        If ``Q`` or ``R`` has the wrong shape, definiteness or values.
    SolverError
        If the DARE has no stabilising solution: ``(A, B)`` not stabilisable,
        or ``(Q, A)`` with an unobservable mode on the unit circle.

    References
    ----------
    The paper, Section 7.1 and Eq. (48); its Ref. [18].

    Examples
    --------
    A scalar integrator with unit weights gives the golden ratio,
    ``P^2 - P - 1 = 0``:

    >>> import control as ct
    >>> round(float(terminal_weight(ct.ss(1, 1, 1, 0, dt=1), 1, 1)[0, 0]), 6)
    1.618034
    """
    import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

    A, B, _, _ = system_matrices(sysd)
    n, m = B.shape
    Q = as_psd("Q", Q, n)
    R = as_positive_definite("R", R, m)
    try:
        P, closed_loop, _ = ct.dare(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(
            "the DARE has no stabilising solution; (A, B) must be stabilisable and (Q, A) "
            f"have no unobservable mode on the unit circle (control.dare: {exc})"
        ) from exc
    P = np.asarray(P, dtype=float)
    if not np.all(np.isfinite(P)):
        raise SolverError("the DARE solution is not finite")
    radius = float(np.max(np.abs(closed_loop)))
    if radius >= 1.0 - STABILITY_MARGIN:
        raise SolverError(
            "the DARE solution is not stabilising: spectral radius of A - B K is "
            f"{radius:.12g} (must be < 1); (A, B) must be stabilisable and (Q, A) have no "
            "unobservable mode on the unit circle"
        )
    return 0.5 * (P + P.T)
