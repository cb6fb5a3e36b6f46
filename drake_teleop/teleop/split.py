"""The bilateral diagram cut into its two sides, for a simulation on two cores.

Every signal that passes from one side to the other passes a sampler: a
:class:`~drake_teleop.link.channel.CommunicationChannel` (the default link layer) or a
``ZeroOrderHold`` (without it), each of which reads its input only when it is initialized
and at its periodic events, every ``reference_period`` (10 ms). Between two such events
the two worlds do not see each other. So each side can be its own diagram, simulated in
its own process, the two exchanging the cut signals at every sample time: the local side
in this process, the remote one in a forked worker. Both step in parallel; the results
are the same floats as the whole diagram's (``tests/test_split.py`` compares every log).

One subtlety makes that exact. A plant's step is an unrestricted update (Drake's sampled
output ports), handled before the discrete updates of the same time; so at a sample time
the whole diagram's receivers read the sender *after* its plant stepped. A half
therefore captures each signal it sends in a zero-order hold at the sample time (the same
event handling as the whole diagram's receiver), the two halves stop
``SAMPLE_LAG / 2`` later to exchange the captures, and each half's receivers sample
``SAMPLE_LAG`` after the sample time (:class:`CommunicationChannel`'s ``sample_lag``, a
hold's offset), stamping their packets with the sample time itself.

:func:`partition` assigns each system of a built-up :class:`DiagramBuilder` to a side,
:func:`keep_half` removes the other side's systems and exports the cut ports
(:func:`cut_to_half` also keeps the handles of the side's systems);
:class:`~.split_run.ParallelSides` runs the two halves in lockstep.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.primitives import ZeroOrderHold

from drake_teleop.link.channel import CommunicationChannel
from drake_teleop.link.link_functions import (
    CHANNELS,
    latent_hold,
)
from drake_teleop.teleop.bilateral_config import SIDES

#: Systems whose input may be cut: they read it only at their periodic (and
#: initialization) events.
SAMPLERS = (CommunicationChannel, ZeroOrderHold)

#: Prefix of the exported cut ports (``cut:<system>:<input port>``).
CUT = "cut"

#: How long after each sample time a half's receivers sample (s). The halves stop at half
#: of it to exchange: after the sample time's events (the plants' steps, the senders'
#: captures), before the receivers'.
SAMPLE_LAG = 1e-6


class SplitError(ValueError):
    """The diagram cannot be cut into two sides (the message is one line)."""


@dataclass
class Cuts:
    """One half's cut ports.

    Attributes:
        outputs: exported output name -> the value's key (the sending port): the value a
            zero-order hold captured at the last sample time, in the same event handling
            as the whole diagram's receiver would read it (after the plants' steps, which
            are unrestricted updates, with the other discrete updates).
        initial: exported output name -> key: the sending port itself, for the
            receivers' initialization events.
        inputs: exported input name -> the key of the value to fix there.
        period: the receivers' common sample period (s): the halves exchange then.
    """

    outputs: dict = field(default_factory=dict)
    initial: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)
    period: float = 0.0


def _timing(system) -> tuple[float, float]:
    """A sampler's ``(period, lag after each sample time)``."""
    if isinstance(system, ZeroOrderHold):
        return float(system.period()), float(system.offset())
    return float(system.period), float(system.sample_lag)


def _edges(builder):
    """``(dst system, input index, src system, output index)`` of every connection."""
    return [(d[0], d[1], s[0], s[1]) for d, s in builder.connection_map().items()]


def partition(builder, plants: dict) -> dict:
    """Each system of ``builder`` (by name) -> ``"local"`` or ``"remote"``.

    Systems joined by a connection into anything but a sampler's input share a side; a
    group holds one side's plant, or none: then it joins the side that feeds it.

    Args:
        builder: the populated, unbuilt builder.
        plants: ``{"local": plant, "remote": plant}``.

    Raises:
        SplitError: a group holds both plants (a system that reads both sides at every
            step, e.g. the online re-fit's pose estimator or a camera operator watching
            the remote side).
    """
    systems = builder.GetSystems()
    parent = {s.get_name(): s.get_name() for s in systems}

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    edges = _edges(builder)
    for dst, _, src, _ in edges:
        if not isinstance(dst, SAMPLERS):
            parent[find(dst.get_name())] = find(src.get_name())
    side_of_group: dict = {}
    for side in SIDES:
        g = find(plants[side].get_name())
        if g in side_of_group:
            raise SplitError(
                "the two sides are coupled at every step (a system reads both worlds), "
                "so they cannot run in parallel"
            )
        side_of_group[g] = side
    # A sampler with no consumer on either side (the sent-reference holds) stays with
    # its source; repeat, for a chain of them.
    changed = True
    while changed:
        changed = False
        for dst, _, src, _ in edges:
            gd, gs = find(dst.get_name()), find(src.get_name())
            if gd not in side_of_group and gs in side_of_group:
                side_of_group[gd] = side_of_group[gs]
                changed = True
    return {s.get_name(): side_of_group.get(find(s.get_name()), "local") for s in systems}


def keep_half(builder, side: str, sides: dict) -> Cuts:
    """Removes the other side's systems from ``builder`` and exports this side's cut ports.

    Python handles of the removed systems must not be used afterwards (Drake deletes the
    systems).

    Args:
        side: the half to keep.
        sides: :func:`partition` of ``builder``.

    Returns:
        The exported cut ports of this half.

    Raises:
        SplitError: a cut receiver samples at another period than the others.
    """
    cuts = Cuts()
    outputs: dict = {}  # key -> this side's sending port
    inputs: dict = {}  # exported name -> (this side's receiving port, key)
    periods = set()
    for dst, i, src, j in _edges(builder):
        if sides[dst.get_name()] == sides[src.get_name()]:
            continue
        period, lag = _timing(dst)
        if lag != SAMPLE_LAG:
            raise SplitError(
                f"{dst.get_name()} samples the other side's signal {lag} s after its sample "
                f"times; a half diagram's receivers need {SAMPLE_LAG} s"
            )
        periods.add(period)
        key = f"{src.get_name()}:{src.get_output_port(j).get_name()}"
        if sides[src.get_name()] == side:
            outputs[key] = src.get_output_port(j)
        else:
            name = f"{CUT}:{dst.get_name()}:{dst.get_input_port(i).get_name()}"
            inputs[name] = (dst.get_input_port(i), key)
    if len(periods) > 1:
        raise SplitError(f"the cut signals are sampled at different periods {sorted(periods)}")
    cuts.period = periods.pop() if periods else 0.0
    # Names and ports first: a removed system is deleted, its handles with it.
    for system in builder.GetSystems():
        if sides[system.get_name()] != side:
            builder.RemoveSystem(system)
    for key, port in outputs.items():
        builder.ExportOutput(port, f"{CUT}:{key}:initial")
        cuts.initial[f"{CUT}:{key}:initial"] = key
        capture = builder.AddSystem(ZeroOrderHold(cuts.period, port.size()))
        capture.set_name(f"{CUT}_capture:{key}")
        builder.Connect(port, capture.get_input_port())
        builder.ExportOutput(capture.get_output_port(), f"{CUT}:{key}")
        cuts.outputs[f"{CUT}:{key}"] = key
    for name, (port, key) in inputs.items():
        builder.ExportInput(port, name)
        cuts.inputs[name] = key
    return cuts


def check_half(config, half, script, meshcat, extensions, refit, make_operator) -> None:
    """What a half diagram cannot have (``MakeBilateralTeleopDiagram``'s arguments).

    Raises:
        ValueError: one line naming what cannot be split.
    """
    if half not in SIDES:
        raise ValueError(f"half must be one of {SIDES}, got {half!r}")
    why = None
    if any(getattr(config, side).interface.is_lcm for side in SIDES):
        why = "a robot over LCM"
    elif script is None or make_operator is not None:
        why = "an operator other than the script"
    elif refit is not None:
        why = "the online re-fit (it watches both worlds)"
    elif meshcat is not None or extensions:
        why = "Meshcat or scene extensions"
    elif not config.safety.enabled and latent_hold(config) is not None:
        why = "an evaluation latency but no link layer"
    if why is not None:
        raise ValueError(f"the sides cannot run in parallel with {why}")


def cut_to_half(builder, handles, side: str):
    """Cuts the populated ``builder`` to ``side``'s half.

    Args:
        handles: the whole diagram's handles, not yet built (``diagram`` ``None``).

    Returns:
        ``handles`` holding only this side's entries (the other mapping system ``None``)
        and the half's :class:`Cuts` as ``cuts``.
    """
    # Sort the handles first: a removed system is deleted with its handles.
    side_of = partition(builder, handles.plants)

    def mine(d):
        return {k: v for k, v in d.items() if side_of[v.get_name()] == side}

    def one(s):
        return s if s is not None and side_of[s.get_name()] == side else None

    link = handles.link
    half = dataclasses.replace(
        handles,
        **{
            name: mine(getattr(handles, name))
            for name in (
                "plants",
                "scene_graphs",
                "controllers",
                "grippers",
                "holds",
                "loggers",
                "systems",
            )
        },
        robots={side: handles.robots[side]},
        valves={side: handles.valves[side]},
        forward_mapping=one(handles.forward_mapping),
        backward_mapping=one(handles.backward_mapping),
        operator=one(handles.operator),
        link=dataclasses.replace(
            link,
            channels=mine(link.channels),
            mapping_guards=mine(link.mapping_guards),
            torque_guards=mine(link.torque_guards),
            reference_safety=one(link.reference_safety),
            feedback=one(link.feedback),
        ),
    )
    half.cuts = keep_half(builder, side, side_of)
    return half


def cut_values(diagram, cuts: Cuts, root_context, *, initial: bool = False) -> dict:
    """This half's cut outputs at ``root_context``: key -> value (a copy).

    Args:
        initial: the sending ports' values now (for the initialization events) instead
            of those captured at the last sample time.
    """
    names = cuts.initial if initial else cuts.outputs
    return {
        key: np.array(diagram.GetOutputPort(name).Eval(root_context), copy=True)
        for name, key in names.items()
    }


def fix_cut_inputs(diagram, cuts: Cuts, root_context, values: dict) -> None:
    """Fixes this half's cut inputs to the other half's ``values`` (from :func:`cut_values`)."""
    for name, key in cuts.inputs.items():
        diagram.GetInputPort(name).FixValue(root_context, values[key])


def next_exchange_time(t: float, period: float) -> float:
    """The first ``k * period + SAMPLE_LAG / 2`` after ``t``: after the events of the
    sample time ``k * period`` (Drake's ``k * period``, exactly), before the receivers'."""
    half_lag = 0.5 * SAMPLE_LAG
    k = np.ceil((t - half_lag) / period)
    t_next = k * period + half_lag
    if t_next <= t:
        t_next = (k + 1) * period + half_lag
    return float(t_next)


def merge_link_stats(a: dict, b: dict) -> dict:
    """The two halves' ``LinkHandles.stats`` as the whole diagram's would be."""
    if not a or not b:
        return a or b
    channels = {**a["channels"], **b["channels"]}
    out = {
        "channels": {k: channels[k] for k in CHANNELS if k in channels},
        "mapping_faults": a["mapping_faults"] + b["mapping_faults"],
        "longest_mapping_fault_s": max(a["longest_mapping_fault_s"], b["longest_mapping_fault_s"]),
    }
    for d in (a, b):
        if "reference_limited_samples" in d:
            out["reference_limited_samples"] = d["reference_limited_samples"]
    return out


__all__ = [
    "CUT",
    "SAMPLE_LAG",
    "Cuts",
    "SAMPLERS",
    "SplitError",
    "check_half",
    "cut_to_half",
    "cut_values",
    "fix_cut_inputs",
    "keep_half",
    "merge_link_stats",
    "next_exchange_time",
    "partition",
]
