r"""Offset-free tracking: disturbance-augmented models, a steady-state Kalman filter, targets.

The paper's MPC (eq. 29) and LQT (eq. 19) have no integral action: a constant
force the design model does not know (a wrong mass, wind through drag, a
thrust coefficient off by a few per cent) leaves a steady tracking error, or
worse.  The standard remedy (Pannocchia & Rawlings 2003; Maeder, Borrelli &
Morari 2009) is followed:

1. **Augment** each design model with a constant disturbance ``d``,

   .. math::
       x_{k+1} = A x_k + B u_k + B_d d_k, \qquad d_{k+1} = d_k, \qquad y_k = x_k ,

   horizontally an acceleration bias on the velocity rows of eq. (44)
   (``d = [a_n, a_e]`` [m/s^2], inertial), vertically a force on the input of
   eq. (38) (``w' = -(dT + d)/m``, ``d`` [N]).  Both augmented pairs are
   observable from the full state measurement, and ``n_d`` equals the number of
   tracked outputs (``x, y``; ``h``), the condition for zero offset.
2. **Estimate** ``x`` and ``d`` with the steady-state Kalman filter of the
   augmented model, its gain from python-control's :func:`control.dlqe`; the
   filter also smooths sensor noise (:class:`ObserverSettings` are its noise
   covariances).
3. **Correct the targets.**  Vertically the disturbance sits on the input, so
   the command is ``dT - d^`` (the target input of the Maeder-Morari
   calculation with ``B_d = B``).  Horizontally it does not: the vehicle must
   hold the tilt ``th~ = -a`` to cancel it.  The MPC's prediction of the
   augmented model, ``x_k = Phi_k x_0 + Gamma_k U + G_k d`` with
   ``G_k = sum_{j<k} A^j B_d``, is the nominal prediction with the reference
   moved by ``-G_k d^``; the tilt rows of the reference move by ``-d^`` (the
   steady state), so the nominal condensed QP (eq. 29, any backend) is
   solved unchanged with the corrected reference :meth:`OffsetFree.reference`.
   The same shift in state form, ``x~ = x^ + S d^`` with ``S`` putting ``d^``
   on the tilt rows (:meth:`OffsetFree.compensated`), is what the consensus
   of eq. (15) rolls out and the followers publish: it obeys the nominal
   model exactly.

References
----------
G. Pannocchia, J. B. Rawlings, "Disturbance models for offset-free model-predictive
control", AIChE J. 49(2), 2003.  U. Maeder, F. Borrelli, M. Morari, "Linear
offset-free model predictive control", Automatica 45(10), 2009.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_int, as_positive_scalar

from .discretization import discretize
from .exceptions import DimensionError
from .models import horizontal, vertical
from .params import QuadrotorParams
from .yawframe import to_inertial

if TYPE_CHECKING:
    import control as ct

__all__ = ["DisturbanceObserver", "ObserverSettings", "OffsetFree"]

#: Rows of the horizontal disturbance in the normalised state: the velocities ``u, v``.
_VELOCITY_ROWS = (2, 3)
#: Rows of the tilt pair ``[th~, ph~]``.
_TILT_ROWS = slice(4, 6)


@dataclass(frozen=True)
class ObserverSettings:
    """Noise covariances of the offset-free Kalman filters (1-sigma values).

    The measurement noise is what the sensors are expected to give (the
    defaults are the sensor noise of a typical small quadrotor's state
    estimate, the same figures as a scenario's ``[sensors]`` example); the
    process noise says how fast the states may depart from the design model
    and the disturbance may change (a random walk), which sets how quickly a
    new disturbance is estimated: with the defaults a step in a force settles
    to 5 % in about 1.5 s horizontally and 1 s vertically.

    Parameters
    ----------
    position_noise : float, default 0.02
        Position measurement noise [m], > 0.
    velocity_noise : float, default 0.02
        Velocity measurement noise [m/s], > 0.
    attitude_noise_deg : float, default 0.5
        Roll and pitch measurement noise [deg], > 0.
    rate_noise_deg_s : float, default 1.0
        Body-rate measurement noise [deg/s], > 0.
    process_noise : float, default 0.5
        Model error as a fraction of the measurement noise per control step,
        > 0: each state's process noise is this times its measurement noise.
    horizontal_disturbance_rate : float, default 0.5
        Random-walk intensity of the horizontal disturbance [m/s^2 per
        sqrt(s)], > 0: its 1-sigma change per step is this times
        ``sqrt(dt)``.
    vertical_disturbance_rate : float, default 2.0
        Random-walk intensity of the vertical disturbance [N per sqrt(s)], > 0.

    Raises
    ------
    ValueError, TypeError, NonFiniteError
        If a value is not a finite positive number.

    Examples
    --------
    >>> ObserverSettings().position_noise
    0.02
    """

    position_noise: float = 0.02
    velocity_noise: float = 0.02
    attitude_noise_deg: float = 0.5
    rate_noise_deg_s: float = 1.0
    process_noise: float = 0.5
    horizontal_disturbance_rate: float = 0.5
    vertical_disturbance_rate: float = 2.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            object.__setattr__(self, name, as_positive_scalar(name, getattr(self, name)))

    def horizontal_measurement(self, g: float) -> NDArray[np.float64]:
        """Measurement 1-sigma of the normalised horizontal state of eq. (43).

        Parameters
        ----------
        g : float
            Gravitational acceleration [m/s^2]: the angles [rad] scale by it as
            in ``T_s`` of eq. (43) (``th~ = -g theta``).

        Returns
        -------
        numpy.ndarray, shape (8,)
            Sigmas of ``[x, y, u, v, th~, ph~, q~, p~]``, pairs in [m], [m/s],
            [m/s^2], [m/s^3].
        """
        tilt = g * math.radians(self.attitude_noise_deg)
        rate = g * math.radians(self.rate_noise_deg_s)
        pos, vel = self.position_noise, self.velocity_noise
        return np.array([pos, pos, vel, vel, tilt, tilt, rate, rate])

    def vertical_measurement(self) -> NDArray[np.float64]:
        """Measurement 1-sigma of ``[h, w]``, the vertical state of eq. (38).

        Returns
        -------
        numpy.ndarray, shape (2,)
            ``[position_noise, velocity_noise]`` [m, m/s].
        """
        return np.array([self.position_noise, self.velocity_noise])


class DisturbanceObserver:
    r"""Steady-state Kalman filter of ``x+ = A x + B u + B_d d``, ``d+ = d``, ``y = x``.

    The filtered ("current") form: at each step :meth:`update` corrects the
    prediction with the new measurement,
    ``x^_k = x^-_k + M (y_k - x^-_k)``, and :meth:`predict` propagates it with
    the input applied, ``x^-_{k+1} = A_a x^_k + B_a u_k``.  ``M = P C^T (C P C^T
    + R)^{-1}`` comes from the a-priori covariance ``P`` of
    :func:`control.dlqe` (whose gain ``L = A_a M`` is the predictor form of the
    same filter).

    Parameters
    ----------
    A, B, Bd : array_like
        Discrete design model (n x n, n x m) and disturbance input (n x n_d).
    process_std : array_like, shape (n,)
        Process noise 1-sigma of each state per step.
    disturbance_std : array_like, shape (n_d,)
        Random-walk 1-sigma of each disturbance per step.
    measurement_std : array_like, shape (n,)
        Measurement noise 1-sigma of each state.
    count : int, default 1
        How many vehicles' estimates the filter holds: one design, the
        estimates stacked in ``count`` rows and updated together.

    Raises
    ------
    ValueError
        If a shape does not match, a sigma is not positive, the augmented
        pair is not detectable (python-control's message is kept), or
        ``count`` is not an integer >= 1.

    Examples
    --------
    A double integrator with an unknown constant acceleration: the estimate
    converges to it.

    >>> import numpy as np
    >>> A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]])
    >>> obs = DisturbanceObserver(A, B, B, [1e-3, 1e-2], [1e-2], [1e-2, 1e-2])
    >>> x = np.zeros(2)
    >>> for _ in range(300):
    ...     _ = obs.update(x)
    ...     obs.predict([0.0])
    ...     x = A @ x + B[:, 0] * 0.5  # the plant is pushed by 0.5 m/s^2
    >>> round(float(obs.disturbance[0]), 2)
    0.5
    """

    def __init__(
        self,
        A: ArrayLike,
        B: ArrayLike,
        Bd: ArrayLike,
        process_std: ArrayLike,
        disturbance_std: ArrayLike,
        measurement_std: ArrayLike,
        *,
        count: int = 1,
    ) -> None:
        import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

        A, B, Bd = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, Bd))
        n = A.shape[0]
        if A.shape != (n, n) or B.shape[0] != n or Bd.shape[0] != n:
            raise ValueError(
                f"A must be square and B, Bd have its {n} rows, got A {A.shape}, "
                f"B {B.shape}, Bd {Bd.shape}"
            )
        nd = Bd.shape[1]
        q = _sigmas("process_std", process_std, n)
        qd = _sigmas("disturbance_std", disturbance_std, nd)
        r = _sigmas("measurement_std", measurement_std, n)
        self.n, self.nd = n, nd
        self.A = np.block([[A, Bd], [np.zeros((nd, n)), np.eye(nd)]])
        self.B = np.vstack([B, np.zeros((nd, B.shape[1]))])
        C = np.hstack([np.eye(n), np.zeros((n, nd))])
        QN = np.diag(np.concatenate([q, qd]) ** 2)
        RN = np.diag(r**2)
        try:
            L, P, _ = ct.dlqe(self.A, np.eye(n + nd), C, QN, RN)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise ValueError(
                f"the disturbance-augmented model has no Kalman filter: {exc}"
            ) from exc
        P = np.asarray(P)
        self.gain = P @ C.T @ np.linalg.inv(C @ P @ C.T + RN)  # M, filtered form
        self.predictor_gain = np.asarray(L)
        self.poles = np.linalg.eigvals(self.A - self.predictor_gain @ C)
        self.count = as_positive_int("count", count)
        #: x^_k and x^-_k of every vehicle, augmented, (count, n + nd); None
        #: before the first update (and after a step without a prediction).
        self._x: NDArray[np.float64] | None = None
        self._prior: NDArray[np.float64] | None = None

    @property
    def state(self) -> NDArray[np.float64]:
        """The current estimate of ``x``: (n,) for one vehicle, else (count, n); a copy,
        zeros before :meth:`update`."""
        return self._part(0, self.n)

    @property
    def disturbance(self) -> NDArray[np.float64]:
        """The current estimate of ``d``: (nd,) for one vehicle, else (count, nd); a
        copy, zeros before :meth:`update`."""
        return self._part(self.n, self.n + self.nd)

    def _part(self, start: int, stop: int) -> NDArray[np.float64]:
        rows = np.zeros((self.count, stop - start)) if self._x is None else self._x[:, start:stop]
        return rows[0].copy() if self.count == 1 else rows.copy()

    def fresh(self, count: int | None = None) -> DisturbanceObserver:
        """A filter of the same design with no estimate yet, for ``count`` vehicles.

        Its matrices are this one's, shared (read-only by use).

        Parameters
        ----------
        count : int, optional
            How many vehicles the new filter holds; default as many as this one.

        Returns
        -------
        DisturbanceObserver
            A new filter; this one is unchanged.

        Raises
        ------
        ValueError, TypeError
            If ``count`` is not an integer >= 1.
        """
        out = copy.copy(self)
        out.count = self.count if count is None else as_positive_int("count", count)
        out.reset()
        return out

    def reset(self) -> None:
        """Forget the estimates: the next :meth:`update` starts from its measurement."""
        self._x = self._prior = None

    def update(self, y: ArrayLike) -> NDArray[np.float64]:
        """Correct with the measurements ``y``; returns the state estimates (a new array).

        Parameters
        ----------
        y : array_like, shape (n,) or (count, n)
            One vehicle's measurement (``count = 1``), or every vehicle's in rows.

        Returns
        -------
        numpy.ndarray, the shape of ``y``

        Notes
        -----
        The first call (or the first after :meth:`reset` or a step with no
        :meth:`predict`) takes the measurement as the state and ``d = 0``.
        """
        y, single = self._rows("y", y, self.n)
        if self._prior is None:
            self._x = np.concatenate([y, np.zeros((self.count, self.nd))], axis=1)
        else:
            self._x = self._prior + (y - self._prior[:, : self.n]) @ self.gain.T
        self._prior = None
        out = self._x[:, : self.n]
        return out[0].copy() if single else out.copy()

    def predict(self, u: ArrayLike) -> None:
        """Propagate the estimates over one step with the applied inputs ``u``.

        ``x^-_{k+1} = A_a x^_k + B_a u_k``, for the next :meth:`update`;
        nothing (``u`` ignored) before the first :meth:`update`.

        Parameters
        ----------
        u : array_like, shape (m,) or (count, m)
            The inputs applied over the step, one vehicle's (``count = 1``) or
            every vehicle's in rows.

        Raises
        ------
        DimensionError
            If ``u`` does not have one of these shapes.
        """
        if self._x is not None:
            u_rows, _ = self._rows("u", u, self.B.shape[1])
            self._prior = self._x @ self.A.T + u_rows @ self.B.T

    def _rows(self, name: str, value: ArrayLike, width: int) -> tuple[NDArray[np.float64], bool]:
        """``value`` as (count, width) rows, and whether it was one vehicle's 1-D row."""
        arr = value if type(value) is np.ndarray else as_array(name, value, finite=False)
        if arr.shape == (self.count, width):
            return arr, False
        if arr.shape == (width,) and self.count == 1:
            return arr[None, :], True
        raise DimensionError(
            f"{name} must have shape ({self.count}, {width})"
            + (f" or ({width},)" if self.count == 1 else "")
            + f", got shape {arr.shape}"
        )


def _sigmas(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (n,) or not (np.isfinite(arr).all() and (arr > 0).all()):
        raise ValueError(f"{name} must hold {n} finite positive values, got {value!r}")
    return arr


class OffsetFree:
    """The offset-free layer of ``count`` vehicles of one design: both observers, the
    target corrections.

    Parameters
    ----------
    params : QuadrotorParams
        The nominal (design) parameters.
    dt : float
        Control period [s].
    horizon : int
        MPC / LQT horizon ``N`` [steps].
    settings : ObserverSettings, optional
        Noise covariances; default :class:`ObserverSettings()`.
    count : int, default 1
        How many vehicles' estimates the layer holds.  Every per-vehicle
        argument and result is then an array with ``count`` rows; with one
        vehicle they may also be one vehicle's (``(8,)``, a float).

    Raises
    ------
    TypeError, ValueError
        If ``settings`` is not an :class:`ObserverSettings`, ``dt`` or ``count``
        is not positive, or an augmented model has no Kalman filter.

    Notes
    -----
    The design (the two filters' gains, the forced response ``G``) is built
    once and shared by :meth:`fresh` layers, read-only by use; only the
    estimates are per vehicle.  Per step: :meth:`estimate` (the filtered
    states, which the controllers use instead of the measurement),
    :meth:`reference` and :meth:`thrust`
    (the corrected horizontal reference and vertical command), then
    :meth:`applied` with what was commanded.
    """

    def __init__(
        self,
        params: QuadrotorParams,
        dt: float,
        horizon: int,
        settings: ObserverSettings | None = None,
        *,
        count: int = 1,
    ) -> None:
        s = settings or ObserverSettings()
        if not isinstance(s, ObserverSettings):
            raise TypeError(f"settings must be an ObserverSettings, got {type(s).__name__}")
        self.settings = s
        dt = as_positive_scalar("dt", dt)
        h_model, Bd = _horizontal_augmented(params, dt)
        r_h = s.horizontal_measurement(params.g)
        self.horizontal = DisturbanceObserver(
            h_model.A,
            h_model.B,
            Bd,
            s.process_noise * r_h,
            np.full(2, s.horizontal_disturbance_rate * math.sqrt(dt)),
            r_h,
            count=count,
        )
        v_model = discretize(vertical(params), dt)
        r_v = s.vertical_measurement()
        self.vertical = DisturbanceObserver(
            v_model.A,
            v_model.B,
            v_model.B,  # a force on the input: B_d = B
            s.process_noise * r_v,
            [s.vertical_disturbance_rate * math.sqrt(dt)],
            r_v,
            count=count,
        )
        self.count = self.horizontal.count
        # G_k = sum_{j<k} A^j B_d: the disturbance's forced response over the horizon.
        A = np.asarray(h_model.A)
        G = np.zeros((horizon + 1, 8, 2))
        for k in range(horizon):
            G[k + 1] = A @ G[k] + Bd
        self._G = G
        self._G_t = G.reshape(-1, 2).T.copy()  # (2, 8 (N+1)), for _forced
        # The correction of :meth:`corrected` as one map of d: G_k d, plus d on the
        # tilt pair of every sample (2, 8 (N+1)).
        E = np.zeros((horizon + 1, 8, 2))
        E[:, range(8)[_TILT_ROWS], (0, 1)] = 1.0  # row 4 takes d_n, row 5 d_e
        self._correction_t = (G + E).reshape(-1, 2).T.copy()

    @property
    def horizontal_disturbance(self) -> NDArray[np.float64]:
        """Estimated horizontal acceleration bias ``[a_n, a_e]`` [m/s^2], inertial:
        (2,) for one vehicle, else (count, 2)."""
        return self.horizontal.disturbance

    @property
    def vertical_disturbance(self) -> float | NDArray[np.float64]:
        """Estimated vertical force bias ``d`` [N] (``w' = -(dT + d)/m``): a float for
        one vehicle, else (count,)."""
        d = self.vertical.disturbance
        return float(d[0]) if d.ndim == 1 else d[:, 0]

    @property
    def disturbances(self) -> NDArray[np.float64]:
        """Both estimates in one new array ``[a_n, a_e, d]``, (3,) for one vehicle, else
        (count, 3): :attr:`horizontal_disturbance` [m/s^2], :attr:`vertical_disturbance` [N]."""
        h, v = self.horizontal._x, self.vertical._x
        if h is None or v is None:
            out = np.zeros((self.count, 3))
        else:
            out = np.concatenate([h[:, self.horizontal.n :], v[:, self.vertical.n :]], axis=1)
        return out[0] if self.count == 1 else out

    def estimate(
        self, xh: NDArray[np.float64], xv: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Filtered controller states from measured ones (both new arrays, their shapes).

        Both observers' :meth:`DisturbanceObserver.update`.

        Parameters
        ----------
        xh : numpy.ndarray, shape (8,) or (count, 8)
            Measured normalised horizontal states (eq. 43), inertial.
        xv : numpy.ndarray, shape (2,) or (count, 2)
            Measured vertical states ``[h, w]`` [m, m/s].

        Returns
        -------
        xh, xv : numpy.ndarray
            The filtered states, the shapes of the arguments.

        Raises
        ------
        DimensionError
            If a shape does not match the layer's ``count``.
        """
        return self.horizontal.update(xh), self.vertical.update(xv)

    def reference(self, reference: NDArray[np.float64]) -> NDArray[np.float64]:
        """The horizontal reference, corrected for each vehicle's disturbance estimate.

        :meth:`corrected` at the estimate ``d^``: what the nominal MPC of
        eq. (29) must track for the disturbed vehicle to track ``reference``.

        Parameters
        ----------
        reference : numpy.ndarray, shape (N+1, 8) or (count, N+1, 8)
            Normalised horizontal references ``r_0 .. r_N`` (eq. 43),
            inertial: one vehicle's (``count = 1``) or one per vehicle.

        Returns
        -------
        numpy.ndarray
            A new array of the shape of ``reference``.
        """
        return self.corrected(reference, self.horizontal.disturbance)

    def corrected(
        self, reference: NDArray[np.float64], d: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``reference`` corrected for a disturbance ``d``: :meth:`reference` at given estimates.

        ``r'_k = r_k - G_k d`` (``G_k = sum_{j<k} A^j B_d``), the tilt rows
        ``[th~, ph~]`` moved by ``-d`` besides (the steady tilt that cancels it):
        ``r'_k = r_k - A^k S d``, the compensated state's prediction.

        Parameters
        ----------
        reference : numpy.ndarray, shape (M, 8) or (k, M, 8)
            Normalised horizontal references ``r_0 .. r_{M-1}`` (eq. 43),
            inertial, ``M <= N + 1``; one or ``k`` stacked.
        d : numpy.ndarray, shape (2,) or (k, 2)
            Acceleration biases ``[a_n, a_e]`` [m/s^2], inertial, one per
            reference.

        Returns
        -------
        numpy.ndarray
            A new array of the shape of ``reference``.
        """
        # G_k d + d on the tilt pair for every k (and every vehicle of a stacked
        # layer, (k, N+1, 8)): one product with the (2, 8 (N+1)) map.
        samples = reference.shape[-2]
        flat = d @ self._correction_t[:, : 8 * samples]
        return reference - flat.reshape(*d.shape[:-1], samples, 8)

    def _forced(self, d: NDArray[np.float64], samples: int) -> NDArray[np.float64]:
        """``G_k d`` for ``k < samples``, (samples, 8), or (v, samples, 8) for stacked ``d``."""
        # One product with G as a (8 (N+1), 2) matrix rather than N+1 broadcast ones.
        flat = d @ self._G_t[:, : 8 * samples]
        return flat.reshape(*d.shape[:-1], samples, 8)

    def compensated(self, xh: ArrayLike) -> NDArray[np.float64]:
        """``xh`` with its tilt pair replaced by the net acceleration ``th~ + d^``.

        The compensated state follows the *nominal* model exactly (``(th~ + d)'
        = q~`` for a constant ``d``), so a rollout of eq. (15) or a prediction of
        a neighbour with the design model ``A`` is right in it; the consensus
        uses it for every vehicle (each publishes its own).

        Parameters
        ----------
        xh : numpy.ndarray, shape (8,) or (count, 8)
            Normalised horizontal states (eq. 43), inertial, usually those of
            :meth:`estimate`.

        Returns
        -------
        numpy.ndarray
            A new array of the shape of ``xh``: ``x~ = x^ + S d^``, ``S``
            putting the estimate ``d^`` [m/s^2] on rows 4-5.
        """
        out = np.array(xh, dtype=float)
        out[..., _TILT_ROWS] += self.horizontal.disturbance
        return out

    def predicted(self, states: NDArray[np.float64]) -> NDArray[np.float64]:
        """The MPC's nominal predicted states plus the disturbance's response ``G_k d^``.

        Where the augmented model puts the disturbed vehicle (module notes,
        step 3); for one vehicle's layer (``count = 1``, the leader's).

        Parameters
        ----------
        states : numpy.ndarray, shape (M, 8)
            The plan's predicted normalised states ``x_0 .. x_{M-1}``,
            inertial, ``M <= N + 1``.

        Returns
        -------
        numpy.ndarray, shape (M, 8)
            A new array.
        """
        return states + self._forced(self.horizontal.disturbance, len(states))

    def thrust(self, dT: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
        """The vertical command ``dT - d^`` [N] that cancels the force bias (``B_d = B``).

        Parameters
        ----------
        dT : float or numpy.ndarray, shape (count,)
            The LQT's thrust deviations [N] (eq. 19), a float for one vehicle.

        Returns
        -------
        float or numpy.ndarray, shape (count,)
            The corrected deviations [N].
        """
        return dT - self.vertical_disturbance

    def applied(
        self,
        moments: NDArray[np.float64],
        psi: float | NDArray[np.float64],
        dT: float | NDArray[np.float64],
    ) -> None:
        """Propagate both observers with what was commanded.

        The moments are turned into the inertial frame the observers work in
        (the normalised model is the same in every frame, :mod:`formctl.yawframe`).

        Parameters
        ----------
        moments : numpy.ndarray, shape (2,) or (count, 2)
            The body ``[M~theta, M~phi]`` [m/s^4] of the MPC's plan (its first
            control, in the yaw frame).
        psi : float or numpy.ndarray, shape (count,)
            The yaws [rad] of the vehicles' frames.
        dT : float or numpy.ndarray, shape (count,)
            The vertical command actually sent [N]
            (:meth:`formctl.strategy.ControllerSettings.applied_dT` of the thrust sent).

        Raises
        ------
        DimensionError
            If a shape does not match the layer's ``count``.
        """
        self.horizontal.predict(to_inertial(moments, psi))
        self.vertical.predict(np.asarray(dT, dtype=float)[..., None])

    def reset(self) -> None:
        """Forget both estimates."""
        self.horizontal.reset()
        self.vertical.reset()

    def fresh(self, count: int | None = None) -> OffsetFree:
        """A new layer of the same design with no estimate yet, for ``count`` vehicles.

        The filters, gains and corrections are shared, read-only by use; only
        the estimates are per vehicle.  Building one costs two Kalman designs
        (``dlqe``), so a formation of identical vehicles builds it once.

        Parameters
        ----------
        count : int, optional
            How many vehicles the new layer holds; default as many as this one.

        Returns
        -------
        OffsetFree
            A new layer; this one is unchanged.

        Raises
        ------
        ValueError, TypeError
            If ``count`` is not an integer >= 1.
        """
        out = copy.copy(self)
        out.horizontal = self.horizontal.fresh(count)
        out.vertical = self.vertical.fresh(count)
        out.count = out.horizontal.count
        return out


def _horizontal_augmented(
    params: QuadrotorParams, dt: float
) -> tuple[ct.StateSpace, NDArray[np.float64]]:
    """The ZOH model of eq. (44) and its disturbance input, discretised together."""
    import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

    sys = horizontal(params)
    Bd_c = np.zeros((8, 2))
    Bd_c[_VELOCITY_ROWS, (0, 1)] = 1.0
    aug = ct.ss(sys.A, np.hstack([sys.B, Bd_c]), np.eye(8), np.zeros((8, 4)))
    d = discretize(aug, dt)
    model = ct.ss(d.A, d.B[:, :2], np.eye(8), np.zeros((8, 2)), dt)
    return model, np.asarray(d.B[:, 2:])
