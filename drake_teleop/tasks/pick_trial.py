"""One trial of a task whose objects are primitives or model files (pick-and-place), with
the ideal scripted operator: the first runner of tasks other than the valve task.

:func:`run_task_trial` fits the mapping on the task's frames (:func:`fit_task_mapping`),
builds the bilateral diagram with the task's objects in both worlds
(:class:`~drake_teleop.tasks.schema.plant.TaskObjectsExtension`; the direct baseline's
local world has none: its operator aims at the remote objects through the base transform,
as in the valve experiment), drives the local robot through the plan's sub-goals
(:func:`~drake_teleop.tasks.operator_plan.plan_goals`) and judges the success predicates
on the remote side at the end (:func:`~drake_teleop.tasks.schema.success.evaluate_success`).

Not yet: servoed objects (events), the camera operator, trial-to-trial variations, the
NN cache, a command (``drake-teleop run``) and a summary over trials.
"""

import copy
import time
from pathlib import Path

import numpy as np

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.mappings import DirectMapping, FlowMapping, IterativeMapping
from drake_teleop.robots.panda import GripperConfig
from drake_teleop.tasks.operator_plan import plan_goals
from drake_teleop.tasks.schema.config import EVENT_SIDES, TaskConfig, TaskError
from drake_teleop.tasks.schema.geometry import fit_poses
from drake_teleop.tasks.schema.plant import TaskObjectsExtension
from drake_teleop.tasks.schema.success import evaluate_success
from drake_teleop.tasks.valve.fits import ITERATIVE_SETTINGS, NN_SETTINGS
from drake_teleop.tasks.valve.script import to_waypoints
from drake_teleop.tasks.valve.trial_setup import (
    GRIPPER_KD,
    GRIPPER_KP,
    remote_start_configuration,
)
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.handles import logs_to_dict
from drake_teleop.world.world import ee_pose
from drake_teleop.world.world_config import SideConfig

__all__ = ["METHODS", "fit_task_mapping", "run_task_trial", "task_bilateral_config"]

#: The mapping methods a task trial runs.
METHODS = ("iterative", "nn", "direct")


def fit_task_mapping(task: TaskConfig, method: str, base: Path | None = None):
    """The local -> remote mapping of ``method``: fitted on the task's frames and via steps
    (:func:`~drake_teleop.tasks.schema.geometry.fit_poses`) with the valve experiment's
    settings, or the fixed transform between the robot bases (``direct``)."""
    if method == "direct":
        X = task.remote.base.transform().multiply(task.local.base.transform().inverse())
        return DirectMapping(X.rotation().ToQuaternion().wxyz(), X.translation())
    local, remote = fit_poses(task, base)
    if method == "iterative":
        return IterativeMapping.fit(local, remote, **ITERATIVE_SETTINGS)
    if method == "nn":
        return FlowMapping.fit(local, remote, **NN_SETTINGS)
    raise ValueError(f"unknown method {method!r}; choose from {METHODS}")


class _Objects(TaskObjectsExtension):
    """The task's objects on the sides listed (the direct baseline: the remote one)."""

    def __init__(self, task, base, sides):
        super().__init__(task, base)
        self.sides = sides

    def add_to_plant(self, side: str, plant, side_config) -> None:
        if side in self.sides:
            super().add_to_plant(side, plant, side_config)


def task_bilateral_config(task: TaskConfig, mapping):
    """The bilateral config of a task trial: the Panda on each side at the task's base, the
    paper's gains (the local robot's scaled by 0.1), the valve experiment's gripper gains;
    the remote robot starts at the mapped local start pose. Returns ``(config, X_WE0)``,
    ``X_WE0`` the local end effector's start (and home) pose."""

    def side(name: str, gain_scale: float) -> SideConfig:
        b = getattr(task, name).base
        return SideConfig(
            base=PoseConfig(list(b.xyz), list(b.rpy_deg)),
            gain_scale=gain_scale,
            gripper=GripperConfig(kp=GRIPPER_KP, kd=GRIPPER_KD),
        )

    config = BilateralTeleopConfig(
        local=side("local", 0.1), remote=side("remote", 1.0), log_period=0.01
    )
    config.reference_log_period = config.log_period
    # Pinches are patches (the objects and the finger pads are compliant hydroelastic):
    # point contact lets a held object turn freely about the pinch axis.
    config.contact_model = "hydroelastic_with_fallback"
    X_WE0 = ee_pose(config.local)
    config.remote.q0 = remote_start_configuration(config, mapping, X_WE0).tolist()
    return config, X_WE0


def run_task_trial(
    task: TaskConfig,
    method: str,
    *,
    base: Path | None = None,
    speed_scale: float = 1.0,
    progress=None,
) -> dict:
    """One trial of ``task`` with ``method`` and the ideal scripted operator.

    Args:
        base: the folder the task's model files' paths start from (its file's folder).
        speed_scale: > 1 is a faster operator.
        progress: ``callable(t, t_max)`` called as the simulation advances.

    Returns:
        JSON-ready metrics: ``success`` (every predicate on the remote side),
        ``checks`` (each one's verdict and values, :func:`evaluate_success`),
        ``placement_error_m`` / ``placement_error_deg`` (the largest ``at_frame`` distance
        and angle on the remote side; ``None`` without one), ``duration_s`` (until the
        operator's plan ended), ``interaction_force_n`` (mean norm of the operator's
        force on the local end effector), ``local_checks``, ``wall_s``.

    Raises:
        TaskError: events (servoed objects move: not run yet), or a model Drake refuses.
    """
    if task.events:
        raise TaskError("events: a task trial does not move servoed objects yet")
    wall0 = time.perf_counter()
    mapping = fit_task_mapping(task, method, base)
    config, X_WE0 = task_bilateral_config(task, mapping)
    goals = plan_goals(task, method=method, speed_scale=speed_scale, home_X_WE=X_WE0, base=base)
    script = to_waypoints(goals)
    t_max = sum(w.duration_s + w.timeout_s for w in script) + 1.0
    sides = ("remote",) if method == "direct" else EVENT_SIDES
    objects = _Objects(task, base, sides)
    handles = MakeBilateralTeleopDiagram(config, mapping, script=script, extensions=[objects])
    sim = handles.create_simulator()
    ctx = sim.get_mutable_context()
    op = handles.operator
    op_ctx = op.GetMyContextFromRoot(ctx)
    while not op.is_done(op_ctx) and ctx.get_time() < t_max - 1e-9:
        sim.AdvanceTo(min(ctx.get_time() + 0.25, t_max))
        if progress is not None:
            progress(ctx.get_time(), t_max)
    t_done = ctx.get_time()
    sim.AdvanceTo(t_done + 0.5)  # the objects at rest after the release

    def poses(side: str) -> dict:
        plant_ctx = handles.plants[side].GetMyContextFromRoot(ctx)
        return {n: f.CalcPoseInWorld(plant_ctx) for n, f in objects.added[side].frames.items()}

    def judged(side: str) -> list[dict]:
        t = copy.deepcopy(task)
        for s in t.success:
            s.side = side
        return evaluate_success(t, {side: poses(side)}, base=base)

    checks = judged("remote")
    placed = [c for c in checks if c["check"] == "at_frame"]
    logs = logs_to_dict(handles, ctx)
    t = logs["operator_wrench_t"]
    force = np.linalg.norm(logs["operator_wrench"][t <= t_done + 1e-9, 3:], axis=1)
    return {
        "method": method,
        "success": bool(all(c["ok"] for c in checks)),
        "checks": checks,
        "placement_error_m": max((c["distance_m"] for c in placed), default=None),
        "placement_error_deg": max((c["angle_deg"] for c in placed), default=None),
        "duration_s": float(t_done),
        "operator_done": bool(op.is_done(op_ctx)),
        "interaction_force_n": float(force.mean()),
        "local_checks": judged("local") if method != "direct" else None,
        "wall_s": time.perf_counter() - wall0,
    }


def main(argv=None) -> int:
    """``python -m drake_teleop.tasks.pick_trial TASK [--method M ...]``: one trial per
    method, printed as a table (until ``drake-teleop run`` exists)."""
    import argparse
    import json
    import sys

    from drake_teleop.common.errors import EXIT_USAGE, InputError
    from drake_teleop.tasks.schema import load_task, task_path

    ap = argparse.ArgumentParser(prog="python -m drake_teleop.tasks.pick_trial")
    ap.add_argument("task", help="a task file (or a shipped task's name)")
    ap.add_argument("--method", choices=[*METHODS, "all"], default="all")
    ap.add_argument("--json", action="store_true", help="print each trial's metrics as JSON")
    args = ap.parse_args(argv)
    try:
        path = task_path(args.task)
        task = load_task(path)
        methods = list(METHODS) if args.method == "all" else [args.method]
        rows = [run_task_trial(task, m, base=path.parent) for m in methods]
    except InputError as e:
        print(f"pick_trial: {e}", file=sys.stderr)
        return EXIT_USAGE
    print(f"task {task.name!r}, 1 trial per method, ideal scripted operator")
    print(f"{'method':<10} {'success':>7} {'duration s':>10} {'force N':>8} {'placement':>14}")
    for r in rows:
        err = r["placement_error_m"]
        placed = "-" if err is None else f"{err * 1000:.1f} mm {r['placement_error_deg']:.1f} deg"
        print(
            f"{r['method']:<10} {str(r['success']):>7} {r['duration_s']:>10.2f} "
            f"{r['interaction_force_n']:>8.2f} {placed:>14}"
        )
        if args.json:
            print(json.dumps(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
