"""The robot as loaded and the dynamics of its tuned coordinates.

:mod:`.robot` holds :class:`~.robot.Robot` and ``load_robot``; :mod:`.mechanism` the
``Mechanism`` protocol and the open tree's; :mod:`.coupling` mimic joints following their
masters; :mod:`.closed_chain` a loop closure's kinematics, :mod:`.closed_chain_mechanism`
its reduced dynamics on the actuated joints and :mod:`.closed_chain_batch` those for many
configurations at once. The model knows nothing of bounds, gains or simulation.
"""

from .closed_chain import ClosedChain
from .closed_chain_mechanism import ClosedChainMechanism
from .mechanism import Mechanism, TreeMechanism

__all__ = [
    "ClosedChain",
    "ClosedChainMechanism",
    "Mechanism",
    "TreeMechanism",
]
