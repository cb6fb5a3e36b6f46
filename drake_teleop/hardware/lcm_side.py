"""Wiring of one side of the bilateral diagram over LCM (used by
:func:`drake_teleop.teleop.bilateral.MakeBilateralTeleopDiagram`)."""

from dataclasses import dataclass

import numpy as np
from drake import lcmt_panda_status, lcmt_schunk_wsg_command, lcmt_schunk_wsg_status
from pydrake.manipulation import SchunkWsgCommandSender, SchunkWsgStatusReceiver
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import MatrixGain

from drake_teleop.hardware.panda_lcm import PandaLcmArm
from drake_teleop.robots import RobotHandles
from drake_teleop.robots.control_plant import make_control_plant


@dataclass
class LcmSide:
    """What :func:`add_lcm_side` added.

    Attributes:
        model_plant: the side's Panda (arm and hand at the side's base), finalized and
            never simulated: the controller evaluates ``J``, ``M``, ``c``, ``g`` on it.
        robot: its handles.
        arm: the :class:`PandaLcmArm`.
        arm_state: its measured ``[q, v]`` output port.
        width_command: the hand's width command input port (``None`` without a hand
            channel).
        width: the measured finger width output port (``None`` without a hand channel).
    """

    model_plant: MultibodyPlant
    robot: RobotHandles
    arm: PandaLcmArm
    arm_state: object
    width_command: object
    width: object


def make_model_plant(side_config, finger_q: float) -> tuple[MultibodyPlant, RobotHandles]:
    """A finalized continuous plant of the side's robot (a Panda: the config checks it;
    no scene graph, no scenery): :func:`~drake_teleop.robots.control_plant.make_control_plant`."""
    return make_control_plant(side_config, finger_q)


def add_lcm_side(
    builder, side: str, side_config, lcm_system, lcm, *, finger_q: float, add
) -> LcmSide:
    """Adds the LCM interface of ``side`` to ``builder``.

    Args:
        builder: the diagram builder.
        side: ``"local"`` or ``"remote"`` (names, messages).
        side_config: the side's ``SideConfig`` (``interface``, ``robot``, ``q0``, ``base``,
            gripper).
        lcm_system: the ``LcmInterfaceSystem`` in ``builder`` for this side's LCM.
        lcm: the same LCM (``DrakeLcmInterface``), for the arm's publisher.
        finger_q: finger position of the model plant (m).
        add: ``add(system, name)`` adding a named system to ``builder``.
    """
    iface = side_config.interface
    plant, robot = make_model_plant(side_config, finger_q)
    n = plant.num_positions(robot.arm)
    # The robot's torque limits: the model's effort limits (the controller's too).
    limits = robot.tau_max
    status = add(
        LcmSubscriberSystem.Make(iface.status_channel, lcmt_panda_status, lcm_system),
        f"{side}_status_subscriber",
    )
    arm = add(
        PandaLcmArm(lcm, iface, side_config.initial_q(), limits, name=side), f"{side}_lcm_arm"
    )
    assert arm.num_joints == n
    builder.Connect(status.get_output_port(), arm.GetInputPort("lcmt_panda_status"))
    width_command = width = None
    if iface.hand_command_channel:
        sender = add(
            SchunkWsgCommandSender(default_force_limit=side_config.gripper.force_limit),
            f"{side}_hand_command_sender",
        )
        pub = add(
            LcmPublisherSystem.Make(
                iface.hand_command_channel,
                lcmt_schunk_wsg_command,
                lcm_system,
                publish_period=iface.hand_period,
                use_cpp_serializer=True,
            ),
            f"{side}_hand_command_publisher",
        )
        builder.Connect(sender.get_command_output_port(), pub.get_input_port())
        width_command = sender.get_position_input_port()
        sub = add(
            LcmSubscriberSystem.Make(
                iface.hand_status_channel,
                lcmt_schunk_wsg_status,
                lcm_system,
                use_cpp_serializer=True,
            ),
            f"{side}_hand_status_subscriber",
        )
        receiver = add(SchunkWsgStatusReceiver(), f"{side}_hand_status_receiver")
        builder.Connect(sub.get_output_port(), receiver.get_status_input_port())
        pick = add(MatrixGain(np.array([[1.0, 0.0]])), f"{side}_hand_width")
        builder.Connect(receiver.get_state_output_port(), pick.get_input_port())
        width = pick.get_output_port()
    return LcmSide(
        model_plant=plant,
        robot=robot,
        arm=arm,
        arm_state=arm.GetOutputPort("arm_state"),
        width_command=width_command,
        width=width,
    )


__all__ = ["LcmSide", "add_lcm_side", "make_model_plant"]
