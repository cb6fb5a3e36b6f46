"""``drake-teleop robots``: the shipped robots, one line each (name, joints, reach)."""

from __future__ import annotations

import argparse

from drake_teleop.robots import arm_reach, check_robot, load_robot, robot_names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    del parser  # no options


def run(args: argparse.Namespace) -> int:
    for name in robot_names():
        config = load_robot(name)
        robot = check_robot(config)
        kind = "redundant" if robot.redundant else "non-redundant"
        print(
            f"{name:8s} {robot.num_joints} joints ({kind}), reach {arm_reach(config):.3f} m "
            f"(shoulder to flange), gripper {config.gripper}"
        )
    return 0
