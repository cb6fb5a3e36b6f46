"""A person in the loop on a pick-and-place task (``drake-teleop interactive --task
pick_place``): the task's objects in both worlds, the page's controls driving the local
hand and gripper, the task's success predicates judged on the remote side at the end.

:func:`build_pick_session` builds what the pick-and-place runner's trial builds (the
mapping fitted on the task's frames, the Panda on each side at the task's base, the
objects: :mod:`drake_teleop.tasks.pick.trial`) without its scripted operator, and
connects a :class:`~drake_teleop.operators.meshcat_operator.MeshcatOperator` as the valve
session does (:func:`~drake_teleop.interactive.session.build_session`); the page's
gripper slider (and its keys) closes the gripper on an object. The session runs through
:func:`~drake_teleop.interactive.session.run_session`, whose ``summary.json`` then holds
``task``: the predicates' verdicts (:func:`~drake_teleop.tasks.schema.success.
evaluate_success`), ``success``, ``placement_error_m`` / ``placement_error_deg`` (the
largest ``at_frame`` distance and angle), as a trial of ``drake-teleop run TASK`` judges.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from drake_teleop.interactive.session import InteractiveSession, add_meshcat_operator
from drake_teleop.operators.meshcat_operator_config import MeshcatOperatorConfig
from drake_teleop.tasks.operator_plan import plan_goals
from drake_teleop.tasks.pick.trial import (
    METHODS,
    TrialObjects,
    fit_task_mapping,
    judge_task,
    task_bilateral_config,
)
from drake_teleop.tasks.pick.trials import check_runnable
from drake_teleop.tasks.schema.config import EVENT_SIDES, TaskConfig
from drake_teleop.tasks.schema.geometry import fit_poses
from drake_teleop.tasks.valve.scene.geometry import cube_grid
from drake_teleop.tasks.valve.trial_setup import ReplayExtension
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.meshcat_view import draw_workspace_grid


def reach_range(task: TaskConfig, method: str, X_WE0, base=None, margin: float = 0.05) -> float:
    """How far the position sliders must span from the start pose ``X_WE0`` (m): past every
    pose the task's plan brings the local hand to (its scripted operator's sub-goals,
    :func:`~drake_teleop.tasks.operator_plan.plan_goals`) by ``margin``, rounded up to
    5 cm, and no less than the page's default. A grasp at table height lies further below
    the hand's start than the default span reaches."""
    p0 = X_WE0.translation()
    goals = plan_goals(task, method=method, home_X_WE=X_WE0, base=base)
    far = max(np.max(np.abs(g.X_WE.translation() - p0)) for g in goals)
    return max(MeshcatOperatorConfig().position_range, float(np.ceil((far + margin) * 20) / 20))


def build_pick_session(
    task: TaskConfig,
    method: str,
    meshcat,
    *,
    base: Path | None = None,
    operator_config=None,
    fps: float = 25.0,
) -> InteractiveSession:
    """Fits the mapping on ``task``'s frames and builds the person-in-the-loop diagram.

    Args:
        task: a task the pick-and-place runner takes (nominal: no trial perturbation).
        method: ``"iterative"``, ``"nn"`` or ``"direct"``.
        meshcat: the page's Meshcat.
        base: the folder the task's model files' paths start from (its file's folder).
        operator_config: a :class:`MeshcatOperatorConfig` (default: the default controls,
            the position sliders spanning the task's reach, :func:`reach_range`).
        fps: how many frames a second the visualizers send the page.

    Raises:
        TaskError: a task the pick-and-place runner does not take.
    """
    from pydrake.geometry import MeshcatAnimation
    from pydrake.systems.framework import DiagramBuilder

    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {METHODS}")
    check_runnable(task)
    t0 = time.perf_counter()
    mapping = fit_task_mapping(task, method, base)
    fit_info = {"method": method, "fit_wall_s": time.perf_counter() - t0}
    config, X_WE0 = task_bilateral_config(task, mapping)
    if operator_config is None:
        operator_config = MeshcatOperatorConfig()
        operator_config.position_range = reach_range(task, method, X_WE0, base)
    # The bilateral config's operator parameters are the hand's (one spring law).
    config.operator = operator_config.hand
    config.meshcat_publish_period = 1.0 / fps
    replay = ReplayExtension(MeshcatAnimation(frames_per_second=25))
    sides = ("remote",) if method == "direct" else EVENT_SIDES
    objects = TrialObjects(task, base, sides, config.log_period)
    teleop = MakeBilateralTeleopDiagram(
        config, mapping, script=None, meshcat=meshcat, extensions=[replay, objects]
    )
    builder = DiagramBuilder()
    builder.AddSystem(teleop.diagram)
    operator, loggers = add_meshcat_operator(builder, teleop, meshcat, X_WE0, operator_config)
    diagram = builder.Build()
    diagram.set_name("interactive_teleop")

    local, _ = fit_poses(task, base)
    center = np.mean(np.asarray(local.positions), axis=0)
    draw_workspace_grid(meshcat, cube_grid(center, half_size=0.2, n=5), mapping, config)
    return InteractiveSession(
        diagram=diagram,
        teleop=teleop,
        operator=operator,
        meshcat=meshcat,
        scene=None,
        method=method,
        mapping=mapping,
        fit_info=fit_info,
        loggers=loggers,
        replay=replay,
        task=task,
        judge=lambda root_context: judge_task(
            task, objects, teleop.plants, root_context, base=base
        ),
    )


__all__ = ["build_pick_session", "reach_range"]
