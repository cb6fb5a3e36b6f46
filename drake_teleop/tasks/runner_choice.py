"""Which runner takes a task: the valve experiment or the pick-and-place runner.

A task of the valve kind (one block with valves on each side, the valve plan) runs through
the valve experiment (:func:`~drake_teleop.tasks.valve.scene.task_scene.scene_from_task`
takes it); any other through the pick-and-place runner, if it takes it
(:func:`~drake_teleop.tasks.pick.trials.check_runnable`). ``drake-teleop sweep``'s
``task:`` and ``drake-teleop interactive --task`` choose by it.
"""

from __future__ import annotations

from drake_teleop.tasks.pick.trials import check_runnable
from drake_teleop.tasks.schema.config import TaskConfig, TaskError
from drake_teleop.tasks.valve.scene.task_scene import scene_from_task

#: The runners, by the names :func:`task_runner` gives.
RUNNERS = ("valve", "pick")


def task_runner(task: TaskConfig) -> str:
    """``"valve"`` if the valve experiment takes ``task``, else ``"pick"`` if the
    pick-and-place runner does.

    Raises:
        TaskError: neither takes it (one line, both reasons).
    """
    try:
        scene_from_task(task)
    except TaskError as why_not_valve:
        try:
            check_runnable(task)
        except TaskError as e:
            raise TaskError(f"{e}; nor does the valve runner take it ({why_not_valve})") from None
        return "pick"
    return "valve"


__all__ = ["RUNNERS", "task_runner"]
