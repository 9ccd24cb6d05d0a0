"""Gains from the bounds: the rules of Table 2 and their stability conditions.

:mod:`.conditions` evaluates the conditions, :mod:`.rules` holds the rules as objects
(``Method1`` ... ``Method4``, ``Manual``), :mod:`.gains` the ``tune`` function and its result
``Gains``.
"""

from .conditions import Condition
from .rules import BandwidthFloor

__all__ = [
    "BandwidthFloor",
    "Condition",
]
