"""The environment block of the closed loop: the air the vehicles fly in, what they sense.

* :mod:`~sims.environment.wind`: the ``[wind]`` section,
  :class:`~sims.environment.wind.WindSettings`, and the wind series of a run
  (mean wind + gusts + turbulence);
* :mod:`~sims.environment.gusts`: discrete 1-cosine gusts;
* :mod:`~sims.environment.dryden`: Dryden turbulence (MIL-F-8785C): its
  parameters and exactly discretised shaping filters;
* :mod:`~sims.environment.sensors`: sensor noise on the states the
  controllers see (``[sensors]``).
"""
