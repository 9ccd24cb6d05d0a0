"""Numerical kernels on a Pinocchio tree, without any notion of a robot or a task.

- :mod:`.dynamics`: Pinocchio's M (symmetrised CRBA) and G along a run;
- :mod:`.tree`: an open chain's kinematics and dynamics terms for many configurations at
  once (M, dM/dq, dG/dq and its derivatives, the Christoffel symbols);
- :mod:`.coupled`: the same under a constant coupling matrix S (mimic joints);
- :mod:`.ascent`: Newton and quasi-Newton ascent in a box.
"""
