"""The bilateral teleoperation diagram: two Panda worlds coupled through a motion mapping.

The local world (the operator's) and the remote world each have their own
MultibodyPlant and SceneGraph, stepping at ``time_step`` (1 kHz), a Panda welded to a
table, a Cartesian impedance controller on the arm and a PD gripper controller. The
remote controller's reference is the forward mapping of the local end effector's measured
pose and twist; the local controller's reference is the backward mapping of the remote
one, so that contact on the remote side pulls the local robot back and is felt by the
operator (impedance-based bilateral teleoperation, paper Section VII). Both reference
paths, and the gripper command sent to the remote side, pass a zero-order hold at
``reference_period`` (100 Hz): the mappings are evaluated at 100 Hz.

::

    ScriptedOperator --force--> local plant --state--> local controller --ee pose/vel--+
          ^                                               ^                             |
          +--------------- local ee pose/vel -------------|-----------------------------+
                                                          |                             v
                         ZOH <- backward mapping <- remote ee      forward mapping -> ZOH
                                                                                        |
                        remote plant <--actuation-- remote controller <-- reference ----+

Configs are plain dataclasses (floats, lists of floats, nested dataclasses), loadable
with ``pydrake.common.yaml.yaml_load_typed``.
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    GeometrySet,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Role,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, ZeroOrderHold

from drake_teleop.mappings.base import Mapping
from drake_teleop.models import (
    PANDA_FINGER_FORCE_MAX,
    PANDA_FINGER_MAX,
    PANDA_Q_HOME,
    PandaHandles,
    ValveParams,
    add_panda,
    add_valve,
)
from drake_teleop.systems import (
    CartesianImpedanceController,
    GripperController,
    ImpedanceGains,
    OperatorParams,
    PoseMappingSystem,
    ScriptedOperator,
    Waypoint,
)
from drake_teleop.systems.operator import GRIPPER_OPEN_WIDTH
from drake_teleop.systems.valve import add_valve_friction

SIDES = ("local", "remote")

#: The operator's settings; the same dataclass as the system's parameters.
OperatorConfig = OperatorParams


@dataclass
class PoseConfig:
    """A pose: position ``xyz`` (m) and roll-pitch-yaw ``rpy_deg`` (degrees, Drake's
    ``RollPitchYaw`` convention)."""

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def transform(self) -> RigidTransform:
        """The pose as a ``RigidTransform``.

        Raises:
            ValueError: wrong lengths or non-finite values.
        """
        xyz = np.asarray(self.xyz, dtype=float)
        rpy = np.asarray(self.rpy_deg, dtype=float)
        if xyz.shape != (3,) or rpy.shape != (3,) or not np.isfinite(np.r_[xyz, rpy]).all():
            raise ValueError(
                f"a pose needs 3 finite xyz and 3 finite rpy_deg values; got "
                f"xyz={self.xyz}, rpy_deg={self.rpy_deg}"
            )
        return RigidTransform(RollPitchYaw(np.deg2rad(rpy)), xyz)


@dataclass
class BoxConfig:
    """A box welded to the world, with collision and visual geometry.

    Attributes:
        size: edge lengths (m) along the box's x, y, z.
        pose: the box centre's pose in the side's world.
        name: geometry name (default ``box<i>``).
    """

    size: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1])
    pose: PoseConfig = field(default_factory=PoseConfig)
    name: str = ""


@dataclass
class GripperConfig:
    """PD gains of the finger controller (see :class:`GripperController`)."""

    kp: float = 200.0
    kd: float = 5.0
    force_limit: float = PANDA_FINGER_FORCE_MAX


@dataclass
class ValveConfig:
    """A valve (see :func:`drake_teleop.models.add_valve`) welded in a side's world.

    Attributes:
        pose: ``X_WV``, the valve frame (origin on the block face, z the valve axis).
        params: size, damping and friction.
        name: suffix of the model instance name ``<side>_<name>`` (default ``valve<i>``).
    """

    pose: PoseConfig = field(default_factory=PoseConfig)
    params: ValveParams = field(default_factory=ValveParams)
    name: str = ""


def _default_table() -> BoxConfig:
    # Top surface at z = 0, where the base stands; reaches in front of the robot.
    return BoxConfig(size=[1.0, 1.2, 0.05], pose=PoseConfig(xyz=[0.3, 0.0, -0.025]), name="table")


@dataclass
class SideConfig:
    """One robot's world.

    Attributes:
        base: ``X_WB``, the Panda base (``panda_link0``) in this side's world.
        q0: initial arm configuration (7 joint angles, rad); the default is Franka's ready
            pose, the hand pointing down 0.49 m above the base, 0.31 m in front of it.
        gains: Cartesian impedance gains before scaling (the paper's remote gains).
        gain_scale: factor on all ``gains`` (the paper's local robot uses 0.1).
        nullspace_stiffness: posture spring (Nm/rad) toward ``q0`` in the null space.
        joint_damping: viscous joint damping (Nm s/rad) standing in for the Panda's joint
            friction (see :class:`CartesianImpedanceController`); 0 is the paper's law.
        gripper: finger PD gains.
        table: the table the Panda stands on.
        with_table: add the table (a flag rather than ``table: None``, because Drake's
            YAML dump omits ``None`` fields, which would bring the default table back).
        obstacles: further boxes welded to the world (e.g. to block the robot in tests).
        valves: valves in this world; each gets a :class:`ValveFriction`, and its state
            ``[angle, angular rate]`` is logged as ``<side>_<name>_state``. Their moving
            parts never collide with the table or the obstacles (why: in ``_add_world``).
    """

    base: PoseConfig = field(default_factory=PoseConfig)
    q0: list[float] = field(default_factory=lambda: PANDA_Q_HOME.tolist())
    gains: ImpedanceGains = field(default_factory=ImpedanceGains)
    gain_scale: float = 1.0
    nullspace_stiffness: float = 2.0
    joint_damping: float = 1.0
    gripper: GripperConfig = field(default_factory=GripperConfig)
    table: BoxConfig = field(default_factory=_default_table)
    with_table: bool = True
    obstacles: list[BoxConfig] = field(default_factory=list)
    valves: list[ValveConfig] = field(default_factory=list)

    def scaled_gains(self) -> ImpedanceGains:
        return self.gains.scaled(self.gain_scale)


@dataclass
class BilateralTeleopConfig:
    """The whole bilateral setup.

    Attributes:
        time_step: plant step (s); the torque loop runs at this rate.
        reference_period: period (s) of the zero-order holds on the reference paths.
        discrete_contact_approximation: ``"sap"``, ``"lagged"``, ... (MultibodyPlantConfig).
        contact_model: ``"point"``, ``"hydroelastic_with_fallback"``, ...
        local: the operator's robot (gains scaled by 0.1 as in the paper).
        remote: the teleoperated robot.
        operator: the scripted operator's arm impedance and limits.
        log_period: publish period (s) of the loggers (poses, forces, torques, widths).
        reference_log_period: publish period (s) of the reference loggers (1 ms, to see
            the hold's steps).
        meshcat_offset: where the remote world is drawn in Meshcat relative to the local
            one (m), so both show side by side.
    """

    time_step: float = 1e-3
    reference_period: float = 0.01
    discrete_contact_approximation: str = "sap"
    contact_model: str = "point"
    local: SideConfig = field(default_factory=lambda: SideConfig(gain_scale=0.1))
    remote: SideConfig = field(default_factory=SideConfig)
    operator: OperatorParams = field(default_factory=OperatorParams)
    log_period: float = 0.01
    reference_log_period: float = 0.001
    meshcat_offset: list[float] = field(default_factory=lambda: [0.0, 1.6, 0.0])

    def validate(self) -> None:
        """Raises ``ValueError`` naming the first bad field."""
        for name in ("time_step", "reference_period", "log_period", "reference_log_period"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a positive number of seconds, got {v!r}")
        ratio = self.reference_period / self.time_step
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"reference_period ({self.reference_period}) must be a multiple "
                f"of time_step ({self.time_step})"
            )
        for side in SIDES:
            s = getattr(self, side)
            if len(s.q0) != 7 or not np.isfinite(s.q0).all():
                raise ValueError(f"{side}.q0 must be 7 finite joint angles, got {s.q0}")
            if not np.isfinite(s.gain_scale) or s.gain_scale <= 0:
                raise ValueError(f"{side}.gain_scale must be > 0, got {s.gain_scale}")
            s.gains.validate()
            s.base.transform()
            for i, box in enumerate(s.obstacles + ([s.table] if s.with_table else [])):
                if len(box.size) != 3 or min(box.size) <= 0:
                    raise ValueError(
                        f"{side} box {box.name or i} needs 3 positive sizes, got {box.size}"
                    )
                box.pose.transform()
            for i, valve in enumerate(s.valves):
                valve.pose.transform()
                try:
                    valve.params.validate()
                except ValueError as e:
                    raise ValueError(f"{side}.valves[{i}]: {e}") from None
        if len(self.meshcat_offset) != 3:
            raise ValueError(f"meshcat_offset must have 3 entries, got {self.meshcat_offset}")
        self.operator.validate()


class SceneExtension:
    """A hook to add more to each world (e.g. the valve experiment's replay recorder):
    subclass and override. Valves belong in :attr:`SideConfig.valves`, not here.

    ``add_to_plant`` runs before the side's plant is finalized, ``connect`` after every
    standard system of that side is in the builder (add systems, connect them, add
    loggers to ``loggers``: ``logs_to_dict`` returns them too).
    """

    def add_to_plant(self, side: str, plant, side_config: SideConfig) -> None:
        """Add bodies/joints/geometry to ``plant`` (unfinalized)."""

    def connect(self, side: str, builder: DiagramBuilder, plant, loggers: dict) -> None:
        """Add and connect systems for the finalized ``plant``."""


@dataclass
class BilateralTeleopDiagram:
    """The built diagram and the handles a caller needs.

    Attributes:
        diagram: the root diagram.
        config: the configuration it was built from.
        plants: ``{"local": plant, "remote": plant}``.
        scene_graphs: the two SceneGraphs.
        pandas: the two :class:`~drake_teleop.models.PandaHandles`.
        valves: per side, the list of :class:`~drake_teleop.models.ValveHandles`.
        controllers: the two :class:`CartesianImpedanceController` s.
        grippers: the two :class:`GripperController` s.
        forward_mapping, backward_mapping: the two :class:`PoseMappingSystem` s.
        holds: the zero-order holds by name (``remote_reference_pose``, ...).
        operator: the :class:`ScriptedOperator`, or ``None`` without a script.
        loggers: ``VectorLogSink`` s by signal name (see :func:`logs_to_dict`).
        systems: every named subsystem by name.
    """

    diagram: object
    config: BilateralTeleopConfig
    plants: dict
    scene_graphs: dict
    pandas: dict
    valves: dict
    controllers: dict
    grippers: dict
    forward_mapping: PoseMappingSystem
    backward_mapping: PoseMappingSystem
    holds: dict
    operator: ScriptedOperator | None
    loggers: dict
    systems: dict

    def initialize_holds(self, root_context) -> None:
        """Set the holds to the mapped initial poses (instead of zeros) in ``root_context``.

        Drake's zero-order hold starts at zero until its first sample; a zero quaternion
        as the first reference would yank the robots during the first step.
        """
        for hold in self.holds.values():
            ctx = hold.GetMyMutableContextFromRoot(root_context)
            hold.SetVectorState(ctx, hold.get_input_port().Eval(ctx))
        self.forward_mapping.reset_timing()
        self.backward_mapping.reset_timing()

    def create_simulator(self) -> Simulator:
        """A Simulator with the holds initialized and ``Initialize()`` called."""
        sim = Simulator(self.diagram)
        self.initialize_holds(sim.get_mutable_context())
        sim.Initialize()
        return sim


def _box_geometry(plant, box: BoxConfig, name: str):
    """Registers ``box`` on the world body; returns its collision geometry id."""
    X = box.pose.transform()
    shape = Box(*box.size)
    world = plant.world_body()
    geometry_id = plant.RegisterCollisionGeometry(world, X, shape, name, CoulombFriction(0.8, 0.6))
    plant.RegisterVisualGeometry(world, X, shape, name, np.array([0.55, 0.45, 0.35, 1.0]))
    return geometry_id


def _add_world(
    builder, config: BilateralTeleopConfig, side: str, extensions: Sequence[SceneExtension]
):
    cfg: SideConfig = getattr(config, side)
    plant_config = MultibodyPlantConfig(
        time_step=config.time_step,
        discrete_contact_approximation=config.discrete_contact_approximation,
        contact_model=config.contact_model,
    )
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    plant.set_name(f"{side}_plant")
    scene_graph.set_name(f"{side}_scene_graph")
    # Fingers start where the initial gripper command holds them.
    finger = min(max(0.5 * config.operator.initial_gripper_width, 0.0), PANDA_FINGER_MAX)
    panda = add_panda(
        plant, name_prefix=side, X_WB=cfg.base.transform(), q0=[*cfg.q0, finger, finger]
    )
    boxes = []
    if cfg.with_table:
        boxes.append(_box_geometry(plant, cfg.table, cfg.table.name or "table"))
    for i, box in enumerate(cfg.obstacles):
        boxes.append(_box_geometry(plant, box, box.name or f"box{i}"))
    valves = [
        add_valve(
            plant, name=f"{side}_{v.name or f'valve{i}'}", X_WV=v.pose.transform(), params=v.params
        )
        for i, v in enumerate(cfg.valves)
    ]
    if valves and boxes:
        # A valve stands on world-fixed scenery (the valve experiment's block is an
        # obstacle box); its stem passes through a hole the box geometry does not model,
        # and a tilted valve's hub dips into the surface it is mounted on. So the moving
        # parts (hub and bar) never collide with the table or obstacles; the gripper's
        # fingers, which turn them, still do.
        handles = plant.CollectRegisteredGeometries(
            [plant.GetBodyByName("valve_handle", v.instance) for v in valves]
        )
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeBetween(GeometrySet(boxes), handles)
        )
    for ext in extensions:
        ext.add_to_plant(side, plant, cfg)
    plant.Finalize()
    return plant, scene_graph, panda, valves


def MakeBilateralTeleopDiagram(
    config: BilateralTeleopConfig,
    mapping: Mapping,
    *,
    script: Sequence[Waypoint] | None = None,
    meshcat: Meshcat | None = None,
    extensions: Sequence[SceneExtension] = (),
) -> BilateralTeleopDiagram:
    """Builds the bilateral teleoperation diagram (see the module docstring).

    Args:
        config: the setup.
        mapping: a 3D mapping, local -> remote (``IterativeMapping``, ``FlowMapping``,
            ``DirectMapping``).
        script: the scripted operator's waypoints on the local side; ``None`` adds no
            operator (the local plant's applied-force input is then exported as
            ``local_applied_spatial_force`` and the gripper command is constant).
        meshcat: if given, both worlds are drawn, the remote one offset by
            ``config.meshcat_offset``
            (visualizer prefixes ``drake/local`` and ``drake/remote``, relative to
            Meshcat's ``/drake`` root).
        extensions: hooks that add more to each world (e.g. a replay recorder).

    Returns:
        The diagram and its handles. Simulate with ``handles.create_simulator()``, or call
        ``handles.initialize_holds(context)`` on a context of your own before simulating:
        Drake's holds otherwise start at zero, a bogus first reference.

    Raises:
        ValueError: a bad config or a mapping that is not 3D.
    """
    config.validate()
    if not isinstance(mapping, Mapping) or mapping.dim != 3:
        raise ValueError(f"the bilateral diagram needs a 3D Mapping, got {mapping!r}")
    builder = DiagramBuilder()
    systems: dict = {}

    def add(system, name):
        system.set_name(name)
        systems[name] = builder.AddSystem(system)
        return system

    plants, scene_graphs, pandas, controllers, grippers, valves = {}, {}, {}, {}, {}, {}
    for side in SIDES:
        plant, sg, panda, side_valves = _add_world(builder, config, side, extensions)
        plants[side], scene_graphs[side], pandas[side] = plant, sg, panda
        valves[side] = side_valves
        for valve in side_valves:
            friction = add_valve_friction(builder, plant, valve)
            systems[friction.get_name()] = friction
        systems[plant.get_name()] = plant
        systems[sg.get_name()] = sg
        cfg: SideConfig = getattr(config, side)
        ctrl = add(
            CartesianImpedanceController(
                plant,
                panda.arm,
                panda.end_effector_frame,
                gains=cfg.scaled_gains(),
                nullspace_stiffness=cfg.nullspace_stiffness,
                joint_damping=cfg.joint_damping,
                q_nominal=panda.q0,
            ),
            f"{side}_impedance_controller",
        )
        builder.Connect(plant.get_state_output_port(panda.arm), ctrl.GetInputPort("arm_state"))
        builder.Connect(ctrl.GetOutputPort("actuation"), plant.get_actuation_input_port(panda.arm))
        grip = add(
            GripperController(
                kp=cfg.gripper.kp, kd=cfg.gripper.kd, force_limit=cfg.gripper.force_limit
            ),
            f"{side}_gripper_controller",
        )
        builder.Connect(plant.get_state_output_port(panda.hand), grip.GetInputPort("hand_state"))
        builder.Connect(grip.GetOutputPort("actuation"), plant.get_actuation_input_port(panda.hand))
        controllers[side], grippers[side] = ctrl, grip

    # The two reference paths, each through a 100 Hz hold.
    fwd = add(PoseMappingSystem(mapping, direction="forward"), "forward_mapping")
    bwd = add(PoseMappingSystem(mapping, direction="backward"), "backward_mapping")
    holds = {}
    period = config.reference_period
    for mapper, src, dst in ((fwd, "local", "remote"), (bwd, "remote", "local")):
        builder.Connect(controllers[src].GetOutputPort("ee_pose"), mapper.GetInputPort("ee_pose"))
        builder.Connect(
            controllers[src].GetOutputPort("ee_velocity"), mapper.GetInputPort("ee_velocity")
        )
        for what, n in (("pose", 7), ("velocity", 6)):
            zoh = add(ZeroOrderHold(period, n), f"{dst}_reference_{what}_hold")
            holds[f"{dst}_reference_{what}"] = zoh
            builder.Connect(mapper.GetOutputPort(f"desired_{what}"), zoh.get_input_port())
            builder.Connect(zoh.get_output_port(), controllers[dst].GetInputPort(f"desired_{what}"))

    # The operator on the local end effector, and the gripper command.
    operator = None
    if script is not None:
        operator = add(
            ScriptedOperator(
                plants["local"], pandas["local"].end_effector_frame, script, params=config.operator
            ),
            "operator",
        )
        builder.Connect(
            controllers["local"].GetOutputPort("ee_pose"), operator.GetInputPort("ee_pose")
        )
        builder.Connect(
            controllers["local"].GetOutputPort("ee_velocity"), operator.GetInputPort("ee_velocity")
        )
        builder.Connect(
            operator.GetOutputPort("applied_spatial_force"),
            plants["local"].get_applied_spatial_force_input_port(),
        )
        width_port = operator.GetOutputPort("gripper_width")
        systems["gripper_command_source"] = operator
        for port, name in (
            ("wrench", "operator_wrench"),
            ("waypoint_index", "operator_waypoint"),
            ("done", "operator_done"),
        ):
            builder.ExportOutput(operator.GetOutputPort(port), name)
    else:
        builder.ExportInput(
            plants["local"].get_applied_spatial_force_input_port(), "local_applied_spatial_force"
        )
        width_src = add(
            ConstantVectorSource([config.operator.initial_gripper_width]), "gripper_command_source"
        )
        width_port = width_src.get_output_port()
    builder.Connect(width_port, grippers["local"].GetInputPort("width_command"))
    width_hold = add(ZeroOrderHold(period, 1), "remote_gripper_command_hold")
    holds["remote_gripper_command"] = width_hold
    builder.Connect(width_port, width_hold.get_input_port())
    builder.Connect(width_hold.get_output_port(), grippers["remote"].GetInputPort("width_command"))

    # Exported ports and loggers.
    loggers: dict = {}

    def log(port, name, period_s):
        logger = LogVectorOutput(port, builder, period_s)
        logger.set_name(f"{name}_logger")
        systems[logger.get_name()] = logger
        loggers[name] = logger

    for side in SIDES:
        ctrl, plant, panda = controllers[side], plants[side], pandas[side]
        for what in ("pose", "velocity"):
            port = ctrl.GetOutputPort(f"ee_{what}")
            builder.ExportOutput(port, f"{side}_ee_{what}")
            log(port, f"{side}_ee_{what}", config.log_period)
            ref = holds[f"{side}_reference_{what}"].get_output_port()
            builder.ExportOutput(ref, f"{side}_reference_{what}")
            log(ref, f"{side}_reference_{what}", config.reference_log_period)
        log(ctrl.GetOutputPort("actuation"), f"{side}_joint_torque", config.log_period)
        log(plant.get_state_output_port(panda.arm), f"{side}_arm_state", config.log_period)
        log(grippers[side].GetOutputPort("width"), f"{side}_gripper_width", config.log_period)
        builder.ExportOutput(grippers[side].GetOutputPort("width"), f"{side}_gripper_width")
        for valve in valves[side]:
            # [angle, angular rate] (rad, rad/s), what the valve metrics need.
            name = plant.GetModelInstanceName(valve.instance)
            log(plant.get_state_output_port(valve.instance), f"{name}_state", config.log_period)
    log(width_port, "gripper_command", config.log_period)
    builder.ExportOutput(width_port, "gripper_command")
    if operator is not None:
        log(operator.GetOutputPort("wrench"), "operator_wrench", config.log_period)
        log(operator.GetOutputPort("hand_target"), "operator_hand_target", config.log_period)
        log(operator.GetOutputPort("waypoint_index"), "operator_waypoint", config.log_period)

    for ext in extensions:
        for side in SIDES:
            ext.connect(side, builder, plants[side], loggers)

    if meshcat is not None:
        for side in SIDES:
            MeshcatVisualizer.AddToBuilder(
                builder,
                scene_graphs[side],
                meshcat,
                MeshcatVisualizerParams(role=Role.kIllustration, prefix=f"drake/{side}"),
            )
        meshcat.SetTransform("drake/remote", RigidTransform(config.meshcat_offset))

    diagram = builder.Build()
    diagram.set_name("bilateral_teleop")
    return BilateralTeleopDiagram(
        diagram=diagram,
        config=config,
        plants=plants,
        scene_graphs=scene_graphs,
        pandas=pandas,
        valves=valves,
        controllers=controllers,
        grippers=grippers,
        forward_mapping=fwd,
        backward_mapping=bwd,
        holds=holds,
        operator=operator,
        loggers=loggers,
        systems=systems,
    )


def logs_to_dict(handles: BilateralTeleopDiagram, context) -> dict[str, np.ndarray]:
    """Every logger's samples as arrays: ``name`` -> ``(N, n)`` and ``name + "_t"`` -> ``(N,)``.

    Loggers with the same period share their sample times, so e.g.
    ``pandas.DataFrame({f"x{i}": d["local_ee_pose"][:, i] for i in range(3)},
    index=d["local_ee_pose_t"])`` is one call away.

    Args:
        handles: what :func:`MakeBilateralTeleopDiagram` returned.
        context: the root context of the simulation (e.g. ``simulator.get_context()``).
    """
    out: dict[str, np.ndarray] = {}
    for name, logger in handles.loggers.items():
        log = logger.FindLog(context)
        out[f"{name}_t"] = np.array(log.sample_times())
        out[name] = np.array(log.data()).T
    return out


def ee_pose(side_config: SideConfig) -> RigidTransform:
    """``X_WE`` of a side's end effector (the tool centre point) at its ``q0``."""
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    panda: PandaHandles = add_panda(plant, X_WB=side_config.base.transform(), q0=side_config.q0)
    plant.Finalize()
    return panda.end_effector_frame.CalcPoseInWorld(plant.CreateDefaultContext())


def demo_script(
    config: BilateralTeleopConfig, *, size: float = 0.12, cycles: int = 1, segment_s: float = 1.2
) -> list[Waypoint]:
    """A script that moves the local hand around a tilted square and back, turning the
    wrist and opening/closing the gripper: free-space motion for benchmarks and demos.

    Args:
        config: for the local robot's start pose.
        size: half the square's edge (m).
        cycles: how many times round.
        segment_s: duration of each move.
    """
    X0 = ee_pose(config.local)
    corners = [(size, size, 0.0), (size, -size, 0.05), (-size, -size, 0.0), (-size, size, -0.05)]
    script = []
    for c in range(cycles):
        for k, (dx, dy, dz) in enumerate(corners):
            R = X0.rotation().multiply(RollPitchYaw(0.0, 0.0, 0.5 * (-1) ** k).ToRotationMatrix())
            X = RigidTransform(R, X0.translation() + [dx, dy, dz])
            script.append(
                Waypoint(
                    X,
                    duration_s=segment_s,
                    gripper_width=0.02 if (k + c) % 2 else GRIPPER_OPEN_WIDTH,
                    position_tolerance=0.02,
                    angle_tolerance=0.15,
                    timeout_s=1.0,
                )
            )
    script.append(
        Waypoint(
            X0,
            duration_s=segment_s,
            gripper_width=GRIPPER_OPEN_WIDTH,
            position_tolerance=0.02,
            angle_tolerance=0.15,
            timeout_s=1.0,
        )
    )
    return script


__all__ = [
    "BilateralTeleopConfig",
    "BilateralTeleopDiagram",
    "BoxConfig",
    "GripperConfig",
    "MakeBilateralTeleopDiagram",
    "OperatorConfig",
    "PoseConfig",
    "SceneExtension",
    "SideConfig",
    "ValveConfig",
    "demo_script",
    "ee_pose",
    "logs_to_dict",
]
