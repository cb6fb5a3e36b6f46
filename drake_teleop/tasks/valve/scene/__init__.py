"""The valve-turning scenes of the paper's Section VII: the shipped ones (``scenes/*.yaml``),
loading (checked) and saving.

Each side (local, remote) has a robot (a Panda by default, any
:class:`~drake_teleop.robots.RobotConfig`) and a block carrying four valves; the valves stand
at different poses on the two sides. The mapping is fitted local -> remote on the four
grasp poses (one per valve, ``N_s = 1``;
:func:`~drake_teleop.tasks.valve.scene.geometry.grasp_poses`).

The schema is in :mod:`.config`, the checks in :mod:`.checks`, the geometry in
:mod:`.geometry`; trial sampling is in :mod:`drake_teleop.tasks.valve.trials`, the mappings
and their cache in :mod:`drake_teleop.tasks.valve.fits`, the operator's script in
:mod:`drake_teleop.tasks.valve.script`.
"""

import os
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed

from drake_teleop.common.config_io import load_typed
from drake_teleop.common.io import write_text_atomic
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import (
    SceneError,
    ValveSceneConfig,
)

__all__ = ["SCENE_DIR", "load_scene", "save_scene", "scene_names"]

#: The shipped scenes (``drake-teleop valve --scene NAME``).
SCENE_DIR = Path(__file__).with_name("scenes")


def scene_names() -> list[str]:
    """Names of the scenes shipped with the package."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))


def load_scene(name_or_file: str | os.PathLike = "default") -> ValveSceneConfig:
    """Load a shipped scene by name or a YAML file by path, and check it.

    Raises:
        SceneError: unknown name, unreadable file, wrong schema, or a bad scene.
    """
    s = str(name_or_file)
    path = Path(s)
    if not path.suffix and not path.exists():
        path = SCENE_DIR / f"{s}.yaml"
        if not path.is_file():
            raise SceneError(
                f"unknown valve scene {s!r}; shipped scenes: {scene_names()} "
                "(or give a path to a YAML file)"
            )
    scene = load_typed(ValveSceneConfig, path, what="valve scene", error=SceneError)
    try:
        check_scene(scene)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
    return scene


def save_scene(scene: ValveSceneConfig, path, *, overwrite: bool = False) -> Path:
    """Write ``scene`` as YAML (refuses to replace an existing file unless ``overwrite``)."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    return write_text_atomic(path, yaml_dump_typed(scene))
