"""The bilateral teleoperation diagram: two robot worlds coupled through a motion mapping.

The local world (the operator's) and the remote world each have their own
MultibodyPlant and SceneGraph, stepping at ``time_step`` (1 kHz), a robot (any
:class:`~drake_teleop.robots.RobotConfig`, a Panda by default; the two may differ) welded
to a table, a Cartesian impedance controller on the arm and a PD gripper controller. The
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

The config is in :mod:`.bilateral_config`, the handles the builder returns (and its
loggers) in :mod:`.handles`, each side's robot, controllers and LCM wiring in
:mod:`.sides` (one side's world in :mod:`drake_teleop.world.world`); this module holds the
builder.
"""

from collections.abc import Sequence

from pydrake.geometry import (
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Role,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import PassThrough, ZeroOrderHold

from drake_teleop.hardware.operator_torques import WrenchToJointTorques
from drake_teleop.link import link_functions
from drake_teleop.mappings.base import Mapping
from drake_teleop.operators.scripted import ScriptedOperator
from drake_teleop.operators.scripted_config import Waypoint
from drake_teleop.refit.online_refit import add_online_refit
from drake_teleop.teleop.bilateral_config import (
    BilateralTeleopConfig,
)
from drake_teleop.teleop.handles import (
    BilateralTeleopDiagram,
    OperatorWiring,
    add_loggers,
)
from drake_teleop.teleop.mapping_system import PoseMappingSystem
from drake_teleop.teleop.meshcat_view import place_worlds
from drake_teleop.teleop.sides import add_sides
from drake_teleop.teleop.split import (
    SAMPLE_LAG,
    check_half,
    cut_to_half,
)
from drake_teleop.world.world import SceneExtension


def MakeBilateralTeleopDiagram(
    config: BilateralTeleopConfig,
    mapping: Mapping,
    *,
    script: Sequence[Waypoint] | None = None,
    meshcat: Meshcat | None = None,
    extensions: Sequence[SceneExtension] = (),
    lcm: dict | None = None,
    refit=None,
    make_operator=None,
    half: str | None = None,
) -> BilateralTeleopDiagram:
    """Builds the bilateral teleoperation diagram (see the module docstring).

    Args:
        config: the setup.
        mapping: a 3D mapping, local -> remote (``IterativeMapping``, ``FlowMapping``,
            ``DirectMapping``).
        script: the scripted operator's waypoints on the local side; ``None`` adds no
            operator and exports the local plant's applied-force input as
            ``local_applied_spatial_force`` (``ExternallyAppliedSpatialForce`` list) and
            the gripper command as ``gripper_width_command`` (1: width, m), for a
            source of your own (see :meth:`BilateralTeleopDiagram.create_simulator`).
        meshcat: if given, both worlds are drawn, the remote one offset by
            ``config.meshcat_offset``
            (visualizer prefixes ``drake/local`` and ``drake/remote``, relative to
            Meshcat's ``/drake`` root).
        extensions: hooks that add more to each world (e.g. a replay recorder); only
            simulated worlds (a fake driver's included) get them.
        lcm: per side in ``lcm`` mode, the ``DrakeLcmInterface`` to use (default: a
            ``DrakeLcm`` of the side's ``interface.lcm_url``).
        refit: an :class:`~drake_teleop.refit.online_refit.OnlineRefit`: estimate the
            valves' poses and re-fit the mapping online when they move (system
            ``mapping_updater``; both mapping systems then take its ``mapping``).
        make_operator: instead of a ``script`` (simulated sides only),
            ``make_operator(builder, wiring)`` adds an operator system of its own to
            ``builder`` and returns it (``wiring``: an :class:`OperatorWiring`). It must
            have the :class:`ScriptedOperator`'s ports (``ee_pose``, ``ee_velocity`` in;
            ``applied_spatial_force``, ``wrench``, ``gripper_width``, ``waypoint_index``,
            ``done``, ``hand_target`` out), which are wired and logged as the scripted
            operator's; it wires any other inputs itself (e.g. the camera operator's view
            of the remote side).
        half: ``"local"`` or ``"remote"``: build only that side's half of the diagram,
            its cut signals exported (:mod:`.split`; simulated sides with a script
            only). :class:`~.split_run.ParallelSides` runs two halves.

    An ``lcm`` side has no simulated plant (unless faked): :class:`PandaLcmArm` feeds
    the controller the measured state from the driver's status messages and publishes its
    torques; the controller evaluates ``J``, ``M``, ``c``, ``g`` on a model plant. A
    scripted operator on an ``lcm`` local side adds its wrench to the command as
    ``J^T w``; without a script no ``local_applied_spatial_force`` input is exported for
    it (the operator's own hand pushes the robot).

    Returns:
        The diagram and its handles. Simulate with ``handles.create_simulator()``, or call
        ``handles.initialize_holds(context)`` on a context of your own before simulating:
        Drake's holds otherwise start at zero, a bogus first reference.

    Raises:
        ValueError: a bad config or a mapping that is not 3D.
    """
    _check_arguments(config, mapping, script, meshcat, extensions, refit, make_operator, half)
    builder = DiagramBuilder()
    systems: dict = {}

    def add(system, name):
        system.set_name(name)
        systems[name] = builder.AddSystem(system)
        return system

    sides = add_sides(builder, config, extensions, lcm=lcm, script=script, add=add, systems=systems)
    fwd, bwd, updater = _add_mappings(builder, mapping, refit, sides, add)
    # A half diagram's receivers of the other side's signals sample just after each
    # sample time, when that side's value has arrived (teleop.split).
    lag = 0.0 if half is None else SAMPLE_LAG
    holds = {}
    link, reference_ports = _add_reference_paths(
        builder, config, fwd, bwd, sides.controllers, holds, add, lag
    )
    operator = _add_operator(builder, config, sides, script, make_operator, add, systems)
    if make_operator is None and script is not None and refit is not None and refit.operator_waits:
        # The scripted operator does not grasp while the remote robot re-aligns after a
        # re-fit, as a person watching it would not.
        builder.Connect(updater.GetOutputPort("busy"), operator.GetInputPort("busy"))
    width_port = _wire_operator(builder, config, sides, operator, add, systems)
    _add_gripper_command(builder, config, sides.width_inputs, width_port, link, holds, add, lag)
    loggers = add_loggers(
        builder,
        config,
        sides,
        systems=systems,
        reference_ports=reference_ports,
        link=link,
        holds=holds,
        width_port=width_port,
        operator=operator,
    )
    for ext in extensions:
        for side in sides.scene_graphs:  # simulated worlds only (a real robot has none)
            ext.connect(side, builder, sides.plants[side], loggers)
    if meshcat is not None:
        _add_visualizers(builder, config, sides.scene_graphs, meshcat)

    handles = BilateralTeleopDiagram(
        diagram=None,
        config=config,
        plants=sides.plants,
        scene_graphs=sides.scene_graphs,
        robots=sides.robots,
        valves=sides.valves,
        controllers=sides.controllers,
        grippers=sides.grippers,
        forward_mapping=fwd,
        backward_mapping=bwd,
        holds=holds,
        operator=operator,
        loggers=loggers,
        systems=systems,
        lcm_arms={side: ls.arm for side, ls in sides.lcm_sides.items()},
        lcms=sides.lcms,
        meshcat=meshcat,
        link=link,
    )
    if half is not None:
        handles = cut_to_half(builder, handles, half)
    handles.diagram = builder.Build()
    handles.diagram.set_name("bilateral_teleop" if half is None else f"bilateral_teleop_{half}")
    return handles


def _check_arguments(config, mapping, script, meshcat, extensions, refit, make_operator, half):
    """Raises ``ValueError`` on a bad config or a bad combination of the builder's
    arguments, before anything is built."""
    config.validate()
    if not isinstance(mapping, Mapping) or mapping.dim != 3:
        raise ValueError(f"the bilateral diagram needs a 3D Mapping, got {mapping!r}")
    if make_operator is not None and (script is not None or config.local.interface.is_lcm):
        raise ValueError("make_operator needs a simulated local side and no script")
    if half is not None:
        check_half(config, half, script, meshcat, extensions, refit, make_operator)


def _add_mappings(builder, mapping, refit, sides, add):
    """The forward and backward mapping systems on the two end effectors' measured poses
    and twists, and the online re-fit's updater feeding both (``None`` without a
    ``refit``). Returns ``(forward, backward, updater)``."""
    online = refit is not None
    fwd = add(
        PoseMappingSystem(mapping, direction="forward", mapping_input=online), "forward_mapping"
    )
    bwd = add(
        PoseMappingSystem(mapping, direction="backward", mapping_input=online), "backward_mapping"
    )
    updater = None
    if online:
        updater = add_online_refit(builder, refit, sides.plants, sides.valves, mapping, add)
        for mapper in (fwd, bwd):
            builder.Connect(updater.GetOutputPort("mapping"), mapper.GetInputPort("mapping"))
    for mapper, src in ((fwd, "local"), (bwd, "remote")):
        controller = sides.controllers[src]
        builder.Connect(controller.GetOutputPort("ee_pose"), mapper.GetInputPort("ee_pose"))
        builder.Connect(controller.GetOutputPort("ee_velocity"), mapper.GetInputPort("ee_velocity"))
    return fwd, bwd, updater


def _add_reference_paths(builder, config, fwd, bwd, controllers, holds, add, lag):
    """The mapped references into the other side's controller: through the link layer
    (guards, channels, safety, feedback: :mod:`drake_teleop.link.link_functions`) when
    ``config.safety.enabled``, else each through a hold at ``config.reference_period`` (a
    latent hold when evaluation takes time). Fills ``holds``; returns the link's handles
    and the held references' ports (the latter only without the link layer)."""
    reference_ports = {}
    if config.safety.enabled:
        link = link_functions.add_reference_paths(
            builder, config, {"remote": fwd, "local": bwd}, controllers, holds, add, lag
        )
        return link, reference_ports
    period = config.reference_period
    for mapper, dst in ((fwd, "remote"), (bwd, "local")):
        hold = link_functions.latent_hold(config)
        if hold is not None:
            # Evaluation takes time: one hold for pose and velocity, which are computed
            # together (the default, no latency, keeps the two holds).
            hold = add(hold, f"{dst}_reference_hold")
            holds[f"{dst}_reference"] = hold
            for what in ("pose", "velocity"):
                builder.Connect(mapper.GetOutputPort(f"desired_{what}"), hold.GetInputPort(what))
                reference_ports[f"{dst}_reference_{what}"] = hold.GetOutputPort(what)
                builder.Connect(
                    hold.GetOutputPort(what), controllers[dst].GetInputPort(f"desired_{what}")
                )
            continue
        for what, n in (("pose", 7), ("velocity", 6)):
            zoh = add(ZeroOrderHold(period, n, lag), f"{dst}_reference_{what}_hold")
            holds[f"{dst}_reference_{what}"] = zoh
            builder.Connect(mapper.GetOutputPort(f"desired_{what}"), zoh.get_input_port())
            builder.Connect(zoh.get_output_port(), controllers[dst].GetInputPort(f"desired_{what}"))
    return link_functions.LinkHandles(), reference_ports


def _add_operator(builder, config, sides, script, make_operator, add, systems):
    """The caller's operator (``make_operator``), the scripted one (``script``) or none."""
    if make_operator is not None:
        # An operator of the caller's (e.g. the camera operator), which adds itself and
        # wires what it watches; the standard ports are wired by _wire_operator.
        operator = make_operator(
            builder,
            OperatorWiring(
                sides.plants, sides.robots, sides.controllers, sides.widths, sides.valves, config
            ),
        )
        operator.set_name("operator")
        systems["operator"] = operator
        return operator
    if script is None:
        return None
    if config.local.interface.is_lcm:
        ls = sides.lcm_sides["local"]
        plant, frame = ls.model_plant, ls.robot.end_effector_frame
    else:
        plant, frame = sides.plants["local"], sides.robots["local"].end_effector_frame
    return add(ScriptedOperator(plant, frame, script, params=config.operator), "operator")


def _wire_operator(builder, config, sides, operator, add, systems):
    """Wires the operator onto the local end effector, or, without one, exports the local
    plant's force input and a gripper command input for a source of the caller's.
    Returns the gripper command's port."""
    local_lcm = config.local.interface.is_lcm
    if operator is None:
        # The caller drives the local robot: its own wrench source (a haptic device, a
        # policy) into the plant and its own gripper command. A PassThrough, because the
        # command fans out to the local gripper, the remote hold, a logger and an output.
        # A robot over LCM is pushed by its operator's own hand: no force input then.
        if not local_lcm:
            builder.ExportInput(
                sides.plants["local"].get_applied_spatial_force_input_port(),
                "local_applied_spatial_force",
            )
        width_src = add(PassThrough(1), "gripper_command_source")
        builder.ExportInput(width_src.get_input_port(), "gripper_width_command")
        return width_src.get_output_port()
    controller = sides.controllers["local"]
    builder.Connect(controller.GetOutputPort("ee_pose"), operator.GetInputPort("ee_pose"))
    builder.Connect(controller.GetOutputPort("ee_velocity"), operator.GetInputPort("ee_velocity"))
    if local_lcm:
        ls = sides.lcm_sides["local"]
        push = add(
            WrenchToJointTorques(ls.model_plant, ls.robot.arm, ls.robot.end_effector_frame),
            "operator_joint_torques",
        )
        builder.Connect(ls.arm_state, push.GetInputPort("arm_state"))
        builder.Connect(operator.GetOutputPort("wrench"), push.GetInputPort("wrench"))
        total = systems["local_command_torque"]
        builder.Connect(push.GetOutputPort("torque"), total.get_input_port(1))
    else:
        builder.Connect(
            operator.GetOutputPort("applied_spatial_force"),
            sides.plants["local"].get_applied_spatial_force_input_port(),
        )
    systems["gripper_command_source"] = operator
    for port, name in (
        ("wrench", "operator_wrench"),
        ("waypoint_index", "operator_waypoint"),
        ("done", "operator_done"),
    ):
        builder.ExportOutput(operator.GetOutputPort(port), name)
    return operator.GetOutputPort("gripper_width")


def _add_gripper_command(builder, config, width_inputs, width_port, link, holds, add, lag):
    """The gripper command to the local gripper directly and to the remote one through a
    hold at ``config.reference_period`` (with the link layer, through its channel)."""
    if "local" in width_inputs:
        builder.Connect(width_port, width_inputs["local"])
    if "remote" not in width_inputs:
        return
    # With the link layer this hold only records the sent command; without it, it is the
    # remote side's receiver.
    offset = 0.0 if config.safety.enabled else lag
    width_hold = add(
        ZeroOrderHold(config.reference_period, 1, offset), "remote_gripper_command_hold"
    )
    holds["remote_gripper_command"] = width_hold
    builder.Connect(width_port, width_hold.get_input_port())
    if config.safety.enabled:
        link_functions.add_gripper_channel(
            builder, config, width_port, width_inputs["remote"], link, add, lag
        )
    else:
        builder.Connect(width_hold.get_output_port(), width_inputs["remote"])


def _add_visualizers(builder, config, scene_graphs, meshcat):
    """Draws each simulated world in ``meshcat`` under ``drake/<side>``, the two placed
    side by side."""
    period = config.meshcat_publish_period
    for side in scene_graphs:
        MeshcatVisualizer.AddToBuilder(
            builder,
            scene_graphs[side],
            meshcat,
            MeshcatVisualizerParams(
                role=Role.kIllustration,
                prefix=f"drake/{side}",
                **({} if period is None else {"publish_period": period}),
            ),
        )
    place_worlds(meshcat, config)


__all__ = ["MakeBilateralTeleopDiagram"]
