"""What one trial of the valve experiment is built from, before it runs.

:func:`make_config` turns a (perturbed) scene into the bilateral config: each side's block
as an obstacle box and its valves as :class:`~drake_teleop.teleop.bilateral.ValveConfig`
s, which :func:`drake_teleop.teleop.bilateral.MakeBilateralTeleopDiagram` builds, wires
(friction) and logs (``<side>_valve<i>_state``); the remote robot starts where its end
effector is at the mapped local start pose (:func:`remote_start_configuration`). What the
diagram gets beside its config: a :class:`ReplayExtension` when drawing in Meshcat, and
the camera operator (:func:`camera_operator_factory`).
:func:`~drake_teleop.tasks.valve.trial.run_trial` puts them together and runs the trial.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.primitives import DiscreteTimeDelay, Multiplexer

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.mappings import quaternion as quat
from drake_teleop.operators.camera import CameraOperator
from drake_teleop.operators.camera_config import CameraOperatorParams
from drake_teleop.robots import solve_start_configuration
from drake_teleop.robots.panda import GripperConfig
from drake_teleop.tasks.valve import script as valve_script
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.run_options import (
    RunConfig,
    check_reference_rate,
    parse_eval_latency,
)
from drake_teleop.tasks.valve.scene.config import ValveSceneConfig, ValveSideConfig
from drake_teleop.tasks.valve.scene.geometry import (
    base_transform,
    moving_box_config,
    valve_transforms,
)
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.replay import ReplayRecorder
from drake_teleop.world.world import SceneExtension, ee_pose
from drake_teleop.world.world_config import BoxConfig, SideConfig, ValveConfig

__all__ = [
    "BLOCK_NAME",
    "ReplayExtension",
    "camera_operator_factory",
    "check_replay_paths",
    "has_local_valves",
    "make_config",
    "remote_start_configuration",
]

#: Gripper PD: pinches the 25 mm bar with ~37 N per finger (kp * half the bar width).
GRIPPER_KP = 3000.0
GRIPPER_KD = 10.0

#: Name of the block (an obstacle box) the valves stand on.
BLOCK_NAME = "valve_block"


def has_local_valves(method: str) -> bool:
    """Whether the local side has the block and valves: not for the direct baseline, whose
    local valves are removed, as the paper removed them."""
    return method != "direct"


class ReplayExtension(SceneExtension):
    """Adds a :class:`ReplayRecorder` of both worlds, recording into ``animation``.

    Attributes:
        recorder: the :class:`ReplayRecorder`, once the diagram is built.

    Args:
        animation: a ``MeshcatAnimation`` to record both worlds into.
    """

    def __init__(self, animation):
        self.animation = animation
        self.recorder = None

    def connect(self, side, builder, plant, loggers) -> None:
        if side != "remote":  # both scene graphs are in the builder by now
            return
        graphs = {s.get_name(): s for s in builder.GetSystems()}
        self.recorder = builder.AddSystem(ReplayRecorder(self.animation))
        self.recorder.set_name("replay_recorder")
        for k in ("local", "remote"):
            builder.Connect(
                graphs[f"{k}_scene_graph"].get_query_output_port(),
                self.recorder.GetInputPort(f"{k}_query"),
            )


def check_replay_paths(meshcat, recorder, context) -> None:
    # The recorder mirrors MeshcatVisualizer's path scheme; a Drake that names paths
    # differently would give a replay of motionless robots, so say so instead.
    missing = [p for p in recorder.paths(context) if not meshcat.HasPath(p)]
    if missing:
        raise RuntimeError(
            f"replay paths not in Meshcat (Drake changed its naming?): {missing[:3]}"
        )


def remote_start_configuration(config, mapping, X_WE_local):
    """Remote arm joint values whose end effector sits at the mapped local start pose
    (:func:`drake_teleop.robots.solve_start_configuration` for the remote robot, staying
    close to its ``q0``).

    Starting there means the remote robot is not yanked by a reference jump at t = 0.
    """

    p, q = mapping.forward(X_WE_local.translation(), X_WE_local.rotation().ToQuaternion().wxyz())
    X = RigidTransform(RotationMatrix(quat.to_matrix(q)), p)
    remote = config.remote
    try:
        return solve_start_configuration(
            remote.robot, X, X_WB=remote.base.transform(), q_guess=remote.initial_q()
        )
    except RuntimeError:
        raise RuntimeError(
            f"no remote start configuration of {remote.robot.name} reaches the mapped start "
            f"pose {np.round(p, 3).tolist()}"
        ) from None


def make_config(
    scene: ValveSceneConfig,
    method: str,
    mapping,
    trial: valve_trials.TrialParams,
    *,
    log_period: float = 0.01,
    robots: dict | None = None,
    run: RunConfig | None = None,
):
    """The bilateral config of one trial: the robots, the paper's gains, the trial's
    operator, and the scene's block and valves.

    ``robots`` maps ``"local"`` / ``"remote"`` to a
    :class:`~drake_teleop.robots.RobotConfig` (default the Panda on both sides); the local
    robot starts at its home posture, the remote one where its end effector is at the
    mapped local start pose (:func:`remote_start_configuration`).

    ``run`` (the experiment config's ``run`` section) may change the reference rate and
    latency, the contact solver, and the local robot's joint damping and posture spring
    (the defaults change nothing).

    Each side with valves (both, except the direct baseline's local side:
    :func:`has_local_valves`) gets the block as an obstacle box named
    :data:`BLOCK_NAME` and the valves ``valve0``, ``valve1``, ... at
    :func:`valve.valve_transforms`, their friction torque scaled by the trial's
    ``valve_friction_scale``.

    Raises:
        ValueError: a negative or non-finite ``trial.valve_friction_scale``.
    """

    scale = trial.valve_friction_scale
    if not np.isfinite(scale) or scale < 0:
        raise ValueError(f"valve_friction_scale must be >= 0, got {scale}")
    params = dataclasses.replace(scene.valve, friction_torque=scene.valve.friction_torque * scale)

    def pose(X):
        rpy = np.rad2deg(RollPitchYaw(X.rotation()).vector())
        return PoseConfig(xyz=X.translation().tolist(), rpy_deg=rpy.tolist())

    def side(name: str, gain_scale):
        s: ValveSideConfig = getattr(scene, name)
        cfg = SideConfig(
            base=PoseConfig(xyz=list(s.base.xyz), rpy_deg=list(s.base.rpy_deg)),
            gain_scale=gain_scale,
            gripper=GripperConfig(kp=GRIPPER_KP, kd=GRIPPER_KD),
        )
        robot = (robots or {}).get(name)
        if robot is not None:
            if robot.gripper == "none":
                raise ValueError(f"the valve task needs a gripper; robot {robot.name!r} has none")
            cfg.robot = copy.deepcopy(robot)
        if name == "remote" or has_local_valves(method):
            block = PoseConfig(xyz=list(s.block.xyz), rpy_deg=list(s.block.rpy_deg))
            mb = moving_box_config(scene, name)
            if mb is None:
                cfg.obstacles = [BoxConfig(size=list(s.block_size), pose=block, name=BLOCK_NAME)]
            else:  # the block moves during the task: a servoed body, valves riding on it
                mb.box.name = BLOCK_NAME
                cfg.moving_box = [mb]
            cfg.valves = [
                ValveConfig(
                    pose=pose(X_WV),
                    params=dataclasses.replace(params),
                    name=f"valve{i}",
                    on_moving_box=mb is not None,
                )
                for i, X_WV in enumerate(valve_transforms(scene, name))
            ]
        return cfg

    config = BilateralTeleopConfig(
        local=side("local", 0.1),
        remote=side("remote", 1.0),
        log_period=log_period,
        reference_log_period=log_period,
    )
    opts = RunConfig() if run is None else run
    config.reference_period = check_reference_rate(opts.reference_rate_hz, config.time_step)
    config.reference_latency_s, config.reference_latency_measured = parse_eval_latency(
        opts.eval_latency
    )
    config.local.joint_damping = opts.local_joint_damping
    config.discrete_contact_approximation = opts.contact_approximation
    config.local.nullspace_stiffness = opts.local_posture_stiffness
    op = config.operator
    op.stiffness *= trial.operator_stiffness_scale
    op.rot_stiffness *= trial.operator_stiffness_scale
    # Damping follows stiffness as sqrt, keeping the hand's damping ratio.
    op.damping *= np.sqrt(trial.operator_stiffness_scale)
    op.rot_damping *= np.sqrt(trial.operator_stiffness_scale)
    X_WE0 = ee_pose(config.local)
    config.remote.q0 = remote_start_configuration(config, mapping, X_WE0).tolist()
    return config, X_WE0


def camera_operator_factory(sc, goals, watched: str, trial, camera: CameraOperatorParams):
    """``make_operator`` for a :class:`CameraOperator` watching side ``watched``.

    It sees that side's end effector, finger width and valves; the remote side through
    the video (delayed by ``latency_s`` and with the camera's errors), the local side
    directly (no latency, the errors times ``local_view_error_scale``).
    """

    cam = dataclasses.replace(camera)
    if watched == "local":
        cam.latency_s = 0.0
        cam.error_scale *= cam.local_view_error_scale
        X_LW = RigidTransform()
    else:
        X_LW = base_transform(sc).inverse()
    steps = valve_script.camera_steps(goals, sc)

    def make(builder, w):
        n = len(w.valves[watched])
        op = CameraOperator(
            w.plants["local"],
            w.robots["local"].end_effector_frame,
            steps,
            X_LW=X_LW,
            num_valves=n,
            params=w.config.operator,
            camera=cam,
            speed_scale=trial.operator_speed_scale,
            seed=(cam.seed * 1_000_003 + trial.seed) % 2**32,
        )
        builder.AddSystem(op)
        mux = builder.AddSystem(Multiplexer([7, 1] + [2] * n))
        plant = w.plants[watched]
        builder.Connect(w.controllers[watched].GetOutputPort("ee_pose"), mux.get_input_port(0))
        builder.Connect(w.widths[watched], mux.get_input_port(1))
        for k, valve in enumerate(w.valves[watched]):
            builder.Connect(plant.get_state_output_port(valve.instance), mux.get_input_port(2 + k))
        period = w.config.operator.update_period
        steps_delay = int(round(cam.latency_s / period))
        if steps_delay > 0:
            delay = builder.AddSystem(DiscreteTimeDelay(period, steps_delay, 8 + 2 * n))
            builder.Connect(mux.get_output_port(0), delay.get_input_port())
            builder.Connect(delay.get_output_port(), op.GetInputPort("observation"))
        else:
            builder.Connect(mux.get_output_port(0), op.GetInputPort("observation"))
        return op

    return make
