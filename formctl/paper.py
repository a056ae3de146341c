"""Every number the paper gives, in one place, each cited to its source.

Source: Hsu, Chen et al., "Quadrotor Formation Strategies Based on Distributed
Consensus and Model Predictive Controls" (the paper).  Values the paper does
*not* give (rotor torque coefficient, yaw gains, formation spacing, default
climb rate, waypoint radii, Figure 12's coordinates) are chosen elsewhere and
documented where they are chosen; they are deliberately absent here.

Weights are stored as plain tuples so that nothing here can be mutated; build
matrices with :func:`numpy.diag` or the helpers below, which return new arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "ARM_LENGTH",
    "CIRCLE_CLIMB_RATE",
    "CIRCLE_TOP_ALTITUDE",
    "CONSENSUS_GAINS",
    "FINAL_DESCENT_RATE",
    "FOLLOWER_H_P_DECIMALS",
    "FOLLOWER_H_P_PRINTED",
    "FOLLOWER_H_Q_DIAG",
    "FOLLOWER_H_R_DIAG",
    "FOLLOWER_V_P_DIAG",
    "FOLLOWER_V_Q_DIAG",
    "FOLLOWER_V_R",
    "GRAVITY",
    "IXX",
    "IYY",
    "IZZ",
    "LEADER_H_Q_DIAG",
    "LEADER_H_R_DIAG",
    "LEADER_V_P_DIAG",
    "LEADER_V_Q_DIAG",
    "LEADER_V_R",
    "MASS",
    "N_FOLLOWERS",
    "N_WAYPOINTS",
    "SAMPLE_TIME",
    "TERRAIN_ALTITUDE",
    "TERRAIN_CLIMB_RATE",
    "TERRAIN_DESCENT_RATE",
    "TILT_LIMIT_DEG",
    "follower_horizontal_weights",
    "follower_vertical_weights",
    "leader_horizontal_weights",
    "leader_vertical_weights",
]

# --- Table 4: parameters of the quadrotor --------------------------------
MASS = 1.5  #: m [kg], Table 4
GRAVITY = 9.807  #: g [m/s^2], Table 4
ARM_LENGTH = 0.225  #: L [m], Table 4
IXX = 0.022  #: I_xx [kg m^2], Table 4
IYY = 0.022  #: I_yy [kg m^2], Table 4
IZZ = 0.0018  #: I_zz [kg m^2], Table 4

# --- Section 6.1: sampling ------------------------------------------------
SAMPLE_TIME = 0.1  #: control period and discretisation step [s], Section 6.1

# --- Section 8: tilt envelope ---------------------------------------------
TILT_LIMIT_DEG = 25.0  #: acceptable ``|roll|``, ``|pitch|`` [deg], Section 8

# --- Eq. (45): leader horizontal QP, normalised 8-state model ------------
LEADER_H_Q_DIAG = (1.0,) * 8  #: Q = I_8, eq. (45)
LEADER_H_R_DIAG = (0.5, 0.5)  #: R = 0.5 I_2, eq. (45); P from the DARE (Section 7.1, Ref. [18])

# --- Eq. (46): leader vertical LQT, state [h, w] --------------------------
LEADER_V_Q_DIAG = (3.0, 10.0)  #: Q = diag(3, 10), eq. (46)
LEADER_V_P_DIAG = (3.0, 10.0)  #: P = Q, eq. (46)
LEADER_V_R = 0.5  #: R = 0.5, eq. (46)

# --- Eq. (47): follower consensus gains on the blocks of eq. (41) ---------
CONSENSUS_GAINS = (13.0, 30.0, 60.0, 5.0)  #: (beta_1, beta_2, beta_3, beta_4), eq. (47)

# --- Eq. (48): follower horizontal QP -------------------------------------
FOLLOWER_H_Q_DIAG = (1.0,) * 8  #: Q = I_8, eq. (48)
FOLLOWER_H_R_DIAG = (0.3, 0.3)  #: R = 0.3 I_2, eq. (48)

#: The terminal weight P printed in eq. (48), row by row, *as printed*.
#: It is a reference for tests only: the code computes P from the DARE.  The
#: printed (5,3)/(6,4) entries read 57.3114, a typo for the symmetric
#: 57.3341 of entries (3,5)/(4,6) (see docs/paper-notes.md).
FOLLOWER_H_P_PRINTED = (
    (28.8987, 0, 35.3119, 0, 22.1493, 0, 5.5294, 0),
    (0, 28.8987, 0, 35.3119, 0, 22.1493, 0, 5.5294),
    (35.3119, 0, 78.6321, 0, 57.3341, 0, 15.6844, 0),
    (0, 35.3119, 0, 78.6321, 0, 57.3341, 0, 15.6844),
    (22.1493, 0, 57.3114, 0, 62.9640, 0, 19.4694, 0),
    (0, 22.1493, 0, 57.3114, 0, 62.9640, 0, 19.4694),
    (5.5294, 0, 15.6844, 0, 19.4694, 0, 12.6822, 0),
    (0, 5.5294, 0, 15.6844, 0, 19.4694, 0, 12.6822),
)
#: Number of decimals printed in eq. (48).
FOLLOWER_H_P_DECIMALS = 4

# --- Eq. (49): follower vertical LQT --------------------------------------
FOLLOWER_V_Q_DIAG = (3.0, 10.0)  #: Q = diag(3, 10), eq. (49)
FOLLOWER_V_P_DIAG = (3.0, 10.0)  #: P = Q, eq. (49)
FOLLOWER_V_R = 0.5  #: R = 0.5, eq. (49)

# --- Section 7.2: the comprehensive maneuver ------------------------------
N_FOLLOWERS = 3  #: one leader and three followers, Section 6 / Fig. 1b
TERRAIN_ALTITUDE = 20.0  #: climb target from WP5 [m], Section 7.2
TERRAIN_CLIMB_RATE = 4.0  #: [m/s] from WP5, Section 7.2
TERRAIN_DESCENT_RATE = -4.0  #: [m/s] from WP7 to 0 m, Section 7.2
CIRCLE_CLIMB_RATE = 0.45  #: [m/s] on WP15-32, Section 7.2
CIRCLE_TOP_ALTITUDE = 60.0  #: [m], Section 7.2
FINAL_DESCENT_RATE = -2.0  #: [m/s] from WP38 to 0 m, Section 7.2
N_WAYPOINTS = 47  #: Section 7.2


def leader_horizontal_weights() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The leader's horizontal QP weights, eq. (45).

    Returns
    -------
    Q : numpy.ndarray, shape (8, 8)
        ``I_8``, on the normalised state of eq. (43).
    R : numpy.ndarray, shape (2, 2)
        ``0.5 I_2``.  ``P`` comes from the DARE (Section 7.1, Ref. [18]).
    """
    return np.diag(LEADER_H_Q_DIAG), np.diag(LEADER_H_R_DIAG)


def follower_horizontal_weights() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The followers' horizontal QP weights, eq. (48).

    Returns
    -------
    Q : numpy.ndarray, shape (8, 8)
        ``I_8``, on the normalised state of eq. (43).
    R : numpy.ndarray, shape (2, 2)
        ``0.3 I_2``.  ``P`` comes from the DARE; the printed one is
        :data:`FOLLOWER_H_P_PRINTED`.
    """
    return np.diag(FOLLOWER_H_Q_DIAG), np.diag(FOLLOWER_H_R_DIAG)


def leader_vertical_weights() -> tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]
]:
    """The leader's vertical LQT weights, eq. (46).

    Returns
    -------
    Q : numpy.ndarray, shape (2, 2)
        ``diag(3, 10)`` on ``[h, w]`` (eq. 38).
    R : numpy.ndarray, shape (1, 1)
        ``0.5``.
    P : numpy.ndarray, shape (2, 2)
        ``P = Q``.
    """
    return np.diag(LEADER_V_Q_DIAG), np.array([[LEADER_V_R]]), np.diag(LEADER_V_P_DIAG)


def follower_vertical_weights() -> tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]
]:
    """The followers' vertical LQT weights, eq. (49).

    Returns
    -------
    Q : numpy.ndarray, shape (2, 2)
        ``diag(3, 10)`` on ``[h, w]`` (eq. 38).
    R : numpy.ndarray, shape (1, 1)
        ``0.5``.
    P : numpy.ndarray, shape (2, 2)
        ``P = Q``.
    """
    return np.diag(FOLLOWER_V_Q_DIAG), np.array([[FOLLOWER_V_R]]), np.diag(FOLLOWER_V_P_DIAG)
