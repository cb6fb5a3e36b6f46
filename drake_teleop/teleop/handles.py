"""What :func:`~drake_teleop.teleop.bilateral.MakeBilateralTeleopDiagram` returns and
takes besides the config and the world hook
(:class:`~drake_teleop.world.world.SceneExtension`): the diagram's handles
(:class:`BilateralTeleopDiagram`: its subsystems, a ready simulator, the logs), the operator
wiring hook and the error of a robot over LCM; and the loggers the builder adds
(:func:`add_loggers`), which :func:`logs_to_dict` reads."""

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import LogVectorOutput

from drake_teleop.common import interrupt
from drake_teleop.link import link_functions
from drake_teleop.link.reference_hold import LatentReferenceHold
from drake_teleop.operators.scripted import ScriptedOperator
from drake_teleop.teleop.bilateral_config import (
    SIDES,
    BilateralTeleopConfig,
)
from drake_teleop.teleop.mapping_system import PoseMappingSystem
from drake_teleop.teleop.meshcat_view import place_worlds


class RobotInterfaceError(RuntimeError):
    """An ``lcm`` side stopped commanding (or never started); the message is one line.

    Attributes:
        at_start: the side never started commanding (a start-up check refused).
    """

    def __init__(self, message: str, *, at_start: bool = False):
        super().__init__(message)
        self.at_start = at_start


@dataclass
class OperatorWiring:
    """What an operator factory (``make_operator``) may connect to, by side: the plants,
    robots, controllers, gripper-width output ports and valves, and the config."""

    plants: dict
    robots: dict
    controllers: dict
    widths: dict
    valves: dict
    config: BilateralTeleopConfig


@dataclass
class BilateralTeleopDiagram:
    """The built diagram and the handles a caller needs.

    Attributes:
        diagram: the root diagram.
        config: the configuration it was built from.
        plants: ``{"local": plant, "remote": plant}``; for an ``lcm`` side the fake
            driver's simulated plant, or without one the controller's model plant.
        scene_graphs: the two SceneGraphs.
        robots: the two robots' handles (:class:`~drake_teleop.robots.RobotHandles`) in
            ``plants`` (an ``lcm`` side without a fake driver: its model plant).
        valves: per side, the list of :class:`~drake_teleop.world.valve_model.ValveHandles`.
        controllers: the two :class:`CartesianImpedanceController` s.
        grippers: the :class:`GripperController` s, of the sides whose robot has a hand.
        forward_mapping, backward_mapping: the two :class:`PoseMappingSystem` s.
        holds: the zero-order holds by name (``remote_reference_pose``, ...); with an
            evaluation latency, one :class:`LatentReferenceHold` per path instead
            (``remote_reference``, ``local_reference``) beside ``remote_gripper_command``.
        operator: the :class:`ScriptedOperator`, or ``None`` without a script.
        loggers: ``VectorLogSink`` s by signal name (see :func:`logs_to_dict`).
        systems: every named subsystem by name.
        lcm_arms: per ``lcm`` side, its :class:`~drake_teleop.hardware.panda_lcm.PandaLcmArm`.
        lcms: per ``lcm`` side, its ``DrakeLcmInterface``.
        meshcat: the Meshcat both worlds are drawn in, or ``None``.
        link: the channels, feedback and safety systems
            (:class:`~drake_teleop.link.link_functions.LinkHandles`; empty with
            ``config.safety.enabled`` off).
        cuts: a half diagram's exported cut ports
            (:class:`~drake_teleop.teleop.split.Cuts`), or ``None`` for the
            whole diagram; a half holds only its side's entries (the other mapping system
            is ``None``).
    """

    diagram: object
    config: BilateralTeleopConfig
    plants: dict
    scene_graphs: dict
    robots: dict
    valves: dict
    controllers: dict
    grippers: dict
    forward_mapping: PoseMappingSystem | None
    backward_mapping: PoseMappingSystem | None
    holds: dict
    operator: ScriptedOperator | None
    loggers: dict
    systems: dict
    lcm_arms: dict = field(default_factory=dict)
    lcms: dict = field(default_factory=dict)
    meshcat: Meshcat | None = None
    link: link_functions.LinkHandles = field(default_factory=link_functions.LinkHandles)
    cuts: object = None

    def initialize_holds(self, root_context) -> None:
        """Set the holds to the mapped initial poses (instead of zeros) in ``root_context``.

        Drake's zero-order hold starts at zero until its first sample; a zero quaternion
        as the first reference would yank the robots during the first step.
        """
        for hold in self.holds.values():
            ctx = hold.GetMyMutableContextFromRoot(root_context)
            if isinstance(hold, LatentReferenceHold):
                hold.initialize(ctx)
            else:
                hold.SetVectorState(ctx, hold.get_input_port().Eval(ctx))
        for mapping in (self.forward_mapping, self.backward_mapping):
            if mapping is not None:  # a half diagram has one
                mapping.reset_timing(mapping.GetMyMutableContextFromRoot(root_context))

    def create_simulator(self) -> Simulator:
        """A Simulator of :attr:`diagram` alone, the holds initialized and ``Initialize()``
        called.

        Without a scripted operator the diagram's ``gripper_width_command`` input is fixed
        here to ``config.operator.initial_gripper_width`` (and the applied force is zero);
        to drive the local robot from your own systems, add :attr:`diagram` to a builder of
        your own, connect those inputs, and call :meth:`initialize_holds` on its context.
        """
        sim = Simulator(self.diagram)
        ctx = sim.get_mutable_context()
        if self.operator is None:
            self.diagram.GetInputPort("gripper_width_command").FixValue(
                ctx, [self.config.operator.initial_gripper_width]
            )
        self.initialize_holds(ctx)
        arms = list(self.lcm_arms.values())
        # A stop request (Ctrl-C in a command, drake_teleop.common.interrupt) ends AdvanceTo at
        # the next step; so does a fault of a robot over LCM.
        stop = interrupt.simulator_monitor(self.diagram)

        def monitor(root_context):
            status = stop(root_context)
            if status.severity() != status.Severity.kSucceeded:
                return status
            for arm in arms:
                status = arm.monitor(root_context)
                if status.severity() != status.Severity.kSucceeded:
                    return status
            return status

        sim.set_monitor(monitor if arms else stop)
        if self.lcm_arms:
            # Evaluate the controllers once now: their first evaluation loads compiled
            # kernels (about a second), which must not happen while a robot waits.
            for ctrl in self.controllers.values():
                ctrl.GetOutputPort("actuation").Eval(ctrl.GetMyContextFromRoot(ctx))
            if any(not lcm.get_lcm_url().startswith("memq") for lcm in self.lcms.values()):
                # A real driver runs in real time: so must the controller.
                sim.set_target_realtime_rate(1.0)
        sim.Initialize()
        self.place_worlds()
        return sim

    def interface_faults(self, root_context) -> list[str]:
        """One line per ``lcm`` side whose commands stopped (or never started), and why."""
        faults = (arm.fault_message(root_context) for arm in self.lcm_arms.values())
        return [f for f in faults if f is not None]

    def check_interfaces(self, root_context) -> None:
        """Raises :class:`RobotInterfaceError` with the first faulty side's line."""
        for arm in self.lcm_arms.values():
            message = arm.fault_message(root_context)
            if message is not None:
                raise RobotInterfaceError(message, at_start=not arm.counts(root_context)["started"])

    def interface_counts(self, root_context) -> dict:
        """Per ``lcm`` side: status messages ``received``, ``rejected_nan``, ``started``,
        ``fault`` (see :meth:`PandaLcmArm.counts`)."""
        return {side: arm.counts(root_context) for side, arm in self.lcm_arms.items()}

    def place_worlds(self) -> None:
        """With a Meshcat: the remote world beside the local one and a camera framing both
        (see :func:`~drake_teleop.teleop.meshcat_view.place_worlds`). The visualizers
        delete their paths, the offset included, when a simulation initializes: call this
        after ``Simulator.Initialize()`` when simulating a builder of your own.
        """
        if self.meshcat is not None:
            place_worlds(self.meshcat, self.config)


def add_loggers(
    builder,
    config,
    sides,
    *,
    systems: dict,
    reference_ports: dict,
    link,
    holds: dict,
    width_port,
    operator,
) -> dict:
    """Exports each side's end-effector, reference and width ports and logs them with the
    joint torques, arm states, LCM torques, valve states, the gripper command and the
    operator's outputs; returns the loggers by name (what :func:`logs_to_dict` reads)."""
    controllers, arm_states, widths = sides.controllers, sides.arm_states, sides.widths
    lcm_sides, plants, valves = sides.lcm_sides, sides.plants, sides.valves
    loggers: dict = {}

    def log(port, name, period_s):
        logger = LogVectorOutput(port, builder, period_s)
        logger.set_name(f"{name}_logger")
        systems[logger.get_name()] = logger
        loggers[name] = logger

    for side in SIDES:
        ctrl = controllers[side]
        for what in ("pose", "velocity"):
            port = ctrl.GetOutputPort(f"ee_{what}")
            builder.ExportOutput(port, f"{side}_ee_{what}")
            log(port, f"{side}_ee_{what}", config.log_period)
            # What the controller tracks (after the channel and the safety layer).
            ref = reference_ports.get(f"{side}_reference_{what}") or (
                link_functions.controller_reference_port(link, side, what, holds)
            )
            builder.ExportOutput(ref, f"{side}_reference_{what}")
            log(ref, f"{side}_reference_{what}", config.reference_log_period)
        log(ctrl.GetOutputPort("actuation"), f"{side}_joint_torque", config.log_period)
        log(arm_states[side], f"{side}_arm_state", config.log_period)
        if side in widths:
            log(widths[side], f"{side}_gripper_width", config.log_period)
            builder.ExportOutput(widths[side], f"{side}_gripper_width")
        if side in lcm_sides:
            arm = lcm_sides[side].arm
            log(arm.GetOutputPort("torque_command"), f"{side}_torque_command", config.log_period)
            log(arm.GetOutputPort("measured_torque"), f"{side}_measured_torque", config.log_period)
        plant = plants[side]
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
    return loggers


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


__all__ = [
    "BilateralTeleopDiagram",
    "OperatorWiring",
    "RobotInterfaceError",
    "logs_to_dict",
]
