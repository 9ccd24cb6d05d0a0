"""Sweeps: many closed-loop runs over a grid of model errors and gains, on any executor.

``sweep(robot, method, params={...}, qd=...)`` simulates one cell per point of the grid,
the controller on the nominal model and the plant perturbed (:mod:`.parameters` lists
what can vary), and returns a :class:`SweepResult`; :func:`write_sweep` writes
``sweep.csv``, ``sweep.json`` and a figure. The cells run on a process pool by default,
or on any ``concurrent.futures.Executor`` (Dask's ``Client.get_executor()``).
"""

from .files import sweep_figure, write_sweep
from .parameters import (
    MAX_CELLS,
    PARAMETERS,
    Grid,
    Parameter,
    grid,
    parse_param,
    parse_params,
)
from .plant import attachment_frame, perturbed_model, perturbed_robot, static_error
from .result import SweepResult
from .runner import SweepRequest, check_sweep, sweep

__all__ = [
    "MAX_CELLS",
    "PARAMETERS",
    "Grid",
    "Parameter",
    "SweepRequest",
    "SweepResult",
    "attachment_frame",
    "check_sweep",
    "grid",
    "parse_param",
    "parse_params",
    "perturbed_model",
    "perturbed_robot",
    "static_error",
    "sweep",
    "sweep_figure",
    "write_sweep",
]
