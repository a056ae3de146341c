"""The shared validators: every message names the argument and the problem."""

from __future__ import annotations

import numpy as np
import pytest

from solvers.exceptions import DefinitenessError, DimensionError, NonFiniteError
from solvers.validation import (
    as_array,
    as_matrix,
    as_positive_definite,
    as_positive_int,
    as_positive_scalar,
    as_psd,
    as_square,
    check_symmetric,
)


def test_as_array_shape_and_type():
    assert as_array("x", [1, 2, 3], shape=(3,)).dtype == float
    with pytest.raises(DimensionError, match=r"x must have shape \(4,\), got shape \(3,\)"):
        as_array("x", [1, 2, 3], shape=(4,))
    with pytest.raises(DimensionError, match=r"x must have shape \(any, 2\), got shape \(3, 3\)"):
        as_array("x", np.ones((3, 3)), shape=(None, 2))
    with pytest.raises(DimensionError, match="x must have shape 2-D"):
        as_array("x", [1.0], ndim=2)
    with pytest.raises(TypeError, match="x must be a real numeric array, got str"):
        as_array("x", "abc")
    with pytest.raises(TypeError, match="x must be a real numeric array, got dict"):
        as_array("x", {"a": 1})
    with pytest.raises(TypeError, match="x must be real, got complex"):
        as_array("x", [1 + 1j])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_as_array_rejects_non_finite(bad):
    with pytest.raises(NonFiniteError, match="x0 must be finite"):
        as_array("x0", [0.0, bad])
    assert np.isnan(as_array("x0", [0.0, bad], finite=False)).any() == np.isnan(bad)


def test_as_matrix_and_square():
    assert as_matrix("A", np.eye(2), shape=(2, 2)).shape == (2, 2)
    assert as_square("R", 0.5).shape == (1, 1)
    with pytest.raises(DimensionError, match=r"R must be a square matrix, got shape \(2, 3\)"):
        as_square("R", np.ones((2, 3)))
    with pytest.raises(DimensionError, match=r"Q must have shape \(3, 3\), got shape \(2, 2\)"):
        as_square("Q", np.eye(2), 3)


def test_symmetry_is_relative_to_the_norm():
    big = 1e8 * np.array([[1.0, 1.0], [1.0 + 1e-13, 1.0]])  # round-off-level asymmetry
    assert np.array_equal(check_symmetric("Q", big), check_symmetric("Q", big).T)
    with pytest.raises(DefinitenessError, match=r"Q must be symmetric; \|\|Q - Q\^T\|\|"):
        check_symmetric("Q", np.array([[1.0, 0.1], [0.0, 1.0]]))


def test_definiteness_messages_report_the_smallest_eigenvalue():
    with pytest.raises(
        DefinitenessError,
        match=r"R must be symmetric positive definite \(smallest eigenvalue -0.2\)",
    ):
        as_positive_definite("R", np.diag([1.0, -0.2]))
    with pytest.raises(DefinitenessError, match="R must be symmetric positive definite"):
        as_positive_definite("R", np.diag([1.0, 0.0]))
    with pytest.raises(
        DefinitenessError,
        match=r"Q must be symmetric positive semidefinite \(smallest eigenvalue -1",
    ):
        as_psd("Q", np.diag([1.0, -1.0]))
    np.testing.assert_array_equal(as_psd("Q", np.diag([1.0, 0.0])), np.diag([1.0, 0.0]))


def test_scalars_and_integers():
    assert as_positive_scalar("dt", 0.1) == 0.1
    assert as_positive_scalar("d", 0, allow_zero=True) == 0.0
    with pytest.raises(ValueError, match=r"dt must be > 0, got -0.1"):
        as_positive_scalar("dt", -0.1)
    with pytest.raises(ValueError, match=r"dt must be > 0, got 0.0"):
        as_positive_scalar("dt", 0.0)
    with pytest.raises(NonFiniteError, match="dt must be finite"):
        as_positive_scalar("dt", float("nan"))
    with pytest.raises(TypeError, match="dt must be a real number, got str"):
        as_positive_scalar("dt", "0.1")
    with pytest.raises(TypeError, match="dt must be a real number, got bool"):
        as_positive_scalar("dt", True)
    assert as_positive_int("horizon", 3) == 3
    assert as_positive_int("horizon", np.int64(3)) == 3
    with pytest.raises(ValueError, match="horizon must be >= 1, got 0"):
        as_positive_int("horizon", 0)
    with pytest.raises(TypeError, match="horizon must be an integer, got float"):
        as_positive_int("horizon", 2.0)
    with pytest.raises(TypeError, match="horizon must be an integer, got bool"):
        as_positive_int("horizon", True)
