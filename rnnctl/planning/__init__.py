"""Global guidance for reaching: collision-free joint paths planned with OMPL (issue 18).

- :mod:`rnnctl.planning.validity`: which configurations a plan may pass through (the QP's
  spheres and margins, coal self-collision);
- :mod:`rnnctl.planning.ik`: goal configurations of a goal pose (damped least squares);
- :mod:`rnnctl.planning.ompl_`: RRTConnect and OMPL's path simplifier;
- :mod:`rnnctl.planning.timing`: the path time-parametrised within the velocity limits;
- :mod:`rnnctl.planning.guide`: the planned path as the controller's target.
"""
