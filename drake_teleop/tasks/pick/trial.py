"""One trial of a task whose objects are primitives or model files (pick-and-place), with
the ideal scripted operator or a recorded one played back.

:func:`run_task_trial` fits the mapping on the task's frames (:func:`fit_task_mapping`),
builds the bilateral diagram with the task's objects in both worlds
(:class:`TrialObjects`; the direct baseline's local world has none: its operator aims at
the remote objects through the base transform, as in the valve experiment), drives the
local robot through the plan's sub-goals
(:func:`~drake_teleop.tasks.operator_plan.plan_goals`) and judges the success predicates
on the remote side at the end (:func:`~drake_teleop.tasks.schema.success.evaluate_success`).
:func:`simulate_task_trial` is the same trial with a given mapping and, where asked, an
operator of the caller's (a replay's), returning the Drake logs too. The free objects'
poses are logged as ``<side>_object_<name>_pose`` (what a recording's environment state
holds).

Not yet: servoed objects (events) and the camera operator.
"""

import copy
import time
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_teleop.common import interrupt
from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.mappings import DirectMapping, IterativeMapping
from drake_teleop.robots.panda import GripperConfig
from drake_teleop.tasks.operator_plan import plan_goals
from drake_teleop.tasks.schema.config import EVENT_SIDES, TaskConfig, TaskError
from drake_teleop.tasks.schema.geometry import fit_poses, object_transforms
from drake_teleop.tasks.schema.plant import TaskObjectsExtension
from drake_teleop.tasks.schema.success import evaluate_success
from drake_teleop.tasks.valve.fits import (
    ITERATIVE_SETTINGS,
    NN_SETTINGS,
    cached_flow_fit,
    fit_data_hash,
)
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

__all__ = [
    "METHODS",
    "SETTLE_S",
    "ObjectPose",
    "TrialObjects",
    "fit_task_mapping",
    "free_objects",
    "judge_task",
    "object_pose_signal",
    "run_task_trial",
    "simulate_task_trial",
    "task_bilateral_config",
]

#: The mapping methods a task trial runs.
METHODS = ("iterative", "nn", "direct")
#: Simulated seconds after the operator's plan ends: the objects come to rest after the
#: release before the predicates are judged.
SETTLE_S = 0.5


def fit_task_mapping(task: TaskConfig, method: str, base: Path | None = None, *, cache_dir=None):
    """The local -> remote mapping of ``method``: fitted on the task's frames and via steps
    (:func:`~drake_teleop.tasks.schema.geometry.fit_poses`) with the valve experiment's
    settings, or the fixed transform between the robot bases (``direct``).

    Args:
        cache_dir: the NN mapping cache (default
            :func:`~drake_teleop.tasks.valve.fits.default_cache_dir`; ``False``: none). An
            entry is keyed by the fit data and settings and checked against them
            (:func:`~drake_teleop.tasks.valve.fits.cached_flow_fit`), so trials of one
            layout train once.
    """
    if method == "direct":
        X = task.remote.base.transform().multiply(task.local.base.transform().inverse())
        return DirectMapping(X.rotation().ToQuaternion().wxyz(), X.translation())
    local, remote = fit_poses(task, base)
    if method == "iterative":
        return IterativeMapping.fit(local, remote, **ITERATIVE_SETTINGS)
    if method == "nn":
        # A stop request (Ctrl-C) ends training early (an unconverged mapping, not cached).
        settings = dict(NN_SETTINGS)
        mapping, _ = cached_flow_fit(
            local, remote, settings, fit_data_hash(local, remote, settings), cache_dir=cache_dir
        )
        return mapping
    raise ValueError(f"unknown method {method!r}; choose from {METHODS}")


def free_objects(task: TaskConfig, side: str) -> list[str]:
    """The names of ``side``'s free objects, in the task's order: the objects that move
    (servoed ones are not placed in a plant yet)."""
    return [o.name for o in getattr(task, side).objects if o.kind == "free"]


def object_pose_signal(side: str, name: str) -> str:
    """The logger name of an object's pose (``remote_object_block_pose``)."""
    return f"{side}_object_{name}_pose"


def _pose_vector(X: RigidTransform) -> np.ndarray:
    return np.concatenate([X.translation(), X.rotation().ToQuaternion().wxyz()])


class ObjectPose(LeafSystem):
    """The world pose of one object's frame ``O``, from its plant's body poses.

    .. pydrake_system::

        name: ObjectPose
        input_ports:
        - body_poses
        output_ports:
        - pose

    ``pose`` is ``[p_WO (3), q_WO (w, x, y, z)]``, ``X_WO = X_WB X_BO`` for the body
    ``B`` the frame is fixed to (what ``frame.CalcPoseInWorld`` gives).

    Args:
        frame: the object's frame ``O`` in the plant.
    """

    def __init__(self, frame):
        super().__init__()
        self._body = frame.body().index()
        self._X_BO = frame.GetFixedPoseInBodyFrame()
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self.DeclareVectorOutputPort("pose", BasicVector(7), self._calc)

    def _calc(self, context, output):
        X_WB = self._poses.Eval(context)[self._body]
        output.SetFromVector(_pose_vector(X_WB.multiply(self._X_BO)))


class TrialObjects(TaskObjectsExtension):
    """The task's objects on the sides listed (the direct baseline: the remote one), and
    a logger of each free object's pose on both sides.

    A side without its objects in the plant (the direct baseline's local side) logs each
    free object where the task places it (a constant): the signals, and so a recording's
    features, do not depend on the method.

    Args:
        task: the task (as the trial runs it).
        base: the folder its model files' paths start from.
        sides: the sides whose plants get the objects.
        log_period: the loggers' period (s).
    """

    def __init__(self, task, base, sides, log_period: float):
        super().__init__(task, base)
        self.sides = tuple(sides)
        self.log_period = log_period

    def add_to_plant(self, side: str, plant, side_config) -> None:
        if side in self.sides:
            super().add_to_plant(side, plant, side_config)

    def connect(self, side: str, builder, plant, loggers: dict) -> None:
        names = free_objects(self.task, side)
        X_WO = object_transforms(self.task, side) if side not in self.sides else None
        for name in names:
            signal = object_pose_signal(side, name)
            if X_WO is None:
                system = builder.AddSystem(ObjectPose(self.added[side].frames[name]))
                builder.Connect(plant.get_body_poses_output_port(), system.get_input_port())
            else:
                system = builder.AddSystem(ConstantVectorSource(_pose_vector(X_WO[name])))
            system.set_name(f"{signal}_source")
            logger = LogVectorOutput(system.get_output_port(), builder, self.log_period)
            logger.set_name(f"{signal}_logger")
            loggers[signal] = logger


def _object_poses(objects, plants, side: str, root_context) -> dict:
    """``{name: X_WO}`` of the objects ``objects`` added to ``side``'s plant."""
    ctx = plants[side].GetMyContextFromRoot(root_context)
    return {n: f.CalcPoseInWorld(ctx) for n, f in objects.added[side].frames.items()}


def judge_task(task: TaskConfig, objects, plants, root_context, base=None) -> dict:
    """The task's success predicates on the remote side (and the local one, where it
    holds the objects) at ``root_context``.

    Args:
        objects: the :class:`~drake_teleop.tasks.schema.plant.TaskObjectsExtension` that
            put the task's objects in ``plants``.
        plants: ``{side: MultibodyPlant}``.

    Returns:
        ``{"name", "success", "checks", "placement_error_m", "placement_error_deg",
        "local_checks"}``: ``success`` every remote predicate met; the placement errors the
        largest ``at_frame`` distance and angle (``None`` without one); ``local_checks``
        ``None`` when the local world has no objects.
    """

    def judged(side: str) -> list[dict]:
        t = copy.deepcopy(task)
        for s in t.success:
            s.side = side
        X_WO = _object_poses(objects, plants, side, root_context)
        return evaluate_success(t, {side: X_WO}, base=base)

    checks = judged("remote")
    placed = [c for c in checks if c["check"] == "at_frame"]
    return {
        "name": task.name,
        "success": bool(all(c["ok"] for c in checks)),
        "checks": checks,
        "placement_error_m": max((c["distance_m"] for c in placed), default=None),
        "placement_error_deg": max((c["angle_deg"] for c in placed), default=None),
        "local_checks": judged("local") if "local" in objects.added else None,
    }


def task_bilateral_config(task: TaskConfig, mapping, stiffness_scale: float = 1.0):
    """The bilateral config of a task trial: the Panda on each side at the task's base, the
    paper's gains (the local robot's scaled by 0.1), the valve experiment's gripper gains,
    the operator's hand stiffness times ``stiffness_scale`` (its damping times the square
    root); the remote robot starts at the mapped local start pose. Returns
    ``(config, X_WE0)``, ``X_WE0`` the local end effector's start (and home) pose."""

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
    op = config.operator
    op.stiffness *= stiffness_scale
    op.rot_stiffness *= stiffness_scale
    # Damping follows stiffness as sqrt, keeping the hand's damping ratio (as in valve trials).
    op.damping *= np.sqrt(stiffness_scale)
    op.rot_damping *= np.sqrt(stiffness_scale)
    X_WE0 = ee_pose(config.local)
    config.remote.q0 = remote_start_configuration(config, mapping, X_WE0).tolist()
    return config, X_WE0


def run_task_trial(
    task: TaskConfig,
    method: str,
    *,
    base: Path | None = None,
    speed_scale: float = 1.0,
    stiffness_scale: float = 1.0,
    progress=None,
    extensions=(),
    t_max: float | None = None,
    on_fitted=None,
    cache_dir=None,
) -> dict | None:
    """One trial of ``task`` with ``method`` and the ideal scripted operator.

    A stop request (:mod:`drake_teleop.common.interrupt`: SIGINT/SIGTERM inside
    ``graceful_signals``) ends the simulation at the next step (the simulator's monitor)
    and the trial returns its metrics so far with ``complete`` false.

    Args:
        base: the folder the task's model files' paths start from (its file's folder).
        speed_scale: > 1 is a faster operator.
        stiffness_scale: multiplies the operator's hand stiffness.
        progress: ``callable(t, t_max)`` called as the simulation advances.
        extensions: more scene extensions (a recording's), after the task's objects.
        t_max: end the operator's part here (s) even if its plan goes on (a cut trial);
            default: the plan's durations and timeouts.
        on_fitted: called with the fitted mapping before the simulation (a recording
            keeps it beside the episode).
        cache_dir: the NN mapping cache (:func:`fit_task_mapping`).

    Returns:
        JSON-ready metrics: ``success`` (every predicate on the remote side),
        ``checks`` (each one's verdict and values, :func:`evaluate_success`),
        ``placement_error_m`` / ``placement_error_deg`` (the largest ``at_frame`` distance
        and angle on the remote side; ``None`` without one), ``duration_s`` (until the
        operator's plan ended), ``interaction_force_n`` (mean norm of the operator's
        force on the local end effector; ``force_std_n`` its std over the task),
        ``local_checks``, ``object_poses`` (each side's free objects at the end, ``[p,
        q_wxyz]``), ``complete``, ``wall_s``. ``None`` if a stop request came during the
        fit.

    Raises:
        TaskError: events (servoed objects move: not run yet), or a model Drake refuses.
    """
    if task.events:
        raise TaskError("events: a task trial does not move servoed objects yet")
    wall0 = time.perf_counter()
    mapping = fit_task_mapping(task, method, base, cache_dir=cache_dir)
    if interrupt.requested():
        return None
    if on_fitted is not None:
        on_fitted(mapping)
    metrics, _ = simulate_task_trial(
        task,
        method,
        mapping,
        base=base,
        speed_scale=speed_scale,
        stiffness_scale=stiffness_scale,
        progress=progress,
        extensions=extensions,
        t_max=t_max,
    )
    metrics["wall_s"] = time.perf_counter() - wall0
    return metrics


def simulate_task_trial(
    task: TaskConfig,
    method: str,
    mapping,
    *,
    base: Path | None = None,
    speed_scale: float = 1.0,
    stiffness_scale: float = 1.0,
    progress=None,
    extensions=(),
    t_max: float | None = None,
    operator_factory=None,
    t_done: float | None = None,
    meshcat=None,
) -> tuple[dict, dict]:
    """:func:`run_task_trial`'s simulation with ``mapping`` given, and its Drake logs.

    Args:
        operator_factory: instead of the scripted operator, ``operator_factory(config)``
            gives the ``make_operator`` of ``MakeBilateralTeleopDiagram`` (a replay's
            :func:`~drake_teleop.recording.playback.playback_operator_factory`); then
            ``t_done`` (when that operator is done) bounds the simulation as ``t_max``
            does the scripted one's.
        meshcat: show the trial in this Meshcat.

    Returns:
        ``(metrics, logs)``: :func:`run_task_trial`'s metrics (no ``mapping``) and
        :func:`~drake_teleop.teleop.handles.logs_to_dict` of the trial.
    """
    wall0 = time.perf_counter()
    config, X_WE0 = task_bilateral_config(task, mapping, stiffness_scale)
    if operator_factory is None:
        goals = plan_goals(task, method=method, speed_scale=speed_scale, home_X_WE=X_WE0, base=base)
        script = to_waypoints(goals)
        make_operator = None
        if t_max is None:
            t_max = sum(w.duration_s + w.timeout_s for w in script) + 1.0
    else:
        script, make_operator = None, operator_factory(config)
        t_max = float(t_done)
    sides = ("remote",) if method == "direct" else EVENT_SIDES
    objects = TrialObjects(task, base, sides, config.log_period)
    handles = MakeBilateralTeleopDiagram(
        config,
        mapping,
        script=script,
        make_operator=make_operator,
        extensions=[objects, *extensions],
        meshcat=meshcat,
    )
    sim = handles.create_simulator()
    ctx = sim.get_mutable_context()
    op = handles.operator
    op_ctx = op.GetMyContextFromRoot(ctx)
    while not op.is_done(op_ctx) and ctx.get_time() < t_max - 1e-9:
        sim.AdvanceTo(min(ctx.get_time() + 0.25, t_max))
        if interrupt.requested():  # the monitor ended AdvanceTo
            break
        if progress is not None:
            progress(ctx.get_time(), t_max)
    t_done = ctx.get_time()
    complete = not interrupt.requested()
    if complete:
        sim.AdvanceTo(t_done + SETTLE_S)  # the objects at rest after the release

    verdict = judge_task(task, objects, handles.plants, ctx, base=base)
    logs = logs_to_dict(handles, ctx)
    t = logs["operator_wrench_t"]
    force = np.linalg.norm(logs["operator_wrench"][t <= t_done + 1e-9, 3:], axis=1)
    metrics = {
        "method": method,
        "success": verdict["success"],
        "checks": verdict["checks"],
        "placement_error_m": verdict["placement_error_m"],
        "placement_error_deg": verdict["placement_error_deg"],
        "duration_s": float(t_done),
        "sim_time_s": float(ctx.get_time()),
        "operator_done": bool(op.is_done(op_ctx)),
        "interaction_force_n": float(force.mean()),
        "force_std_n": float(force.std()),
        "local_checks": verdict["local_checks"],
        "object_poses": {
            side: {
                n: _pose_vector(X).tolist()
                for n, X in _object_poses(objects, handles.plants, side, ctx).items()
            }
            for side in sides
        },
        "complete": complete,
        "wall_s": time.perf_counter() - wall0,
    }
    return metrics, logs
