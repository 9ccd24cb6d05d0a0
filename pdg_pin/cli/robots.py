"""``pdg robots``: the shipped and example-robot-data arms."""

from __future__ import annotations

import argparse

from ..intake.registry import example_robot_data_arms, shipped_models
from ._options import Outcome, add_common


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_common(p)


def run(args: argparse.Namespace) -> Outcome:
    shipped = {name: str(path) for name, path in shipped_models().items()}
    erd = example_robot_data_arms()
    if not args.json:
        print("Shipped models:")
        for name, path in shipped.items():
            print(f"  {name:12s} {path}")
        print("example-robot-data (fixed base):")
        print("  " + ", ".join(erd))
        print("Or give a path to any .urdf file.")
    return Outcome({"shipped": shipped, "example_robot_data": erd})
