"""The link layer of the bilateral diagram: channels, delay-aware feedback and safety.

::

    mapping -> MappingFaultGuard -+-> 100 Hz hold (the sampled, sent reference; logged)
                                  +-> CommunicationChannel -> ReferenceSafety -> remote ctrl
    backward mapping -> guard -+-> hold
                               +-> channel -> DelayAwareFeedback -> local controller
    gripper command -+-> hold;  +-> channel -> remote gripper
    controller -> TorqueGuard -> plant (both arms)

Each channel's sender samples in step with the hold of its path (same period, same
input), so an ideal channel outputs what the hold does and the limits, which do not bind
in the valve trials, pass it on unchanged: the default layer reproduces the diagram
without it (``SafetyConfig.enabled = False``) exactly.
"""

from dataclasses import dataclass, field
from typing import Protocol

from pydrake.systems.primitives import Multiplexer, ZeroOrderHold

from drake_teleop.common.signals import Splitter
from drake_teleop.control.torque_guard import TorqueGuard
from drake_teleop.link.channel import CommunicationChannel
from drake_teleop.link.feedback import DelayAwareFeedback
from drake_teleop.link.link_config import (
    ChannelConfig,
    FeedbackConfig,
    SafetyConfig,
)
from drake_teleop.link.reference_hold import LatentReferenceHold
from drake_teleop.link.safety import (
    MappingFaultGuard,
    ReferenceSafety,
)

#: The three channels, with the random stream each draws from.
CHANNELS = {"reference": 1, "feedback": 2, "gripper": 3}


class LinkSettings(Protocol):
    """What the link layer reads of the diagram's config (the fields of that name of
    :class:`~drake_teleop.teleop.bilateral_config.BilateralTeleopConfig`)."""

    time_step: float
    reference_period: float
    reference_latency_s: float
    reference_latency_measured: bool
    channel: ChannelConfig
    feedback: FeedbackConfig
    safety: SafetyConfig


@dataclass
class LinkHandles:
    """The link layer's systems (empty when ``safety.enabled`` is off)."""

    channels: dict = field(default_factory=dict)
    mapping_guards: dict = field(default_factory=dict)
    reference_safety: ReferenceSafety | None = None
    feedback: DelayAwareFeedback | None = None
    torque_guards: dict = field(default_factory=dict)

    def longest_faults(self, root_context) -> dict:
        """Each mapping guard's longest run of faulty samples (s), by the side it feeds."""
        return {
            side: g.longest_fault_s(g.GetMyContextFromRoot(root_context))
            for side, g in self.mapping_guards.items()
        }

    def stats(self, root_context) -> dict:
        """Per channel its packet counts and largest gap, and the mapping faults (JSON-ready)."""
        out: dict = {"channels": {}}
        for name, ch in self.channels.items():
            out["channels"][name] = ch.stats(ch.GetMyContextFromRoot(root_context))
        out["mapping_faults"] = sum(
            g.faults(g.GetMyContextFromRoot(root_context)) for g in self.mapping_guards.values()
        )
        out["longest_mapping_fault_s"] = max(
            self.longest_faults(root_context).values(), default=0.0
        )
        if self.reference_safety is not None:
            ctx = self.reference_safety.GetMyContextFromRoot(root_context)
            out["reference_limited_samples"] = self.reference_safety.limited_samples(ctx)
        return out


def torque_guard_args(config: LinkSettings, plant, arm) -> dict:
    """The :class:`TorqueGuard` arguments of ``config``'s safety layer for ``arm`` of
    ``plant`` (the walls at its joint limits): ``dt``, ``q_lower``, ``q_upper``,
    ``rate_limit``, ``margin``, ``stiffness``, ``damping``."""
    s = config.safety
    return {
        "dt": config.time_step,
        "q_lower": plant.GetPositionsFromArray(arm, plant.GetPositionLowerLimits()),
        "q_upper": plant.GetPositionsFromArray(arm, plant.GetPositionUpperLimits()),
        "rate_limit": s.torque_rate_limit,
        "margin": s.joint_wall_margin,
        "stiffness": s.joint_wall_stiffness,
        "damping": s.joint_wall_damping,
    }


def add_torque_guard(
    builder, config: LinkSettings, plant, arm, controller, side, arm_state, torque, add
):
    """Puts a :class:`TorqueGuard` between ``controller`` and the ``torque`` input port.

    Args:
        plant, arm: the (model) plant and arm instance whose joint limits set the walls.
        side: ``"local"`` or ``"remote"`` (the system's name prefix).
        arm_state: the measured ``[q, dq]`` output port.
        torque: where the arm's torque goes (a plant's actuation, an LCM arm's input).
    """
    g = torque_guard_args(config, plant, arm)
    guard = add(
        TorqueGuard(g.pop("dt"), g.pop("q_lower"), g.pop("q_upper"), controller.torque_limits, **g),
        f"{side}_torque_guard",
    )
    builder.Connect(controller.GetOutputPort("actuation"), guard.GetInputPort("actuation"))
    builder.Connect(arm_state, guard.GetInputPort("arm_state"))
    builder.Connect(guard.GetOutputPort("guarded_actuation"), torque)
    return guard


def latent_hold(config: LinkSettings):
    """The :class:`LatentReferenceHold` of ``config``'s evaluation latency, or ``None``
    when evaluation takes no time (the default)."""
    if not (config.reference_latency_measured or config.reference_latency_s > 0):
        return None
    return LatentReferenceHold(
        config.reference_period,
        config.time_step,
        latency=config.reference_latency_s,
        measured=config.reference_latency_measured,
    )


def _channel(
    config: LinkSettings, name: str, size: int, sample_lag: float = 0.0
) -> CommunicationChannel:
    c = config.channel
    return CommunicationChannel(
        size,
        config.reference_period,
        delay=c.delay_s,
        jitter=c.jitter_s,
        loss=c.loss,
        burst_length=c.burst_length,
        outages=[(o.start_s, o.duration_s) for o in c.outages],
        seed=c.seed,
        stream=CHANNELS[name],
        sample_lag=sample_lag,
    )


def add_reference_paths(
    builder, config: LinkSettings, mappers, controllers, holds, add, sample_lag: float = 0.0
) -> LinkHandles:
    """Wires both reference paths through guards, holds, channels, safety and feedback.

    Args:
        mappers: ``{"remote": forward PoseMappingSystem, "local": backward one}`` by the
            side whose controller the mapping feeds.
        controllers: the two impedance controllers.
        holds: filled with the zero-order holds (``<side>_reference_<pose|velocity>``).
        add: ``add(system, name)`` adds a named system to ``builder``.
        sample_lag: the channels' (see :class:`CommunicationChannel`; a half diagram's).

    Returns:
        The link's handles; the controllers' references are wired, the holds not
        (their outputs are the sent references).
    """
    link = LinkHandles()
    period = config.reference_period
    s = config.safety
    for dst, mapper in mappers.items():
        guard = add(MappingFaultGuard(period), f"{dst}_mapping_guard")
        link.mapping_guards[dst] = guard
        builder.Connect(mapper.GetOutputPort("desired_pose"), guard.GetInputPort("pose"))
        builder.Connect(mapper.GetOutputPort("desired_velocity"), guard.GetInputPort("velocity"))
        for what, n in (("pose", 7), ("velocity", 6)):
            zoh = add(ZeroOrderHold(period, n), f"{dst}_reference_{what}_hold")
            holds[f"{dst}_reference_{what}"] = zoh
            builder.Connect(guard.GetOutputPort(f"guarded_{what}"), zoh.get_input_port())
        sent = {w: guard.GetOutputPort(f"guarded_{w}") for w in ("pose", "velocity")}
        late = latent_hold(config)
        if late is not None:
            # The mapping's evaluation takes time: its result enters the
            # channel only after that (LatentReferenceHold; default: no latency).
            late = add(late, f"{dst}_reference_latency")
            holds[f"{dst}_reference_latency"] = late
            for w in ("pose", "velocity"):
                builder.Connect(sent[w], late.GetInputPort(w))
                sent[w] = late.GetOutputPort(w)
        name = "reference" if dst == "remote" else "feedback"
        mux = add(Multiplexer([7, 6]), f"{name}_packer")
        builder.Connect(sent["pose"], mux.get_input_port(0))
        builder.Connect(sent["velocity"], mux.get_input_port(1))
        ch = add(_channel(config, name, 13, sample_lag), f"{name}_channel")
        link.channels[name] = ch
        builder.Connect(mux.get_output_port(), ch.GetInputPort("input"))
        # Not Drake's Demultiplexer: its outputs depend on time too, which would make the
        # 1 kHz controller re-run the safety layer on an unchanged 100 Hz packet.
        demux = add(Splitter([7, 6]), f"{name}_unpacker")
        builder.Connect(ch.GetOutputPort("value"), demux.get_input_port())
        ctrl = controllers[dst]
        if dst == "remote":
            shaper = add(
                ReferenceSafety(
                    period,
                    max_speed=s.max_speed,
                    max_angular_speed=s.max_angular_speed,
                    max_acceleration=s.max_acceleration,
                    max_angular_acceleration=s.max_angular_acceleration,
                    engage=s.engage,
                    engage_speed=s.engage_speed,
                    engage_angular_speed=s.engage_angular_speed,
                    engage_tolerance=s.engage_tolerance,
                    engage_angular_tolerance=s.engage_angular_tolerance,
                    stale_timeout=s.stale_timeout_s,
                ),
                "remote_reference_safety",
            )
            link.reference_safety = shaper
            builder.Connect(ch.GetOutputPort("age"), shaper.GetInputPort("reference_age"))
        else:
            shaper = add(
                DelayAwareFeedback(
                    config.feedback.mode,
                    round_trip_threshold=config.feedback.round_trip_threshold_s,
                    stale_timeout=s.stale_timeout_s,
                    ideal_link_period=period if config.channel.is_ideal() else None,
                ),
                "local_feedback",
            )
            link.feedback = shaper
            builder.Connect(ch.GetOutputPort("latency"), shaper.GetInputPort("latency"))
            builder.Connect(ch.GetOutputPort("age"), shaper.GetInputPort("age"))
        builder.Connect(demux.get_output_port(0), shaper.GetInputPort("reference_pose"))
        builder.Connect(demux.get_output_port(1), shaper.GetInputPort("reference_velocity"))
        builder.Connect(ctrl.GetOutputPort("ee_pose"), shaper.GetInputPort("ee_pose"))
        for what in ("pose", "velocity"):
            builder.Connect(
                shaper.GetOutputPort(f"desired_{what}"), ctrl.GetInputPort(f"desired_{what}")
            )
    return link


def add_gripper_channel(
    builder,
    config: LinkSettings,
    width_port,
    destination,
    link: LinkHandles,
    add,
    sample_lag: float = 0.0,
):
    """The gripper command's channel, from the command to the remote ``destination``
    (its gripper controller's or LCM hand's width-command input)."""
    ch = add(_channel(config, "gripper", 1, sample_lag), "gripper_channel")
    link.channels["gripper"] = ch
    builder.Connect(width_port, ch.GetInputPort("input"))
    builder.Connect(ch.GetOutputPort("value"), destination)
    return ch


def controller_reference_port(link: LinkHandles, side: str, what: str, holds: dict):
    """The port whose value the ``side`` controller tracks (``what``: pose, velocity)."""
    if side == "remote" and link.reference_safety is not None:
        return link.reference_safety.GetOutputPort(f"desired_{what}")
    if side == "local" and link.feedback is not None:
        return link.feedback.GetOutputPort(f"desired_{what}")
    return holds[f"{side}_reference_{what}"].get_output_port()


__all__ = [
    "CHANNELS",
    "LinkHandles",
    "LinkSettings",
    "add_gripper_channel",
    "add_reference_paths",
    "add_torque_guard",
    "torque_guard_args",
    "latent_hold",
    "controller_reference_port",
]
