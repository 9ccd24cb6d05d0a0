"""The shipped URDFs are the generator's output, and draw something."""

import subprocess
import sys
from pathlib import Path

import pinocchio as pin

from pdg_pin.intake.registry import shipped_models

ROOT = Path(__file__).resolve().parents[2]


def test_committed_urdfs_equal_generator_output():
    result = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "generate_models.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr


def test_shipped_models_have_visual_geometry():
    for name, path in shipped_models().items():
        model = pin.buildModelFromUrdf(str(path))
        visual = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL)
        assert visual.ngeoms >= model.nv, name
