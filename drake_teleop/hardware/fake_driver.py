"""A simulated Panda that answers the messages of Drake's Franka driver.

:func:`add_fake_panda_driver` wires a simulated Panda (arm and hand, in a MultibodyPlant
of its own) to LCM as Drake's Franka driver in torque mode does: ``lcmt_panda_status`` at
1 kHz on ``PANDA_STATUS`` (Drake's ``PandaStatusSender``), torques from
``lcmt_panda_command`` on ``PANDA_COMMAND`` applied as they are (the driver run with
``--remove_gravity_compensation``, so the commands include gravity compensation), expired
commands replaced by gravity compensation plus joint damping as the driver does; the hand
as Drake's Franka hand driver: ``lcmt_schunk_wsg_command`` in, ``lcmt_schunk_wsg_status``
out at 10 Hz (Drake's ``SchunkWsgCommandReceiver`` / ``SchunkWsgStatusSender``).
"""

import numpy as np
from drake import (
    lcmt_panda_command,
    lcmt_panda_status,
    lcmt_schunk_wsg_command,
    lcmt_schunk_wsg_status,
)
from pydrake.common.value import AbstractValue
from pydrake.manipulation import (
    PandaStatusSender,
    SchunkWsgCommandReceiver,
    SchunkWsgStatusSender,
)
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, MatrixGain

from drake_teleop.control.gripper import GripperController
from drake_teleop.hardware.interface_config import (
    FakeDriverConfig,
    InterfaceConfig,
)
from drake_teleop.robots.panda import GripperConfig

# Discrete state of FakePandaArmDriver.
_LAST_UTIME, _LAST_ARRIVAL, _RECEIVED, _REJECTED = range(4)


class FakePandaArmDriver(LeafSystem):
    """The arm side of Drake's Franka driver in torque mode, on a simulated arm.

    A command is new when its ``utime`` changed. It is valid when it expects torque
    control (``control_mode_expected == CONTROL_MODE_TORQUE``), carries ``n`` finite
    torques and no positions or velocities; invalid ones are counted and ignored (the real
    driver throws and stops). The valid command's torques are the actuation while the
    command is younger than ``expire_sec`` by its arrival (the real driver compares its
    ``utime`` with the wall clock instead); otherwise, and before the first command, the arm
    gets gravity compensation minus ``damping * v``. Either way the simulated joints'
    viscous friction ``- joint_friction * v`` (what a real Panda's joints do by
    themselves; our model has none) is added, from the current velocity.

    .. pydrake_system::

        name: FakePandaArmDriver
        input_ports:
        - lcmt_panda_command
        - arm_state
        - generalized_gravity_compensation
        output_ports:
        - actuation

    Ports:
        lcmt_panda_command (abstract): the Python ``drake.lcmt_panda_command``.
        arm_state (2n): the simulated arm's ``[q, v]``.
        generalized_gravity_compensation (nv): ``-tau_g`` of the whole plant (Drake's
            ``InverseDynamics`` in gravity-compensation mode).
        actuation (n): the arm's joint torques.

    Args:
        n: joints.
        arm_velocity_indices: the arm's entries of the plant's velocity vector.
        config: expiry and fallback damping.
        period: the driver's loop period (s).
        nv: the plant's number of velocities (size of the gravity input).
        joint_friction: viscous joint friction of the simulated arm (Nm s/rad).
    """

    def __init__(
        self,
        n: int,
        arm_velocity_indices,
        config: FakeDriverConfig,
        period: float,
        nv: int,
        joint_friction: float = 0.0,
    ):
        super().__init__()
        config.validate()
        self._n = n
        self._idx = np.asarray(arm_velocity_indices, dtype=int)
        self._expire = config.expire_sec
        self._kd = np.asarray(config.damping, dtype=float)[:n]
        if not np.isfinite(joint_friction) or joint_friction < 0:
            raise ValueError(f"joint_friction must be >= 0, got {joint_friction!r}")
        self._friction = float(joint_friction)
        self._cmd_in = self.DeclareAbstractInputPort(
            "lcmt_panda_command", AbstractValue.Make(lcmt_panda_command())
        )
        self._state_in = self.DeclareVectorInputPort("arm_state", 2 * n)
        self._g_in = self.DeclareVectorInputPort("generalized_gravity_compensation", nv)
        self._xd = self.DeclareDiscreteState(np.array([-1.0, -np.inf, 0.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("actuation", BasicVector(n), self._calc_actuation)

    def _valid(self, msg) -> bool:
        return (
            msg.control_mode_expected == lcmt_panda_status.CONTROL_MODE_TORQUE
            and msg.num_joint_torque == self._n
            and msg.num_joint_position == 0
            and msg.num_joint_velocity == 0
            and np.isfinite(msg.joint_torque).all()
        )

    def _update(self, context, discrete_state) -> None:
        x = context.get_discrete_state(self._xd).get_value().copy()
        msg = self._cmd_in.Eval(context)
        if msg.utime != 0 and float(msg.utime) != x[_LAST_UTIME]:
            x[_LAST_UTIME] = float(msg.utime)
            x[_RECEIVED] += 1
            if self._valid(msg):
                x[_LAST_ARRIVAL] = context.get_time()
            else:
                x[_REJECTED] += 1
        discrete_state.get_mutable_vector(self._xd).SetFromVector(x)

    def _calc_actuation(self, context, output) -> None:
        x = context.get_discrete_state(self._xd).get_value()
        msg = self._cmd_in.Eval(context)
        v = self._state_in.Eval(context)[self._n :]
        fresh = context.get_time() - x[_LAST_ARRIVAL] <= self._expire
        if fresh and self._valid(msg):
            tau = np.asarray(msg.joint_torque)
        else:
            tau = self._g_in.Eval(context)[self._idx] - self._kd * v
        output.SetFromVector(tau - self._friction * v)

    def counts(self, context) -> dict:
        """``received`` and ``rejected`` commands (this system's or the root context)."""
        try:
            context = self.GetMyContextFromRoot(context)
        except RuntimeError:
            pass
        x = context.get_discrete_state(self._xd).get_value()
        return {"received": int(x[_RECEIVED]), "rejected": int(x[_REJECTED])}


def add_fake_panda_driver(
    builder,
    lcm_system,
    plant,
    panda,
    interface: InterfaceConfig,
    *,
    fake: FakeDriverConfig | None = None,
    joint_friction: float = 0.0,
    gripper: GripperConfig | None = None,
    initial_width: float = 0.08,
    prefix: str = "fake_driver",
) -> dict:
    """Adds the fake driver of ``panda`` (in the finalized ``plant``) to ``builder``.

    Args:
        builder: the DiagramBuilder holding ``plant``.
        lcm_system: an ``LcmInterfaceSystem`` in ``builder`` (the driver's LCM).
        plant: the simulated world.
        panda: its :class:`~drake_teleop.robots.RobotHandles` (a Panda).
        interface: channels and rates (the same config the commanding side uses).
        fake: expiry and fallback damping.
        joint_friction: viscous friction of the simulated arm's joints (Nm s/rad): the
            side's ``joint_damping``, which an ``lcm`` side's controller leaves out.
        gripper: the finger PD gains; default :class:`GripperConfig`.
        initial_width: the finger command before any hand command arrives (m).
        prefix: system names' prefix.

    Returns:
        The added systems by name (``arm_driver``, ``status_sender``, ...).
    """
    fake = FakeDriverConfig() if fake is None else fake
    n = plant.num_positions(panda.arm)
    systems = {}

    def add(system, name):
        system.set_name(f"{prefix}_{name}")
        systems[name] = builder.AddSystem(system)
        return system

    # The arm: commands in, torques to the plant.
    cmd_sub = add(
        LcmSubscriberSystem.Make(interface.command_channel, lcmt_panda_command, lcm_system),
        "command_subscriber",
    )
    idx = plant.GetVelocitiesFromArray(
        panda.arm, np.arange(plant.num_velocities(), dtype=float)
    ).astype(int)
    arm = add(
        FakePandaArmDriver(n, idx, fake, interface.period, plant.num_velocities(), joint_friction),
        "arm_driver",
    )
    gravity = add(
        InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation),
        "gravity_compensation",
    )
    builder.Connect(plant.get_state_output_port(), gravity.get_input_port_estimated_state())
    builder.Connect(
        gravity.get_output_port_generalized_force(),
        arm.GetInputPort("generalized_gravity_compensation"),
    )
    builder.Connect(cmd_sub.get_output_port(), arm.GetInputPort("lcmt_panda_command"))
    builder.Connect(plant.get_state_output_port(panda.arm), arm.GetInputPort("arm_state"))
    builder.Connect(arm.GetOutputPort("actuation"), plant.get_actuation_input_port(panda.arm))

    # The status, by Drake's PandaStatusSender.
    demux = add(Demultiplexer([n, n]), "state_demux")
    builder.Connect(plant.get_state_output_port(panda.arm), demux.get_input_port())
    sender = add(PandaStatusSender(n), "status_sender")
    builder.Connect(demux.get_output_port(0), sender.get_position_measured_input_port())
    builder.Connect(demux.get_output_port(1), sender.get_velocity_measured_input_port())
    for port in (sender.get_torque_commanded_input_port(), sender.get_torque_measured_input_port()):
        builder.Connect(arm.GetOutputPort("actuation"), port)
    zeros = add(ConstantVectorSource(np.zeros(n)), "zero_external_torque")
    builder.Connect(zeros.get_output_port(), sender.get_torque_external_input_port())
    status_pub = add(
        LcmPublisherSystem.Make(
            interface.status_channel,
            lcmt_panda_status,
            lcm_system,
            publish_period=interface.period,
            use_cpp_serializer=True,
        ),
        "status_publisher",
    )
    builder.Connect(sender.get_output_port(), status_pub.get_input_port())

    # The hand, as Drake's Franka hand driver: width commands, width status.
    gripper = GripperConfig() if gripper is None else gripper
    grip = add(
        GripperController(kp=gripper.kp, kd=gripper.kd, force_limit=gripper.force_limit),
        "gripper_controller",
    )
    builder.Connect(plant.get_state_output_port(panda.hand), grip.GetInputPort("hand_state"))
    builder.Connect(grip.GetOutputPort("actuation"), plant.get_actuation_input_port(panda.hand))
    if interface.hand_command_channel:
        hand_sub = add(
            LcmSubscriberSystem.Make(
                interface.hand_command_channel,
                lcmt_schunk_wsg_command,
                lcm_system,
                use_cpp_serializer=True,
            ),
            "hand_command_subscriber",
        )
        receiver = add(
            SchunkWsgCommandReceiver(
                initial_position=initial_width, initial_force=gripper.force_limit
            ),
            "hand_command_receiver",
        )
        builder.Connect(hand_sub.get_output_port(), receiver.get_input_port())
        builder.Connect(receiver.get_position_output_port(), grip.GetInputPort("width_command"))
        # The two fingers' sum: the width and its rate.
        width = add(MatrixGain(np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0]])), "width")
        builder.Connect(plant.get_state_output_port(panda.hand), width.get_input_port())
        hand_sender = add(SchunkWsgStatusSender(), "hand_status_sender")
        builder.Connect(width.get_output_port(), hand_sender.get_state_input_port())
        # Franka's GripperState has no force; the real hand driver reports 0 too.
        no_force = add(ConstantVectorSource(np.zeros(1)), "hand_force")
        builder.Connect(no_force.get_output_port(), hand_sender.get_force_input_port())
        hand_pub = add(
            LcmPublisherSystem.Make(
                interface.hand_status_channel,
                lcmt_schunk_wsg_status,
                lcm_system,
                publish_period=interface.hand_period,
                use_cpp_serializer=True,
            ),
            "hand_status_publisher",
        )
        builder.Connect(hand_sender.get_output_port(), hand_pub.get_input_port())
    else:
        hold = add(ConstantVectorSource(np.array([initial_width])), "hand_width")
        builder.Connect(hold.get_output_port(), grip.GetInputPort("width_command"))
    return systems


__all__ = ["FakePandaArmDriver", "add_fake_panda_driver"]
