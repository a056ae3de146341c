"""QuadrotorParams, the paper's constants and discretisation."""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import pytest
import scipy.linalg
from tolerances import TOL

from formctl import paper
from formctl.discretization import discretize
from formctl.models import vertical
from formctl.params import QuadrotorParams


def test_defaults_are_table_4():
    p = QuadrotorParams()
    # Source: Table 4 of the paper.
    assert (p.m, p.g, p.L, p.Ixx, p.Iyy, p.Izz) == (1.5, 9.807, 0.225, 0.022, 0.022, 0.0018)
    assert p.hover_thrust == pytest.approx(1.5 * 9.807)


def test_params_are_frozen_and_validated():
    p = QuadrotorParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.m = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError, match=r"m must be > 0, got -1.0"):
        QuadrotorParams(m=-1.0)
    with pytest.raises(ValueError, match=r"Izz must be > 0, got 0.0"):
        QuadrotorParams(Izz=0.0)
    with pytest.raises(TypeError, match="k_tau must be a real number, got str"):
        QuadrotorParams(k_tau="0.01")  # type: ignore[arg-type]


def test_paper_weights_have_the_printed_values():
    Q, R = paper.follower_horizontal_weights()
    np.testing.assert_array_equal(Q, np.eye(8))
    np.testing.assert_array_equal(R, 0.3 * np.eye(2))
    Q, R = paper.leader_horizontal_weights()
    np.testing.assert_array_equal(R, 0.5 * np.eye(2))
    for Qv, Rv, Pv in (paper.leader_vertical_weights(), paper.follower_vertical_weights()):
        np.testing.assert_array_equal(Qv, np.diag([3.0, 10.0]))
        np.testing.assert_array_equal(Pv, Qv)
        assert Rv.shape == (1, 1)
        assert Rv[0, 0] == 0.5
    assert paper.CONSENSUS_GAINS == (13.0, 30.0, 60.0, 5.0)
    assert paper.SAMPLE_TIME == 0.1


def test_discretize_matches_the_matrix_exponential():
    sysc = vertical()
    sysd = discretize(sysc, 0.1)
    n, m = sysc.A.shape[0], sysc.B.shape[1]
    # Source: Van Loan's block exponential for the ZOH, independent of c2d.
    blk = np.zeros((n + m, n + m))
    blk[:n, :n], blk[:n, n:] = sysc.A, sysc.B
    E = scipy.linalg.expm(0.1 * blk)
    np.testing.assert_allclose(sysd.A, E[:n, :n], atol=TOL["repeat_abs"])
    np.testing.assert_allclose(sysd.B, E[:n, n:], atol=TOL["repeat_abs"])
    assert sysd.dt == 0.1


def test_discretize_validates():
    with pytest.raises(ValueError, match=r"dt must be > 0, got -0.1"):
        discretize(vertical(), -0.1)
    with pytest.raises(TypeError, match=r"sys must be a control\.StateSpace, got ndarray"):
        discretize(np.eye(2), 0.1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="sys must be continuous-time"):
        discretize(ct.ss(np.eye(1), np.eye(1), np.eye(1), 0, 0.1), 0.1)
