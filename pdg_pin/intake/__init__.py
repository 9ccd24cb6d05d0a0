"""The URDF intake: from a file or a robot's name to a checked document and a Pinocchio model.

The single door is :mod:`.urdf` (``read_urdf``/``parse_urdf`` -> ``UrdfDocument``,
``build_model``); behind it, :mod:`.xml` (the hardened parser), :mod:`.structure` (links,
joints, numbers, the tree, mimic couplings), :mod:`.inertia`, :mod:`.meshes` (resolution and
confinement) and :mod:`.loop_closure` (pdg_pin's ``<pdg:loop_closure>`` extension).
:mod:`.registry` knows which robots load by name, :mod:`.locking` the locks and the
``tune`` selection, :mod:`.joints` the names, kinds and limits of a set of joints.
Nothing here knows a ``Robot``.
"""

from .loop_closure import LoopClosure
from .registry import robot_names

__all__ = [
    "LoopClosure",
    "robot_names",
]
