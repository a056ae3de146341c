"""The plant block of the closed loop: the vehicles' dynamics, one control period at a time.

* :mod:`~sims.plants.interface`: what the runner needs of a plant
  (:class:`~sims.plants.interface.PlantInterface`) and the factory that picks
  one from a scenario's ``[plant]`` section (:func:`~sims.plants.interface.make_plant`);
* :mod:`~sims.plants.plant`: our 6DOF plant, eqs. 3-12 integrated with RK4;
* :mod:`~sims.plants.airframe`: the true vehicle it flies when that differs
  from the design model (scales, drag, motor lag, rotor limits);
* :mod:`~sims.plants.compiled`: the period function compiled to native code;
* :mod:`sims.plants.rotorpy`: RotorPy's multirotor and wind models, the
  second plant (the optional extra ``formctl[rotorpy]``).
"""
