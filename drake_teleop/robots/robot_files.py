"""The robot YAML files: the shipped ones (``drake_teleop/robots/<name>.yaml``) and
:func:`load_robot`, which reads one by name or path and checks it against its model."""

import os
from pathlib import Path

from drake_teleop.common.config_io import load_typed
from drake_teleop.robots.robot_config import RobotConfig, RobotError
from drake_teleop.robots.robot_kinematics import check_robot

#: The shipped robot configs live next to this module.
ROBOT_DIR = Path(__file__).resolve().parent


def robot_names() -> list[str]:
    """Names of the robots shipped with the package (``drake_teleop/robots/*.yaml``)."""
    return sorted(p.stem for p in ROBOT_DIR.glob("*.yaml"))


def load_robot(name_or_file: str | os.PathLike, *, check: bool = True) -> RobotConfig:
    """A shipped robot by name, or a robot YAML file by path.

    Args:
        name_or_file: ``"panda"``, ``"arm6"``, ... (:func:`robot_names`) or a path.
        check: also parse the model and check the config against it
            (:func:`~drake_teleop.robots.robot_kinematics.check_robot`).

    Raises:
        RobotError: unknown name, missing or unreadable file, wrong schema, a bad field.
    """
    s = os.fspath(name_or_file)
    path = Path(s)
    if not path.suffix and not path.exists():
        path = ROBOT_DIR / f"{s}.yaml"
        if not path.is_file():
            raise RobotError(
                f"unknown robot {s!r}; shipped robots: {robot_names()} "
                "(or give a path to a robot YAML file)"
            )
    if not path.is_file():
        raise RobotError(f"no robot file at {path}")
    # Unknown keys and wrong types (Drake's schema check) and a NaN or inf in any field.
    config = load_typed(RobotConfig, path, what="robot config", error=RobotError)
    try:
        config.validate()
    except RobotError as e:
        raise RobotError(f"{path}: {e}") from None
    if check:
        try:
            check_robot(config)
        except RobotError as e:
            raise RobotError(f"{path}: {e}") from None
    return config


__all__ = ["ROBOT_DIR", "load_robot", "robot_names"]
