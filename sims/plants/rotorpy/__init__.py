"""RotorPy as a second plant (``plant.model = "rotorpy"``, ``docs/rotorpy.md``).

* :mod:`~sims.plants.rotorpy.plant`: :class:`~sims.plants.rotorpy.plant.RotorPyPlant`,
  one RotorPy ``Multirotor`` per vehicle;
* :mod:`~sims.plants.rotorpy.frames`: the one place frames and commands are
  converted between ours (NED, FRD, Euler angles) and RotorPy's (ENU, FLU, quaternions);
* :mod:`~sims.plants.rotorpy.vehicles`: RotorPy's parameter files, the import
  guard and its install hint;
* :mod:`~sims.plants.rotorpy.wind`: RotorPy's wind models as the ``[wind]``
  source (``wind.source = "rotorpy"``).

Importing this package does not import RotorPy: the modules import it when
a RotorPy vehicle or wind is asked for.
"""
