"""Tasks as data: the task file's schema, loading (a shipped name or a file) and checks.

A task file (YAML) has a ``name``, the two sides ``local`` and ``remote`` (each its robot's
``base``, its ``objects`` and the ``frames`` on them), and the shared ``plan``, ``success``
and ``events`` (:class:`~drake_teleop.tasks.schema.config.TaskConfig`). The shipped tasks
are in ``drake_teleop/tasks/files/``. Runners convert a task into what they run (the valve
runner: :func:`drake_teleop.tasks.valve.scene.task_scene.scene_from_task`), refusing what
they cannot do.

The schema is in :mod:`.config`, the checks in :mod:`.checks` (model files: parsed by Drake
in :mod:`.model_files`), where the objects and frames are and the mapping's fit data in
:mod:`.geometry`, the success predicates judged on given poses in :mod:`.success`, and the
objects added to a side's plant in :mod:`.plant`.
"""

import os
from pathlib import Path

from drake_teleop.common.config_io import load_typed_text, load_yaml_data, read_yaml_text
from drake_teleop.common.config_paths import walk_data
from drake_teleop.common.errors import ConfigError
from drake_teleop.tasks.schema.checks import check_task
from drake_teleop.tasks.schema.config import TaskConfig, TaskError

__all__ = [
    "TASK_DIR",
    "TaskConfig",
    "TaskError",
    "check_task",
    "is_task_data",
    "load_task",
    "load_task_text",
    "task_names",
    "task_path",
]

#: The shipped task files (``<name>.yaml``).
TASK_DIR = Path(__file__).resolve().parents[1] / "files"


def task_names() -> list[str]:
    """Names of the tasks shipped with the package."""
    return sorted(p.stem for p in TASK_DIR.glob("*.yaml"))


def task_path(name_or_file: str | os.PathLike) -> Path:
    """The file of a shipped task name, or ``name_or_file`` as a path.

    Raises:
        TaskError: a name (no suffix, no such file) that is not a shipped task.
    """
    s = str(name_or_file)
    path = Path(s)
    if not path.suffix and not path.exists():
        path = TASK_DIR / f"{s}.yaml"
        if not path.is_file():
            raise TaskError(
                f"unknown task {s!r}; shipped tasks: {task_names()} (or give a path to a task file)"
            )
    return path


def is_task_data(data) -> bool:
    """Whether the plain data of a YAML file is a task file (rather than, say, an older
    valve scene): a mapping with a ``plan``, ``success`` or ``events`` naming an object, or
    a side listing ``objects``."""
    if not isinstance(data, dict):
        return False
    if "plan" in data or "success" in data:
        return True
    for side in ("local", "remote"):
        if isinstance(data.get(side), dict) and {"objects", "frames"} & set(data[side]):
            return True
    events = data.get("events")
    return isinstance(events, list) and any(isinstance(e, dict) and "object" in e for e in events)


def load_task_text(text: str, where: str, base: Path | None = None) -> TaskConfig:
    """A task from YAML ``text`` that came from ``where``, checked.

    Args:
        base: the folder relative model paths start from.

    Raises:
        TaskError: one line naming ``where`` and the field.
    """
    data = load_yaml_data(text, where, what="task file", error=TaskError)
    if data is not None:
        # Drake's own messages name a bad key but not where it sits; this names the path.
        try:
            walk_data(TaskConfig, data)
        except ConfigError as e:
            raise TaskError(f"{where}: {e}") from None
    task = load_typed_text(TaskConfig, text, where, what="task file", error=TaskError)
    try:
        check_task(task, base)
    except TaskError as e:
        raise TaskError(f"{where}: {e}") from None
    return task


def load_task(name_or_file: str | os.PathLike) -> TaskConfig:
    """Load a shipped task by name or a task file by path, and check it
    (:func:`~drake_teleop.tasks.schema.checks.check_task`; model paths are relative to the
    file's folder).

    Raises:
        TaskError: unknown name, missing or unreadable file, a YAML or schema error, or a
            bad task; one line naming the file and the field.
    """
    path = task_path(name_or_file)
    text = read_yaml_text(path, what="task", error=TaskError)
    return load_task_text(text, str(path), base=path.parent)
