"""Pinocchio's dynamics of a tree model, in the forms pdg_pin needs them.

- :func:`mass_matrix`: M(q) from CRBA, symmetrised (CRBA fills the upper triangle only);
- :func:`gravity_trajectory`: G(q_k) for every configuration of a run, in one
  ``rneaInParallel`` call (RNEA at zero velocity and acceleration; one call for the
  run rather than one per sample);
- :func:`default_threads`: the threads of Pinocchio's parallel algorithms;
- :func:`is_vector_space`: whether a model's configurations are its coordinates.
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

#: Threads of Pinocchio's parallel algorithms (the machine's cores, at most this many).
MAX_THREADS = 8


def default_threads() -> int:
    """The machine's cores, at most :data:`MAX_THREADS`."""
    return min(os.cpu_count() or 1, MAX_THREADS)


def is_vector_space(model: pin.Model) -> bool:
    """True when every joint's configuration is its coordinate (nq == nv): there
    pin.integrate(q, w) is exactly q + w."""
    return bool(model.nq == model.nv)


def mass_matrix(model: pin.Model, data: pin.Data, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """M(q), shape (nv, nv) [kg m^2 / kg], symmetric."""
    upper = pin.crba(model, data, q)
    return np.triu(upper) + np.triu(upper, 1).T


def gravity_trajectory(model: pin.Model, q: NDArray[np.float64], threads: int | None = None) -> NDArray[np.float64]:
    """G(q_k) for every row of q (N, nq) -> (N, nv) [N m or N]."""
    threads = threads or default_threads()
    pool = pin.ModelPool(model, threads)
    q = np.ascontiguousarray(q)
    zeros = np.zeros((q.shape[0], model.nv))
    out = np.empty((q.shape[0], model.nv))
    pin.rneaInParallel(threads, pool, q.T, zeros.T, zeros.T, out.T)
    return out
