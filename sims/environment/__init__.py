"""The environment block of the closed loop: the air the vehicles fly in, what they sense.

* :mod:`~sims.environment.wind`: the ``[wind]`` section,
  :class:`~sims.environment.wind.WindSettings`, and the wind series of a run
  (mean wind, 1-cosine gusts, Dryden turbulence);
* :mod:`~sims.environment.sensors`: sensor noise on the states the
  controllers see (``[sensors]``).
"""
