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

from drake_teleop.common.config_io import load_typed_text, load_yaml_data, read_yaml_text
from drake_teleop.common.io import write_text_atomic
from drake_teleop.tasks.schema import TaskError, is_task_data, load_task, task_names, task_path
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import (
    SceneError,
    ValveSceneConfig,
)
from drake_teleop.tasks.valve.scene.task_scene import scene_from_task

__all__ = ["SCENE_DIR", "load_scene", "save_scene", "scene_names"]

#: The shipped scenes (``drake-teleop valve --scene NAME``).
SCENE_DIR = Path(__file__).with_name("scenes")


def scene_names() -> list[str]:
    """Names of the scenes shipped with the package."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))


def load_scene(name_or_file: str | os.PathLike = "default") -> ValveSceneConfig:
    """Load a shipped scene or task by name, or a scene or task file by path, and check it.

    A task (:mod:`drake_teleop.tasks.schema`: a shipped task's name, or a YAML file with
    ``objects``, a ``plan`` or ``success``) becomes its valve scene through
    :func:`~drake_teleop.tasks.valve.scene.task_scene.scene_from_task`.

    Raises:
        SceneError: unknown name, unreadable file, wrong schema, a task the valve runner
            cannot run, or a bad scene.
    """
    s = str(name_or_file)
    path = Path(s)
    if not path.suffix and not path.exists():
        path = SCENE_DIR / f"{s}.yaml"
        if not path.is_file():
            if s in task_names():
                return _scene_of_task(task_path(s))
            raise SceneError(
                f"unknown valve scene {s!r}; shipped scenes: {scene_names()}, shipped tasks: "
                f"{task_names()} (or give a path to a scene or task file)"
            )
    text = read_yaml_text(path, what="valve scene", error=SceneError)
    if is_task_data(load_yaml_data(text, str(path), what="valve scene", error=SceneError)):
        return _scene_of_task(path)
    scene = load_typed_text(ValveSceneConfig, text, str(path), what="valve scene", error=SceneError)
    try:
        check_scene(scene)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
    return scene


def _scene_of_task(path: Path) -> ValveSceneConfig:
    """The checked valve scene of the task file ``path``."""
    try:
        scene = scene_from_task(load_task(path))
    except TaskError as e:
        # The messages of load_task name the file; scene_from_task's do not.
        text = str(e)
        raise SceneError(text if text.startswith(str(path)) else f"{path}: {text}") from None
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
