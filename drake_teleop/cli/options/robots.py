"""The ``--local-robot`` / ``--remote-robot`` options shared by ``valve`` and ``bilateral``."""

from __future__ import annotations

import argparse

from drake_teleop.robots import load_robot


def add_robot_arguments(parser: argparse.ArgumentParser, *, default: str | None) -> None:
    """Adds ``--local-robot NAME|FILE`` and ``--remote-robot NAME|FILE``."""
    shown = f"default: {default}" if default else "default: the config's, else panda"
    for side in ("local", "remote"):
        parser.add_argument(
            f"--{side}-robot",
            default=default,
            metavar="NAME|FILE",
            help=f"the {side} robot: a shipped robot (drake-teleop robots) or a robot YAML "
            f"file ({shown})",
        )


def load_side_robots(args: argparse.Namespace) -> dict:
    """``{"local": RobotConfig, "remote": RobotConfig}`` for the sides given on the command
    line (a side left out is absent).

    Raises:
        RobotError: an unknown name or a bad file (one line, naming it).
    """
    robots = {}
    for side in ("local", "remote"):
        name = getattr(args, f"{side}_robot")
        if name is not None:
            robots[side] = load_robot(name)
    return robots
