"""RotorPy's wind models as the ``[wind]`` source (``wind.source = "rotorpy"``).

The ``[wind]`` keys keep their meaning; with ``source = "rotorpy"`` they are
handed to RotorPy's wind classes instead of :mod:`sims.environment.wind`'s:

* ``mean`` -> ``rotorpy.wind.default_winds.ConstantWind`` when there is no
  turbulence, else the mean of RotorPy's Dryden model;
* ``turbulence`` (a severity) -> RotorPy's Dryden model (``DrydenGust``,
  ``rotorpy.wind.dryden_utils.DrydenWind``), with the per-axis intensities
  ``sigma_u, sigma_v, sigma_w`` of MIL-F-8785C at ``altitude``
  (:func:`sims.environment.dryden.dryden_parameters`) and ``altitude`` as RotorPy's
  operating altitude (it sets RotorPy's own scale lengths);
* ``gusts`` (1-cosine) have no RotorPy counterpart and are added as ours.

RotorPy's Dryden filter differs from ours (:mod:`sims.environment.dryden`): it is driven
by *uniform* noise on ``[-1, 1]`` at every sample, with the airspeed fixed at
1 m/s and no scaling with the sample period, so the ``sigma`` it is given is
not the standard deviation it produces (``docs/rotorpy.md`` gives the
measured one).  Its turbulence axes are RotorPy's world axes (ENU), not the
mean wind's; our ``sigma_u = sigma_v`` makes that immaterial horizontally.

RotorPy draws from NumPy's global generator; the series is drawn here at
once, with that generator seeded from the run's own stream
(:meth:`sims.scenario.Scenario.rng`) and its previous state restored, so a
run stays reproducible from its seed and touches nothing outside.

``rotorpy.wind.dryden_winds`` (``DrydenGust``) and ``dryden_utils`` import
PyTorch at the top although only their batched classes use it; without
PyTorch, ``dryden_utils`` is imported with an empty placeholder module in
its place (and the placeholder removed), so the non-batched
``DrydenWind`` -- what ``DrydenGust.update`` calls -- is used as is.
"""

from __future__ import annotations

import contextlib
import importlib
import sys
import types
from collections.abc import Iterator
from typing import Any

import numpy as np

from sims.environment.dryden import dryden_parameters
from sims.plants.rotorpy.frames import Q_NED_ENU
from sims.plants.rotorpy.vehicles import require_rotorpy

__all__ = ["rotorpy_wind_series"]


@contextlib.contextmanager
def _torch_placeholder() -> Iterator[None]:
    """An empty ``torch`` in ``sys.modules`` while importing, when PyTorch is missing."""
    try:
        importlib.import_module("torch")
    except ImportError:
        pass
    else:
        yield
        return
    sys.modules["torch"] = types.ModuleType("torch")
    try:
        yield
    finally:
        del sys.modules["torch"]


def _dryden_wind_class() -> Any:
    require_rotorpy()
    with _torch_placeholder():
        module = importlib.import_module("rotorpy.wind.dryden_utils")
    return module.DrydenWind


@contextlib.contextmanager
def _seeded_global(rng: np.random.Generator) -> Iterator[None]:
    """NumPy's global generator seeded from ``rng`` inside, its old state restored after."""
    # The legacy global API on purpose: it is what RotorPy's Dryden model draws from.
    saved = np.random.get_state()  # noqa: NPY002
    np.random.seed(int(rng.integers(0, 2**32)))  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(saved)  # noqa: NPY002


def rotorpy_wind_series(
    mean: tuple[float, float, float],
    turbulence: str,
    altitude: float,
    n_steps: int,
    dt: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Mean + turbulence from RotorPy's wind classes [m/s, NED], ``(n_steps, 3)``; no gusts.

    Parameters
    ----------
    mean : (float, float, float)
        Mean wind [m/s, NED] (``wind.mean`` of
        :class:`sims.environment.wind.WindSettings`, which calls this).
    turbulence : str
        Severity (``wind.turbulence``), one of
        :data:`sims.environment.dryden.TURBULENCE_LEVELS`.
    altitude : float
        ``wind.altitude`` [m]: the intensities' altitude and RotorPy's own.
    n_steps : int
        Samples at ``t_k = k dt``.
    dt : float
        Sample period [s] (RotorPy's ``dt``).
    rng : numpy.random.Generator
        Seeds RotorPy's draws; not drawn from without turbulence.

    Returns
    -------
    numpy.ndarray, shape (n_steps, 3)
        Wind velocity [m/s, NED] at each sample.

    Raises
    ------
    PlantNotAvailableError
        If RotorPy is not installed.
    """
    require_rotorpy()
    mean_enu = Q_NED_ENU @ np.asarray(mean, dtype=float)
    out = np.empty((n_steps, 3))
    if turbulence == "none":
        from rotorpy.wind.default_winds import ConstantWind

        model = ConstantWind(*mean_enu)
        for k in range(n_steps):
            out[k] = model.update(k * dt, np.zeros(3))
        return out @ Q_NED_ENU.T
    s_u, s_v, s_w, *_ = dryden_parameters(turbulence, altitude)
    # Our u, v are horizontal, w vertical; RotorPy's axes are world x, y, z (ENU).
    sigma_enu = (s_v, s_u, s_w)
    dryden = _dryden_wind_class()(*mean_enu, *sigma_enu, altitude)
    with _seeded_global(rng):
        for k in range(n_steps):
            out[k] = dryden.getWind(dt)  # what DrydenGust(dt, ...).update(t, x) returns
    return out @ Q_NED_ENU.T
