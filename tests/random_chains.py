"""Serial chains written as URDF for the bounds tests, from a seed (not shipped).

- :func:`random_chain`: random masses, centre-of-mass offsets, inertias, joint axes and
  placements; revolute (random ranges or a full turn), continuous and prismatic joints.
- :func:`random_coupled_chain`: the same with mimic joints following earlier ones.
- :func:`planar_chain`: the shipped planar arms' convention (``tools/generate_models.py``)
  at any length: every joint about +x, point masses at the link tips, so
  ``k_gi = n g sum_{j >= i} (sum_{k >= j} m_k) l_j`` in closed form (paper eq. 46).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pdg_pin import load_robot
from tools.generate_models import PlanarArm, planar_arm_urdf

G = 9.81


def _f(x: float) -> str:
    return repr(float(x))


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_chain_urdf(seed: int, n: int, *, prismatic: bool = True) -> str:
    """URDF text of a random serial chain of n joints (see the module docstring)."""
    rng = np.random.default_rng(seed)
    lines = ['<?xml version="1.0"?>', f'<robot name="random{seed}">', '  <link name="base"/>']
    parent = "base"
    for i in range(n):
        kind = str(
            rng.choice(["revolute", "revolute", "continuous", "prismatic"] if prismatic else ["revolute", "continuous"])
        )
        axis = _unit(rng)
        xyz = rng.uniform(-0.4, 0.4, 3)
        rpy = rng.uniform(-math.pi, math.pi, 3)
        if kind == "revolute":
            if rng.random() < 0.3:
                lo, hi = -math.pi, math.pi
            else:
                lo = rng.uniform(-2.5, 0.0)
                hi = rng.uniform(0.2, 2.5)
            limit = f'<limit lower="{_f(lo)}" upper="{_f(hi)}" effort="100" velocity="2"/>'
        elif kind == "prismatic":
            lo, hi = rng.uniform(-0.3, 0.0), rng.uniform(0.05, 0.3)
            limit = f'<limit lower="{_f(lo)}" upper="{_f(hi)}" effort="100" velocity="1"/>'
        else:
            limit = '<limit effort="100" velocity="2"/>'
        mass = rng.uniform(0.2, 3.0)
        com = rng.uniform(-0.3, 0.3, 3)
        a, b, c = rng.uniform(0.001, 0.03, 3)
        principal = (a + b, b + c, a + c)  # meets the triangle inequality
        lines += [
            f'  <joint name="j{i}" type="{kind}">',
            f'    <parent link="{parent}"/><child link="l{i}"/>',
            f'    <origin xyz="{_f(xyz[0])} {_f(xyz[1])} {_f(xyz[2])}" rpy="{_f(rpy[0])} {_f(rpy[1])} {_f(rpy[2])}"/>',
            f'    <axis xyz="{_f(axis[0])} {_f(axis[1])} {_f(axis[2])}"/>',
            f"    {limit}",
            "  </joint>",
            f'  <link name="l{i}"><inertial>',
            f'    <origin xyz="{_f(com[0])} {_f(com[1])} {_f(com[2])}" rpy="{_f(rng.uniform(-3, 3))} {_f(rng.uniform(-3, 3))} 0"/>',
            f'    <mass value="{_f(mass)}"/>',
            f'    <inertia ixx="{_f(principal[0])}" iyy="{_f(principal[1])}" izz="{_f(principal[2])}" ixy="0" ixz="0" iyz="0"/>',
            "  </inertial></link>",
        ]
        parent = f"l{i}"
    lines += ["</robot>", ""]
    return "\n".join(lines)


def random_coupled_chain_urdf(seed: int, n: int) -> str:
    """:func:`random_chain_urdf` with mimic couplings: each joint after the first follows
    an earlier independent joint with probability 0.4 (at least one does), with a random
    multiplier (0.3-1.5 in size, either sign) and offset."""
    rng = np.random.default_rng(seed + 5000)
    blocks = random_chain_urdf(seed, n).split("  </joint>")
    masters: list[int] = [0]
    followers = [k for k in range(1, n) if rng.random() < 0.4] or [int(rng.integers(1, n))]
    for k in range(1, n):
        if k not in followers:
            masters.append(k)
            continue
        master = int(rng.choice([m for m in masters if m < k]))
        multiplier = rng.uniform(0.3, 1.5) * rng.choice([-1.0, 1.0])
        blocks[k] += (
            f'    <mimic joint="j{master}" multiplier="{_f(multiplier)}" offset="{_f(rng.uniform(-0.3, 0.3))}"/>\n'
        )
        # a continuous master of a non-integer follower has no box that holds every posture
        # (the certificate refuses it): give it a one-turn range
        blocks[master] = (
            blocks[master]
            .replace('type="continuous"', 'type="revolute"')
            .replace(
                '<limit effort="100" velocity="2"/>',
                f'<limit lower="{_f(-np.pi)}" upper="{_f(np.pi)}" effort="100" velocity="2"/>',
            )
        )
    return "  </joint>".join(blocks)


def random_coupled_chain(directory: Path, seed: int, n: int):
    path = Path(directory) / f"coupled{seed}.urdf"
    path.write_text(random_coupled_chain_urdf(seed, n))
    return load_robot(str(path))


def random_chain(directory: Path, seed: int, n: int, *, prismatic: bool = True):
    path = Path(directory) / f"random{seed}.urdf"
    path.write_text(random_chain_urdf(seed, n, prismatic=prismatic))
    return load_robot(str(path))


def planar_chain(directory: Path, n: int, seed: int = 0):
    """A planar chain of n links (lengths 0.1-0.5 m, masses 0.2-2 kg) and its closed-form k_gi."""
    rng = np.random.default_rng(seed)
    lengths, masses = rng.uniform(0.1, 0.5, n), rng.uniform(0.2, 2.0, n)
    arm = PlanarArm(
        name=f"chain{n}", source=f"a random planar chain (seed {seed})", lengths=tuple(lengths), masses=tuple(masses)
    )
    path = Path(directory) / f"chain{n}.urdf"
    path.write_text(planar_arm_urdf(arm))
    k_gi = np.array([n * G * sum(masses[j:].sum() * lengths[j] for j in range(i, n)) for i in range(n)])
    return load_robot(str(path)), k_gi
