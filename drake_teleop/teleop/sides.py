"""Each side of the bilateral diagram, added to the builder by
:func:`~drake_teleop.teleop.bilateral.MakeBilateralTeleopDiagram`: its world (or its
robot over LCM, with a fake driver where asked), the impedance controller on the arm, the
torque guard and the gripper controller (:func:`add_sides`); and one side's world alone
behind a fake driver (:func:`make_fake_driver_diagram`)."""

from dataclasses import dataclass

from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.lcm import DrakeLcm
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem
from pydrake.systems.primitives import Adder, PassThrough

from drake_teleop.control.arm_stack import ArmControlStack
from drake_teleop.control.gripper import GripperController
from drake_teleop.control.impedance import CartesianImpedanceController
from drake_teleop.hardware.fake_driver import add_fake_panda_driver
from drake_teleop.hardware.lcm_side import add_lcm_side
from drake_teleop.link import link_functions
from drake_teleop.robots.control_plant import make_control_plant
from drake_teleop.robots.panda import PANDA_FINGER_MAX
from drake_teleop.teleop.bilateral_config import (
    SIDES,
    BilateralTeleopConfig,
)
from drake_teleop.world.moving_box import BoxPathSource
from drake_teleop.world.valve_friction import add_valve_friction
from drake_teleop.world.world import add_world
from drake_teleop.world.world_config import SideConfig

__all__ = [
    "SideSystems",
    "add_sides",
    "initial_finger",
    "make_fake_driver_diagram",
    "plant_config",
]


def initial_finger(config: BilateralTeleopConfig) -> float:
    """Fingers start where the initial gripper command holds them."""
    return min(max(0.5 * config.operator.initial_gripper_width, 0.0), PANDA_FINGER_MAX)


def plant_config(config: BilateralTeleopConfig) -> MultibodyPlantConfig:
    """The step and contact model of both worlds' plants."""
    return MultibodyPlantConfig(
        time_step=config.time_step,
        discrete_contact_approximation=config.discrete_contact_approximation,
        contact_model=config.contact_model,
    )


@dataclass
class SideSystems:
    """What :func:`add_sides` added, each a dict by side (``"local"``, ``"remote"``).

    Attributes:
        plants: the world's plant (a simulated side) or the model plant of a robot over
            LCM.
        scene_graphs: the simulated sides' scene graphs.
        robots: each side's :class:`~drake_teleop.robots.RobotHandles`.
        controllers: the impedance controllers.
        grippers: the gripper controllers (simulated sides with a hand).
        valves: the valves of each world (empty for a real robot).
        arm_states: the measured arm state output port.
        widths: the finger width output port.
        width_inputs: the width command's input port.
        lcm_sides: the LCM wiring of each ``lcm`` side.
        lcms: the ``DrakeLcmInterface`` of each ``lcm`` side.
    """

    plants: dict
    scene_graphs: dict
    robots: dict
    controllers: dict
    grippers: dict
    valves: dict
    arm_states: dict
    widths: dict
    width_inputs: dict
    lcm_sides: dict
    lcms: dict


def add_sides(
    builder,
    config,
    extensions,
    *,
    lcm,
    script,
    add,
    systems: dict,
) -> SideSystems:
    """Adds both sides to ``builder`` (the arguments as
    :func:`~drake_teleop.teleop.bilateral.MakeBilateralTeleopDiagram`'s; ``add(system,
    name)`` adds and names a system and records it in ``systems``)."""
    plants, scene_graphs, robots, controllers, grippers, valves = {}, {}, {}, {}, {}, {}
    # Per side: the measured arm state, the finger width, the width command's input and
    # where the arm torque goes (a plant's actuation or an LCM arm's torque input).
    arm_states, widths, width_inputs, torque_inputs = {}, {}, {}, {}
    lcm_sides, fakes, lcms = {}, {}, dict(lcm or {})
    for side in SIDES:
        cfg: SideConfig = getattr(config, side)
        simulated = not cfg.interface.is_lcm or side in config.fake_drivers
        robot = None
        if simulated:
            plant, sg, robot, side_valves = add_world(
                builder,
                plant_config(config),
                side,
                cfg,
                finger=initial_finger(config),
                extensions=extensions,
            )
            plants[side], scene_graphs[side] = plant, sg
            for mb in cfg.moving_box:
                path = add(BoxPathSource(mb), f"{side}_moving_box_path")
                instance = plant.GetModelInstanceByName(f"{side}_{mb.box.name or 'moving_box'}")
                builder.Connect(
                    path.get_output_port(), plant.get_desired_state_input_port(instance)
                )
            valves[side] = side_valves
            if side_valves:
                # One friction system for all of this world's valves (cheaper per step).
                friction = add_valve_friction(builder, plant, side_valves)
                systems[friction.get_name()] = friction
            systems[plant.get_name()] = plant
            systems[sg.get_name()] = sg
        else:
            valves[side] = []
        if cfg.interface.is_lcm:
            if side not in lcms:
                lcms[side] = DrakeLcm(cfg.interface.lcm_url)
            lcm_system = add(LcmInterfaceSystem(lcms[side]), f"{side}_lcm")
            lcm_side = add_lcm_side(
                builder, side, cfg, lcm_system, lcms[side], finger_q=initial_finger(config), add=add
            )
            lcm_sides[side] = lcm_side
            if side in config.fake_drivers:
                fakes[side] = add_fake_panda_driver(
                    builder,
                    lcm_system,
                    plant,
                    robot,
                    cfg.interface,
                    fake=config.fake_driver,
                    joint_friction=cfg.joint_damping,
                    gripper=cfg.gripper,
                    initial_width=config.operator.initial_gripper_width,
                    prefix=f"{side}_fake_driver",
                )
                systems.update({s.get_name(): s for s in fakes[side].values()})
            else:
                plants[side] = lcm_side.model_plant
            # The handles of the simulated world where there is one (a fake driver's).
            robots[side] = robot if robot is not None else lcm_side.robot
            model_plant, model_robot = lcm_side.model_plant, lcm_side.robot
            arm_states[side] = lcm_side.arm_state
            torque_inputs[side] = lcm_side.arm.GetInputPort("torque")
        else:
            robots[side] = robot
            # The controller's J, C v and tau_g in a plant of the robot alone: the same
            # floats as in the world's plant (whose valves and blocks are other trees),
            # at two thirds of the cost at 1 kHz (robots.control_plant).
            model_plant, model_robot = make_control_plant(cfg, initial_finger(config))
            arm_states[side] = plant.get_state_output_port(robot.arm)
            torque_inputs[side] = plant.get_actuation_input_port(robot.arm)
        law = dict(
            gains=cfg.scaled_gains(),
            nullspace_stiffness=cfg.nullspace_stiffness,
            # It stands in for the Panda's joint friction: a real robot has its own
            # (and a fake driver applies it to its arm), so an LCM side leaves it out.
            joint_damping=0.0 if cfg.interface.is_lcm else cfg.joint_damping,
            q_nominal=model_robot.q0,
            torque_limits=model_robot.tau_max,
        )
        fused = config.arm_control == "fused"
        if fused:
            # Controller and guard in one system of compiled kinematics and laws.
            ctrl = add(
                ArmControlStack(
                    model_plant,
                    model_robot.arm,
                    model_robot.end_effector_frame,
                    guard=(
                        link_functions.torque_guard_args(config, model_plant, model_robot.arm)
                        if config.safety.enabled
                        else None
                    ),
                    **law,
                ),
                f"{side}_arm_control_stack",
            )
        else:
            ctrl = add(
                CartesianImpedanceController(
                    model_plant, model_robot.arm, model_robot.end_effector_frame, **law
                ),
                f"{side}_impedance_controller",
            )
        builder.Connect(arm_states[side], ctrl.GetInputPort("arm_state"))
        controllers[side] = ctrl
        torque_dest = torque_inputs[side]
        if cfg.interface.is_lcm and side == "local" and script is not None:
            # On a local LCM robot the scripted operator's push is added to the command
            # (J^T w, see WrenchToJointTorques; its input 1 is connected with the operator).
            total = add(
                Adder(2, model_plant.num_positions(model_robot.arm)), "local_command_torque"
            )
            builder.Connect(total.get_output_port(), torque_dest)
            torque_dest = total.get_input_port(0)
        if fused:  # the guard (if safety.enabled) is in the stack
            builder.Connect(ctrl.GetOutputPort("guarded_actuation"), torque_dest)
        elif config.safety.enabled:  # torque-rate limit and joint walls (link.link_functions)
            link_functions.add_torque_guard(
                builder,
                config,
                model_plant,
                model_robot.arm,
                ctrl,
                side,
                arm_states[side],
                torque_dest,
                add,
            )
        else:
            builder.Connect(ctrl.GetOutputPort("actuation"), torque_dest)
        if cfg.interface.is_lcm and lcm_sides[side].width is not None:
            width_inputs[side] = lcm_sides[side].width_command
            widths[side] = lcm_sides[side].width
            continue
        if cfg.interface.is_lcm:
            # No hand channel: the hand is not commanded; log the command as its width.
            width_src = add(PassThrough(1), f"{side}_width_command")
            width_inputs[side] = width_src.get_input_port()
            widths[side] = width_src.get_output_port()
            continue
        if robot.hand is None:  # a robot without a gripper: no width to command or log
            continue
        grip = add(
            GripperController(
                kp=cfg.gripper.kp, kd=cfg.gripper.kd, force_limit=cfg.gripper.force_limit
            ),
            f"{side}_gripper_controller",
        )
        builder.Connect(plant.get_state_output_port(robot.hand), grip.GetInputPort("hand_state"))
        builder.Connect(grip.GetOutputPort("actuation"), plant.get_actuation_input_port(robot.hand))
        grippers[side] = grip
        width_inputs[side] = grip.GetInputPort("width_command")
        widths[side] = grip.GetOutputPort("width")
    return SideSystems(
        plants=plants,
        scene_graphs=scene_graphs,
        robots=robots,
        controllers=controllers,
        grippers=grippers,
        valves=valves,
        arm_states=arm_states,
        widths=widths,
        width_inputs=width_inputs,
        lcm_sides=lcm_sides,
        lcms=lcms,
    )


def make_fake_driver_diagram(
    config: BilateralTeleopConfig,
    side: str,
    *,
    lcm_url: str = "",
    fake=None,
    meshcat=None,
    lcm=None,
):
    """The standalone fake driver (``drake-teleop fake-panda-driver``): ``side``'s world of
    ``config`` (base, start posture, table, obstacles, valves, channels) simulated behind
    LCM on ``lcm_url`` (or on ``lcm``, a ``DrakeLcm`` already open, e.g. by
    :func:`~drake_teleop.hardware.lcm_url.open_lcm`).

    Returns:
        ``(diagram, arm_driver, lcm)``: the diagram, its
        :class:`~drake_teleop.hardware.fake_driver.FakePandaArmDriver` and
        the ``DrakeLcm`` it serves on (keep it alive as long as the diagram).
    """
    builder = DiagramBuilder()
    plant, scene_graph, panda, valves = add_world(
        builder, plant_config(config), side, getattr(config, side), finger=initial_finger(config)
    )
    for valve in valves:
        add_valve_friction(builder, plant, valve)
    lcm = DrakeLcm(lcm_url) if lcm is None else lcm
    lcm_system = builder.AddSystem(LcmInterfaceSystem(lcm))
    cfg = getattr(config, side)
    systems = add_fake_panda_driver(
        builder,
        lcm_system,
        plant,
        panda,
        cfg.interface,
        fake=fake,
        joint_friction=cfg.joint_damping,
        gripper=cfg.gripper,
        initial_width=config.operator.initial_gripper_width,
    )
    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
        )
    diagram = builder.Build()
    diagram.set_name("fake_panda_driver")
    return diagram, systems["arm_driver"], lcm
