"""meshcat, imported when a view is made (``import pdg_pin`` starts nothing).

pdg_pin relies on meshcat 0.3.2 (pinned in pyproject.toml): its server's scene tree
(:mod:`meshcat.servers.tree`), which :mod:`pdg_pin.views.recorder` replays as the server
would, and its viewer's JavaScript API (``MeshCat.Viewer``, ``handle_command_bytearray``,
``viewer.animator``, ``viewer.camera``, ``viewer.controls``), which the pages drive.
``tests/views/test_views_meshcat.py`` fails when either changes.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from types import ModuleType

from ..exceptions import PdgError

#: The meshcat release the recorder and the pages were written against.
MESHCAT_VERSION = "0.3.2"
_INSTALL_HINT = f"pip install meshcat=={MESHCAT_VERSION} (or pip install pdg_pin, which depends on it)"
#: meshcat's bundled viewer (three.js and all), inlined into every exported page.
_VIEWER_SCRIPT = Path("viewer", "dist", "main.min.js")


def meshcat() -> ModuleType:
    """The meshcat package with the submodules pdg_pin uses, or a :class:`PdgError` with
    an install hint."""
    try:
        with warnings.catch_warnings():  # meshcat 0.3.2's server module uses a deprecated zmq API
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat as mc
            import meshcat.animation
            import meshcat.geometry
            import meshcat.servers.tree
            import meshcat.transformations
    except ImportError as exc:  # pragma: no cover - meshcat is a dependency
        raise PdgError(f"the 3-D view needs meshcat ({exc}); {_INSTALL_HINT}") from None
    return mc


def viewer_script() -> str:
    """The JavaScript of meshcat's viewer (~0.85 MB), as shipped with the package."""
    return (Path(str(meshcat().__file__)).parent / _VIEWER_SCRIPT).read_text(encoding="utf-8")
